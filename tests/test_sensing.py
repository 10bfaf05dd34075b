"""The bulk sensing path equals the per-pair reference, and the suite equals sensors run one by one."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scenes import batch_and_reference, every_pair, random_scene, random_walls

from v2v_controller import kernels
from v2v_controller.collision import footprint_clearance_m, footprint_clearance_many_m
from v2v_controller.geometry import PARALLEL_EPS
from v2v_controller.kernels import compiled_visible_counts, visible_counts
from v2v_controller.sensing import SensorSuite, fleet_arrays, ped_arrays, visible_shares_batch
from v2v_controller.sensor import PedestrianSensor, SensorConfig, cos_half_fov, visible_share
from v2v_controller.walls import NO_WALLS, Walls
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot


@pytest.mark.parametrize("seed", range(6))
def test_batch_shares_equal_the_per_pair_reference(seed: int) -> None:
    snapshot = random_scene(seed, vehicles=60, peds=4)
    config = SensorConfig(range_m=120.0, fov_deg=120.0, mount_forward_m=-1.0 if seed % 2 else 0.0)
    batch, reference = batch_and_reference(snapshot.vehicles, snapshot.pedestrians, config)
    np.testing.assert_array_equal(batch, reference)
    # The scenes are not trivial: some views are partly blocked, some clear, some empty.
    assert np.count_nonzero((batch > 0) & (batch < 1)) > 0
    assert np.count_nonzero(batch == 1.0) > 0 and np.count_nonzero(batch == 0.0) > 0


def test_suite_detects_what_separate_sensors_detect() -> None:
    config = SensorConfig(detection_latency_s=0.0)
    snapshot = random_scene(3, vehicles=80, peds=5)
    suite = SensorSuite(config, equipped=None)
    together = suite.observe(snapshot)
    for vehicle in snapshot.vehicles:
        alone = PedestrianSensor(vehicle.vehicle_id, config).observe(snapshot)
        assert together.get(vehicle.vehicle_id, []) == alone
    assert sum(len(d) for d in together.values()) > 0


@pytest.mark.parametrize("path", ["compiled", "python", "as-shipped"])
@pytest.mark.parametrize("seed", range(4))
def test_every_unit_in_one_pass_equals_each_pair_alone(
    seed: int, path: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """unit_shares combines the units of every vehicle (the default four: different mounts, yaws,
    ranges and fields of view) in one cull and one compiled pass: each (unit, vehicle, pedestrian)
    share equals the pure-Python test of that unit alone (sensor.visible_share), with and without
    walls, whichever path each unit takes (all compiled, all Python, or the shipped thresholds), and
    with some units due at only some vehicles."""
    import v2v_controller.sensing as sensing_module

    if path != "as-shipped":
        monkeypatch.setattr(sensing_module, "BATCH_MIN_PAIRS", 0 if path == "compiled" else 10**9)
    scene = random_scene(seed, vehicles=50, peds=6)
    walls = random_walls(seed, 12) if seed % 2 else NO_WALLS
    snapshot = WorldSnapshot(scene.time_s, scene.vehicles, scene.pedestrians, walls=walls)
    units = SensorConfig(mount_height_m=1.4 if seed > 1 else None).units()
    rng = np.random.default_rng(seed)
    rows = [sorted(rng.choice(50, size=int(rng.integers(5, 50)), replace=False).tolist()) for _ in units]
    got = sensing_module.unit_shares(snapshot, list(zip(units, rows, strict=True)))
    seen = 0
    for config, due, shares in zip(units, rows, got, strict=True):
        assert set(shares) <= set(due)
        for row in due:
            for ped in snapshot.pedestrians:
                share = visible_share(snapshot.vehicles[row], ped, snapshot.vehicles, config, walls)
                assert shares.get(row, {}).get(ped.ped_id, 0.0) == share
                seen += share > 0.0
    assert seen > 10


def wall_arguments(walls: Walls) -> tuple[object, ...]:
    return (walls.edges, walls.origin, walls.cell_m, walls.nx, walls.ny, walls.start, walls.index)


def test_suite_visits_only_the_pedestrians_in_view_and_detects_the_same() -> None:
    """With many pedestrians the suite hands each sensor the rows of the pedestrians (update's
    `index`) and it visits only those in view: the same detections, in the same order, as each
    sensor run alone over the whole crowd, with noisy sensors drawing the same numbers."""
    config = SensorConfig(detection_latency_s=0.0, detection_probability=0.8, position_sigma_m=0.3)
    snapshot = random_scene(5, vehicles=60, peds=25)
    suite = SensorSuite(config, equipped=None, rng=np.random.default_rng(3))
    together = suite.observe(snapshot)
    rng = np.random.default_rng(3)
    alone = {}
    for vehicle in snapshot.vehicles:
        found = PedestrianSensor(vehicle.vehicle_id, config, rng=rng).observe(snapshot)
        if found:
            alone[vehicle.vehicle_id] = found
    assert {k: v for k, v in together.items() if v} == alone
    assert sum(len(d) for d in alone.values()) > 25


def _kernel_arguments(
    snapshot: WorldSnapshot, config: SensorConfig, walls: Walls = NO_WALLS
) -> tuple[object, ...]:
    fleet = fleet_arrays(snapshot.vehicles, config)
    peds = ped_arrays(snapshot.pedestrians, config.outline_points)
    obs, ped = every_pair(len(snapshot.vehicles), len(snapshot.pedestrians))
    mount = config.mount_height_m
    return (
        fleet.origin, fleet.view, fleet.centre, fleet.unit, fleet.length, fleet.width, fleet.reach,
        fleet.height, peds.outline, peds.centre, peds.reach, peds.height,
        obs.astype(np.int64), obs.astype(np.int64), ped.astype(np.int64),
        np.full(len(obs), config.range_m), np.full(len(obs), cos_half_fov(config)),
        0.0 if mount is None else mount, mount is not None,
        PARALLEL_EPS, *wall_arguments(walls),
    )  # fmt: skip


@pytest.mark.parametrize("mount_height_m", [None, 1.3])
def test_compiled_kernel_equals_the_same_python_uncompiled(mount_height_m: float | None) -> None:
    """numba compiles kernels.visible_counts without reordering a floating-point operation: the
    compiled counts equal the plain-Python function's, pair for pair."""
    for seed in range(3):
        snapshot = random_scene(seed, vehicles=40, peds=3)
        config = SensorConfig(range_m=120.0, fov_deg=120.0, mount_height_m=mount_height_m)
        arguments = _kernel_arguments(snapshot, config)
        compiled = compiled_visible_counts()(*arguments)
        np.testing.assert_array_equal(compiled, visible_counts(*arguments))  # type: ignore[arg-type]
        assert 0 < np.count_nonzero(compiled) < len(compiled)


def test_batch_equals_the_per_pair_path_on_axis_aligned_sight_lines() -> None:
    """Sight lines parallel to a box's sides (the clipping's parallel branch), lines grazing a
    corner and a box edge exactly on the line: the compiled pass decides as the Python one."""
    cars = tuple(
        VehicleState(f"v{i}", x, y, 90.0, 10.0, 0.0, 4.0, 2.0)
        for i, (x, y) in enumerate([(0.0, 0.0), (20.0, 0.0), (20.0, 1.0), (20.0, 2.261), (30.0, -3.0)])
    )
    peds = (
        PedestrianState("p0", 40.0, 0.0, 0.0, 1.2, 0.0, 0.215, 0.478),
        PedestrianState("p1", 40.0, 1.0, 0.0, 1.2, 90.0, 0.215, 0.478),
        PedestrianState("p2", 25.0, 5.0, 0.0, 1.2, 0.0, 0.215, 0.478),
    )
    config = SensorConfig(range_m=100.0, fov_deg=180.0)
    batch, reference = batch_and_reference(cars, peds, config)
    np.testing.assert_array_equal(batch, reference)
    assert batch[0] == 0.0  # the car at x = 20 hides p0 from the car behind it on the same line


def test_the_occluder_pre_cull_keeps_the_tightest_occluder(monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernel's per-pedestrian pre-cull only has to keep a superset of the exact cull; its
    bound is tight: a point-size pedestrian exactly at range and an occluder whose corner just
    reaches the sensor, its diagonal along the sight line, sits on it (a reviewer's case). The
    shipped margin keeps the occluder; a slightly negative one would lose it."""
    size = 2.0
    reach = 0.5 * math.sqrt(2.0 * size * size)
    config = SensorConfig(extra_units=(), range_m=40.0, fov_deg=360.0, outline_points=4)
    ux, uy = math.sin(math.radians(45.0)), math.cos(math.radians(45.0))
    centre_y = -(reach - 1e-9)
    cars = (
        VehicleState("o", 0.0, 0.0, 0.0, 1.0, 0.0, 4.0, 2.0),
        VehicleState("x", ux * size / 2, centre_y + uy * size / 2, 45.0, 1.0, 0.0, size, size),
    )
    peds = (PedestrianState("p", 0.0, 40.0, 0.0, 0.0, 0.0, 0.0, 0.0),)
    assert visible_share(cars[0], peds[0], cars, config) == 0.0  # blocked
    rows = np.array([0])
    assert visible_shares_batch(cars, rows, rows, peds, config).tolist() == [0.0]
    arguments = _kernel_arguments(WorldSnapshot(0.0, cars, peds), config)
    assert visible_counts(*arguments)[0] == 0  # type: ignore[arg-type]  # pair 0: "o" sees "p"
    monkeypatch.setattr(kernels, "NEAR_MARGIN_M", -1e-7)  # the plain-Python function reads it live
    assert visible_counts(*arguments)[0] == 4  # type: ignore[arg-type]


def test_compiled_kernel_is_cached_on_disk_for_the_next_process() -> None:
    """Once compiled, the kernel is on disk: a new dispatcher (what the next process, or a sweep's
    worker, builds) loads it instead of compiling."""
    import numba

    snapshot = random_scene(1, vehicles=10, peds=2)
    arguments = _kernel_arguments(snapshot, SensorConfig())
    compiled_visible_counts()(*arguments)
    fresh = numba.njit(cache=True, nogil=True)(visible_counts)
    fresh(*arguments)
    assert sum(fresh.stats.cache_hits.values()) == 1
    assert sum(fresh.stats.cache_misses.values()) == 0
    assert any(Path(fresh.stats.cache_path).glob("*.nbi"))


def test_without_a_place_for_the_cache_the_kernel_compiles_per_process(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A read-only install with nowhere to cache: numba refuses cache=True; the kernel still runs."""
    import numba

    real = numba.njit

    def refusing(*args: object, **options: object) -> object:
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'visible_counts': no locator available for file")
        return real(*args, **options)

    monkeypatch.setattr(numba, "njit", refusing)
    compiled_visible_counts.cache_clear()
    try:
        snapshot = random_scene(2, vehicles=12, peds=2)
        arguments = _kernel_arguments(snapshot, SensorConfig())
        np.testing.assert_array_equal(compiled_visible_counts()(*arguments), visible_counts(*arguments))  # type: ignore[arg-type]
    finally:
        compiled_visible_counts.cache_clear()


def test_vectorised_footprint_clearance_equals_the_scalar_one() -> None:
    rng = np.random.default_rng(9)
    count = 2000
    fx, fy, hv = rng.uniform(-6, 6, count), rng.uniform(-4, 4, count), rng.uniform(0, 360, count)
    px, py, hp = rng.uniform(-6, 6, count), rng.uniform(-4, 4, count), rng.uniform(0, 360, count)
    many = footprint_clearance_many_m((fx, fy), hv, (4.45, 1.77), (px, py), hp, (0.215, 0.478))
    one = [
        footprint_clearance_m(
            VehicleState("a", fx[i], fy[i], hv[i], 0.0, 0.0, 4.45, 1.77),
            PedestrianState("p", px[i], py[i], 0.0, 0.0, hp[i], 0.215, 0.478),
        )
        for i in range(count)
    ]
    np.testing.assert_allclose(many, one, rtol=0, atol=1e-12)
    assert np.array_equal(many == 0.0, np.array(one) == 0.0)  # contact is decided identically
    assert 0 < np.count_nonzero(many == 0.0) < count


def _moving_scenes(seed: int, steps: int) -> list[WorldSnapshot]:
    """Vehicles driving, some leaving and some entering, pedestrians appearing and walking."""
    base = random_scene(seed, vehicles=40, peds=3)
    scenes = []
    for k in range(steps):
        t = 1.0 + 0.02 * k
        cars = tuple(
            v._replace(x_m=v.x_m + (0.3 if v.heading_deg < 180 else -0.3) * k)
            for i, v in enumerate(base.vehicles)
            if not (i % 7 == 0 and 10 <= k < 25)  # some vehicles leave for a while
        )
        peds = tuple(p._replace(y_m=p.y_m + 0.024 * k) for j, p in enumerate(base.pedestrians) if k >= 5 * j)
        scenes.append(WorldSnapshot(time_s=t, vehicles=cars, pedestrians=peds))
    return scenes


@pytest.mark.parametrize("period_s", [0.02, 0.06])
def test_suite_over_time_equals_separate_sensors(period_s: float) -> None:
    """Over many steps (update period up to 3 steps, confirmation latency, vehicles leaving and
    returning, pedestrians appearing), the suite gives what one sensor per vehicle gives.
    """
    config = SensorConfig(update_period_s=period_s, detection_latency_s=0.04)
    suite = SensorSuite(config, equipped=None)
    alone: dict[str, PedestrianSensor] = {}
    found = 0
    for snapshot in _moving_scenes(4, 60):
        together = suite.observe(snapshot)
        present = {vehicle.vehicle_id for vehicle in snapshot.vehicles}
        for vehicle_id, sensor in alone.items():
            if vehicle_id not in present:
                assert sensor.observe(snapshot) is None  # away: sees nothing
        for vehicle in snapshot.vehicles:
            sensor = alone.setdefault(vehicle.vehicle_id, PedestrianSensor(vehicle.vehicle_id, config))
            expected = sensor.observe(snapshot)  # None (not due), [] or the detections
            got = together.get(vehicle.vehicle_id)
            assert got == expected if expected else not got
            assert suite.sensors[vehicle.vehicle_id].next_update_s == sensor.next_update_s
            found += len(expected or [])
    assert found > 0


def test_a_vehicle_that_leaves_and_returns_confirms_afresh() -> None:
    """Out of the snapshot (gone, or outside the region read around pedestrians) it saw nothing."""
    config = SensorConfig(detection_latency_s=0.04)
    observer = VehicleState("av", 0.0, 0.0, 90.0, 10.0, 0.0, 4.5, 1.8)
    ped = PedestrianState("p", 30.0, 0.0, 0.0, 1.2, 0.0, 0.215, 0.478)
    suite = SensorSuite(config, equipped=None)

    def step(t: float, present: bool) -> list:
        vehicles = (observer,) if present else ()
        return suite.observe(WorldSnapshot(time_s=t, vehicles=vehicles, pedestrians=(ped,))).get("av", [])

    assert step(1.00, True) == [] and step(1.02, True) == []  # confirming
    assert step(1.04, True)  # confirmed after 0.04 s
    step(1.06, False)  # gone for a step
    assert step(1.08, True) == []  # back: must confirm again
    assert step(1.12, True)
