"""Random scenes shared by the sensing tests (a plain module: pytest puts tests/ on sys.path)."""

from __future__ import annotations

import numpy as np

from v2v_controller.sensing import visible_shares_batch
from v2v_controller.sensor import SensorConfig, visible_share
from v2v_controller.walls import NO_WALLS, Walls
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot


def random_scene(seed: int, vehicles: int, peds: int) -> WorldSnapshot:
    """Vehicles in 4 lanes on a 300 m stretch, both directions, pedestrians on the carriageway."""
    rng = np.random.default_rng(seed)
    cars = []
    for i in range(vehicles):
        lane = int(rng.integers(0, 4))
        heading = 90.0 if lane < 2 else 270.0
        cars.append(
            VehicleState(
                f"v{i:03d}", float(rng.uniform(0, 300)), float(-5.49 + 3.66 * lane + rng.normal(0, 0.2)),
                heading + float(rng.normal(0, 2.0)), 10.0, 0.0, float(rng.uniform(4, 12)),
                float(rng.uniform(1.6, 2.6)),
            )
        )  # fmt: skip
    walkers = tuple(
        PedestrianState(
            f"p{k}", float(rng.uniform(50, 250)), float(rng.uniform(-7, 7)), 0.0, 1.2,
            float(rng.choice([0.0, 180.0])), 0.215, 0.478,
        )
        for k in range(peds)
    )  # fmt: skip
    return WorldSnapshot(time_s=1.0, vehicles=tuple(sorted(cars)), pedestrians=walkers)


def every_pair(vehicles: int, peds: int) -> tuple[np.ndarray, np.ndarray]:
    """Observer rows and pedestrian rows of every (vehicle, pedestrian) pair, vehicle by vehicle."""
    return np.repeat(np.arange(vehicles), peds), np.tile(np.arange(peds), vehicles)


def batch_and_reference(
    vehicles: tuple[VehicleState, ...],
    peds: tuple[PedestrianState, ...],
    config: SensorConfig,
    walls: Walls = NO_WALLS,
) -> tuple[np.ndarray, np.ndarray]:
    """Every pair's visible share through the batched (compiled) pass and through the per-pair
    Python reference (`visible_share`), in the same order."""
    obs, ped = every_pair(len(vehicles), len(peds))
    batch = visible_shares_batch(vehicles, obs, ped, peds, config, walls=walls)
    reference = [
        visible_share(vehicles[o], peds[p], vehicles, config, walls) for o, p in zip(obs, ped, strict=True)
    ]
    return batch, np.array(reference)


def random_walls(seed: int, count: int) -> Walls:
    """Small square and oblong building outlines scattered over the random scene's stretch."""
    rng = np.random.default_rng(1000 + seed)
    outlines = []
    for _ in range(count):
        cx, cy = rng.uniform(0, 300), rng.uniform(-12, 12)
        w, h, angle = rng.uniform(0.5, 8), rng.uniform(0.5, 4), rng.uniform(0, np.pi)
        corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        outlines.append(corners @ rot.T + (cx, cy))
    return Walls.from_outlines(outlines, cell_m=float(rng.choice([2.0, 10.0, 40.0])))
