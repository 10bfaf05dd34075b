"""The bulk sensing path equals the per-pair reference, and the suite equals sensors run one by one."""

from __future__ import annotations

import numpy as np
import pytest
from scenes import random_scene

from v2v_controller.collision import footprint_clearance_m, footprint_clearance_many_m
from v2v_controller.geometry import segment_hits_box, segments_hit_boxes_pairwise
from v2v_controller.sensing import SensorSuite, visible_shares_batch
from v2v_controller.sensor import PedestrianSensor, SensorConfig, visible_share
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot


@pytest.mark.parametrize("seed", range(6))
def test_batch_shares_equal_the_per_pair_reference(seed: int) -> None:
    snapshot = random_scene(seed, vehicles=60, peds=4)
    config = SensorConfig(range_m=120.0, fov_deg=120.0, mount_forward_m=-1.0 if seed % 2 else 0.0)
    rows = [(o, p) for o in range(len(snapshot.vehicles)) for p in range(len(snapshot.pedestrians))]
    obs = np.array([o for o, _ in rows])
    ped = np.array([p for _, p in rows])
    batch = visible_shares_batch(snapshot.vehicles, obs, ped, snapshot.pedestrians, config)
    reference = [
        visible_share(snapshot.vehicles[o], snapshot.pedestrians[p], snapshot.vehicles, config)
        for o, p in rows
    ]
    np.testing.assert_array_equal(batch, np.array(reference))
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


def test_pairwise_segment_test_equals_the_scalar_one() -> None:
    rng = np.random.default_rng(5)
    count = 4000
    starts, ends = rng.uniform(-10, 10, (count, 2)), rng.uniform(-10, 10, (count, 2))
    centres = rng.uniform(-5, 5, (count, 2))
    angles = rng.uniform(0, 2 * np.pi, count)
    axes = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    half_l, half_w = rng.uniform(0.5, 3, count), rng.uniform(0.3, 1.2, count)
    got = segments_hit_boxes_pairwise(starts, ends, centres, axes, half_l, half_w)
    want = [
        segment_hits_box(
            *starts[i].tolist(), *ends[i].tolist(), *centres[i].tolist(), *axes[i].tolist(),
            half_l[i], half_w[i],
        )
        for i in range(count)
    ]  # fmt: skip
    np.testing.assert_array_equal(got, want)
    assert 0.1 < got.mean() < 0.9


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
