"""Footprint contacts (the collisions of record) and the post-contact rule, in the pure core.

The contact test is checked against an independent geometry: two convex polygons intersect if a
corner of one lies inside the other or two edges cross (no separating axes involved).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenes import random_scene

from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import ChannelConfig
from v2v_controller.collision import ContactMonitor, touching_pairs
from v2v_controller.controller import AVController, TTCConfig
from v2v_controller.sensor import SensorConfig
from v2v_controller.strategy import STRATEGIES
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot, vehicle_columns


def _corners(cx: float, cy: float, heading_deg: float, length: float, width: float) -> list[np.ndarray]:
    h = math.radians(heading_deg)
    along, across = np.array([math.sin(h), math.cos(h)]), np.array([-math.cos(h), math.sin(h)])
    return [np.array([cx, cy]) + a * length / 2 * along + b * width / 2 * across for a, b in
            ((1, 1), (-1, 1), (-1, -1), (1, -1))]  # fmt: skip


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _inside(point: np.ndarray, polygon: list[np.ndarray]) -> bool:
    signs = [_cross2(polygon[(k + 1) % 4] - polygon[k], point - polygon[k]) for k in range(4)]
    return all(s >= 0 for s in signs) or all(s <= 0 for s in signs)


def _cross(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> bool:
    d1, d2 = _cross2(p2 - p1, q1 - p1), _cross2(p2 - p1, q2 - p1)
    d3, d4 = _cross2(q2 - q1, p1 - q1), _cross2(q2 - q1, p2 - q1)
    return d1 * d2 <= 0 and d3 * d4 <= 0


def independent_touch(vehicle: VehicleState, ped: PedestrianState) -> bool:
    h = math.radians(vehicle.heading_deg)
    centre = (
        vehicle.x_m - math.sin(h) * vehicle.length_m / 2,
        vehicle.y_m - math.cos(h) * vehicle.length_m / 2,
    )
    a = _corners(*centre, vehicle.heading_deg, vehicle.length_m, vehicle.width_m)
    b = _corners(ped.x_m, ped.y_m, ped.heading_deg, ped.length_m, ped.width_m)
    if any(_inside(p, b) for p in a) or any(_inside(p, a) for p in b):
        return True
    return any(_cross(a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4]) for i in range(4) for j in range(4))


def _crowded(seed: int) -> WorldSnapshot:
    # Many pedestrians among the vehicles, so that a good share of pairs touch.
    scene = random_scene(seed, 60, 40)
    rng = np.random.default_rng(seed + 100)
    peds = []
    for k, ped in enumerate(scene.pedestrians):
        vehicle = scene.vehicles[k % len(scene.vehicles)]
        h = math.radians(vehicle.heading_deg)
        # Around the vehicle's footprint: some inside, some just off its sides and bumpers.
        back = float(rng.uniform(-1.0, vehicle.length_m + 1.0))
        side = float(rng.uniform(-vehicle.width_m, vehicle.width_m))
        x = vehicle.x_m - math.sin(h) * back - math.cos(h) * side
        y = vehicle.y_m - math.cos(h) * back + math.sin(h) * side
        peds.append(ped._replace(x_m=x, y_m=y, heading_deg=float(rng.uniform(0, 360))))
    return WorldSnapshot(1.0, scene.vehicles, tuple(peds))


@pytest.mark.parametrize("seed", range(6))
def test_touching_pairs_match_an_independent_polygon_test(seed: int) -> None:
    scene = _crowded(seed)
    expected = [
        (i, j)
        for i, v in enumerate(scene.vehicles)
        for j, p in enumerate(scene.pedestrians)
        if independent_touch(v, p)
    ]
    assert len(expected) > 10  # the scene does test contacts
    assert touching_pairs(scene.vehicles, scene.pedestrians) == expected  # 2400 pairs: the numpy pass
    # the same pass on the snapshot's shared columns (ContactMonitor's)
    columns = vehicle_columns(tuple(scene.vehicles))
    assert touching_pairs(scene.vehicles, scene.pedestrians, columns) == expected
    few = scene.pedestrians[:1]
    assert touching_pairs(scene.vehicles[:40], few) == [(i, j) for i, j in expected if j == 0 and i < 40]


def _av(x: float, speed: float = 10.0) -> VehicleState:
    return VehicleState("av", x, 0.0, 90.0, speed, 0.0, 4.45, 1.77)


def _ped(x: float, y: float = 0.0) -> PedestrianState:
    return PedestrianState("p0", x, y, 0.0, 1.2, 0.0, 0.215, 0.478)


def test_a_contact_is_reported_when_it_begins() -> None:
    monitor = ContactMonitor()
    assert monitor.update(WorldSnapshot(0.0, (_av(90.0),), (_ped(100.0),))) == []
    # The pedestrian's near side at 100 - 0.239 m: the bumper at 99.8 touches it.
    begun = monitor.update(WorldSnapshot(0.02, (_av(99.8),), (_ped(100.0),)))
    assert [(c.time_s, c.vehicle_id, c.ped_id, c.speed_mps, c.moving) for c in begun] == [
        (0.02, "av", "p0", 10.0, True)
    ]
    assert monitor.touching == {("av", "p0")}
    assert monitor.update(WorldSnapshot(0.04, (_av(100.0),), (_ped(100.0),))) == []  # continuing
    assert monitor.update(WorldSnapshot(0.06, (_av(100.0),), (_ped(100.0, 5.0),))) == []  # apart
    assert monitor.touching == frozenset()
    again = monitor.update(WorldSnapshot(0.08, (_av(100.0, speed=0.0),), (_ped(100.0),)))
    assert [(c.time_s, c.moving) for c in again] == [(0.08, False)]


def _controller() -> AVController:
    return AVController(
        "av", STRATEGIES["no_v2v"], BrakingConfig(), TTCConfig(), ChannelConfig(), SensorConfig(), 10.0, 0.02
    )


def test_after_a_collision_the_av_brakes_to_rest_and_stays() -> None:
    controller = _controller()
    decision = controller.decide(WorldSnapshot(0.0, (_av(0.0, 10.0),), ()), [], [], touching=True)
    assert decision is not None and decision.post_contact and decision.brake_decision
    assert decision.pressure_bar == 200.0 and decision.cmd_accel_mps2 == pytest.approx(-9.0)
    assert controller.collided_s == 0.0 and not controller.may_release
    # It no longer touches the pedestrian (who walked on) and knows of nobody: still full braking,
    # 10 / 9 s to rest, then at rest.
    for k in range(1, 101):
        speed = decision.cmd_speed_mps
        decision = controller.decide(WorldSnapshot(0.02 * k, (_av(0.0, speed),), ()), [], [])
        assert decision is not None and decision.post_contact and decision.pressure_bar == 200.0
        assert decision.cmd_speed_mps == pytest.approx(max(0.0, 10.0 - 9.0 * 0.02 * (k + 1)), abs=1e-9)
    assert decision.cmd_speed_mps == 0.0 and not controller.may_release


def test_a_standstill_contact_holds_the_av_while_it_lasts() -> None:
    controller = _controller()
    held = controller.decide(WorldSnapshot(1.0, (_av(0.0, 0.0),), ()), [], [], touching=True)
    assert held is not None and held.post_contact and held.cmd_speed_mps == 0.0
    assert controller.collided_s is None and not controller.may_release
    after = controller.decide(WorldSnapshot(1.02, (_av(0.0, 0.0),), ()), [], [])
    assert after is not None and not after.post_contact and controller.may_release
