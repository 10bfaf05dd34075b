"""Static occluders: walls block sight lines; the grid finds every wall a sight line crosses (the
compiled pass equals the every-wall reference), and a known wall hides a known pedestrian."""

from __future__ import annotations

import numpy as np
import pytest
from scenes import batch_and_reference, random_scene, random_walls
from test_sensing import _kernel_arguments

from v2v_controller.kernels import compiled_visible_counts, visible_counts
from v2v_controller.sensing import SensorSuite
from v2v_controller.sensor import SensorConfig, visible_share
from v2v_controller.walls import NO_WALLS, Walls, segments_cross
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot


def test_crossing_segments_known_answers() -> None:
    assert segments_cross(0, 0, 10, 0, 5, -1, 5, 1)  # a wall across the line
    assert not segments_cross(0, 0, 10, 0, 11, -1, 11, 1)  # beyond the pedestrian
    assert segments_cross(0, 0, 10, 0, 10, 0, 10, 1)  # touching the end point counts
    assert not segments_cross(0, 0, 10, 0, 0, 1, 10, 1)  # parallel
    assert not segments_cross(0, 0, 10, 0, 5, 0.5, 5, 1)  # stops short of the line


def test_outlines_are_closed_and_filed_under_every_cell_they_touch() -> None:
    walls = Walls.from_outlines([[(0, 0), (25, 0), (25, 5)]], cell_m=10.0)
    assert walls.count == 3  # two drawn edges and the closing one
    assert (walls.nx, walls.ny) == (3, 1)
    filed = {c: set(walls.index[walls.start[c] : walls.start[c + 1]].tolist()) for c in range(3)}
    assert filed == {0: {0, 2}, 1: {0, 2}, 2: {0, 1, 2}}
    assert NO_WALLS.count == 0


@pytest.mark.parametrize("seed", range(6))
def test_batch_with_walls_equals_the_every_wall_reference(seed: int) -> None:
    snapshot = random_scene(seed, vehicles=30, peds=5)
    walls = random_walls(seed, 25)
    config = SensorConfig(range_m=120.0, fov_deg=360.0 if seed % 2 else 120.0)
    batch, reference = batch_and_reference(snapshot.vehicles, snapshot.pedestrians, config, walls)
    np.testing.assert_array_equal(batch, reference)
    # The walls matter: they hide what the vehicles alone leave in sight.
    open_batch, _ = batch_and_reference(snapshot.vehicles, snapshot.pedestrians, config)
    assert np.count_nonzero(batch < open_batch) > 0
    assert np.all(batch <= open_batch)


def test_compiled_kernel_with_walls_equals_the_same_python_uncompiled() -> None:
    snapshot = random_scene(4, vehicles=20, peds=3)
    arguments = _kernel_arguments(snapshot, SensorConfig(range_m=120.0), random_walls(4, 30))
    np.testing.assert_array_equal(compiled_visible_counts()(*arguments), visible_counts(*arguments))  # type: ignore[arg-type]


def test_a_wall_between_sensor_and_pedestrian_hides_it_and_one_behind_does_not() -> None:
    car = VehicleState("o", 0.0, 0.0, 90.0, 10.0, 0.0, 4.0, 2.0)  # facing +x, front at x = 2
    ped = PedestrianState("p", 30.0, 0.0, 0.0, 1.2, 0.0, 0.215, 0.478)
    config = SensorConfig(range_m=50.0, fov_deg=120.0)
    building = [(10.0, -3.0), (14.0, -3.0), (14.0, 3.0), (10.0, 3.0)]
    behind = [(35.0, -3.0), (40.0, -3.0), (40.0, 3.0), (35.0, 3.0)]
    assert visible_share(car, ped, (car,), config) == 1.0
    assert visible_share(car, ped, (car,), config, Walls.from_outlines([building])) == 0.0
    assert visible_share(car, ped, (car,), config, Walls.from_outlines([behind])) == 1.0
    # Through the suite (the path a run takes), the wall comes with the snapshot.
    cars = tuple(VehicleState(f"v{i}", 0.0, 4.0 * i, 90.0, 10.0, 0.0, 4.0, 2.0) for i in range(4))
    for walls, expected in ((NO_WALLS, 4), (Walls.from_outlines([building]), 2)):
        suite = SensorSuite(SensorConfig(range_m=50.0, fov_deg=120.0, detection_latency_s=0.0), None)
        seen = suite.observe(WorldSnapshot(1.0, cars, (ped,), walls=walls))
        assert sum(1 for d in seen.values() if d) == expected  # rows at y = 8, 12 look past it
