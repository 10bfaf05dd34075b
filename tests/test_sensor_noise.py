"""Sensor realism: Gaussian position and velocity error and a detection probability, drawn from the
run's seeded generator. Off by default (the paper's ideal sensors), when it draws nothing at all."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenes import random_scene

from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import ChannelConfig
from v2v_controller.controller import TTCConfig
from v2v_controller.cosim import ControllerSetup, CoSimulation
from v2v_controller.sensing import SensorSuite
from v2v_controller.sensor import Detection, PedestrianSensor, SensorConfig
from v2v_controller.strategy import STRATEGIES
from v2v_controller.validation import ConfigError
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot

STEP_S = 0.02
OBSERVER = VehicleState("av", 0.0, 0.0, 90.0, 10.0, 0.0, 4.45, 1.77)
# In plain view 30 m ahead, walking across.
WALKER = PedestrianState("p0", 30.0, 0.5, 0.1, 1.2, 0.0, 0.215, 0.478)
# Four pedestrians for sensor.update's statistics (given shares, no geometry).
CROWD = tuple(PedestrianState(f"p{k}", 20.0 + k, 0.5 * k, 0.1 * k, 1.2, 0.0, 0.215, 0.478) for k in range(4))


def _state(rng: np.random.Generator) -> object:
    return rng.bit_generator.state


def _plain_view(k: int) -> WorldSnapshot:
    return WorldSnapshot(k * STEP_S, (OBSERVER,), (WALKER,))


def _moving_scenes(seed: int, steps: int, vehicles: int, peds: int) -> list[WorldSnapshot]:
    """Vehicles driving, some leaving for a while, pedestrians appearing and walking."""
    base = random_scene(seed, vehicles, peds)
    scenes = []
    for k in range(steps):
        cars = tuple(
            v._replace(x_m=v.x_m + (0.3 if v.heading_deg < 180 else -0.3) * k)
            for i, v in enumerate(base.vehicles)
            if not (i % 7 == 0 and 10 <= k < 25)
        )
        walkers = tuple(
            p._replace(y_m=p.y_m + 0.024 * k) for j, p in enumerate(base.pedestrians) if k >= 5 * j
        )
        scenes.append(WorldSnapshot(time_s=1.0 + STEP_S * k, vehicles=cars, pedestrians=walkers))
    return scenes


def _run_suite(
    config: SensorConfig, seed: int, scenes: list[WorldSnapshot]
) -> list[dict[str, list[Detection]]]:
    suite = SensorSuite(config, equipped=None, rng=np.random.default_rng(seed))
    return [suite.observe(snapshot) for snapshot in scenes]


NOISY = SensorConfig(
    detection_latency_s=0.04, position_sigma_m=0.3, velocity_sigma_mps=0.2, detection_probability=0.8
)


# --------------------------------------------------------------------------------------------------
# Off by default: no draws, exact reports


def test_defaults_are_ideal() -> None:
    config = SensorConfig()
    assert (config.position_sigma_m, config.velocity_sigma_mps, config.detection_probability) == (
        0.0,
        0.0,
        1.0,
    )
    assert not config.draws_random
    assert SensorConfig(position_sigma_m=0.1).draws_random
    assert SensorConfig(velocity_sigma_mps=0.1).draws_random
    assert SensorConfig(detection_probability=0.9).draws_random


def test_defaults_draw_nothing() -> None:
    """With every realism key at its default the generator is never touched (so the channel's
    draws, and every existing result, are unchanged) and the reports are exact."""
    config = SensorConfig(detection_latency_s=0.0)
    rng = np.random.default_rng(11)
    before = _state(rng)
    suite = SensorSuite(config, equipped=None, rng=rng)
    alone = PedestrianSensor("av", config, rng=rng)
    reports = 0
    for k in range(300):
        for detections in (suite.observe(_plain_view(k))["av"], alone.observe(_plain_view(k))):
            assert detections is not None and len(detections) == 1
            d = detections[0]
            assert (d.x_m, d.y_m, d.vx_mps, d.vy_mps) == (
                WALKER.x_m,
                WALKER.y_m,
                WALKER.vx_mps,
                WALKER.vy_mps,
            )
            reports += 1
    assert reports == 600
    for snapshot in _moving_scenes(2, 40, vehicles=40, peds=3):  # the bulk path, too
        suite.observe(snapshot)
    assert _state(rng) == before


def test_ideal_sensor_needs_no_generator() -> None:
    assert PedestrianSensor("av", SensorConfig(detection_latency_s=0.0)).observe(_plain_view(0))
    assert SensorSuite(SensorConfig(), equipped=None).rng is None


# --------------------------------------------------------------------------------------------------
# Gaussian errors


def _errors(config: SensorConfig, seed: int, updates: int) -> np.ndarray:
    """(reports, 4) errors of x, y, vx, vy over `updates` updates of four always-visible pedestrians."""
    sensor = PedestrianSensor("av", config, rng=np.random.default_rng(seed))
    shares = {ped.ped_id: 1.0 for ped in CROWD}
    truth = {ped.ped_id: (ped.x_m, ped.y_m, ped.vx_mps, ped.vy_mps) for ped in CROWD}
    rows = []
    for k in range(updates):
        for d in sensor.update(k * STEP_S, CROWD, shares):
            x, y, vx, vy = truth[d.object_id]
            rows.append((d.x_m - x, d.y_m - y, d.vx_mps - vx, d.vy_mps - vy))
    return np.array(rows)


def test_errors_have_the_configured_mean_and_deviation() -> None:
    sigma_p, sigma_v = 0.3, 0.2
    errors = _errors(
        SensorConfig(detection_latency_s=0.0, position_sigma_m=sigma_p, velocity_sigma_mps=sigma_v), 5, 5000
    )
    n = len(errors)
    assert n == 4 * 5000  # every report made (probability 1)
    sigmas = np.array([sigma_p, sigma_p, sigma_v, sigma_v])
    # 5 standard errors: the mean's is sigma / sqrt(n), the standard deviation's about sigma / sqrt(2n).
    np.testing.assert_array_less(np.abs(errors.mean(axis=0)), 5.0 * sigmas / math.sqrt(n))
    np.testing.assert_array_less(np.abs(errors.std(axis=0, ddof=1) - sigmas), 5.0 * sigmas / math.sqrt(2 * n))
    # Independent components: every correlation within 5 standard errors (1 / sqrt(n)) of 0.
    correlation = np.corrcoef(errors.T)
    assert np.all(np.abs(correlation[~np.eye(4, dtype=bool)]) < 5.0 / math.sqrt(n))
    # Gaussian: the share within one sigma is 68.27 %.
    within = np.mean(np.abs(errors) <= sigmas, axis=0)
    p1 = math.erf(1.0 / math.sqrt(2.0))
    np.testing.assert_array_less(np.abs(within - p1), 5.0 * math.sqrt(p1 * (1.0 - p1) / n))


@pytest.mark.parametrize(("sigma_p", "sigma_v"), [(0.5, 0.0), (0.0, 0.4)])
def test_each_error_is_independent_of_the_other(sigma_p: float, sigma_v: float) -> None:
    """Position error alone leaves velocities exact, and the other way round."""
    errors = _errors(
        SensorConfig(detection_latency_s=0.0, position_sigma_m=sigma_p, velocity_sigma_mps=sigma_v), 3, 500
    )
    assert np.all(errors[:, :2] == 0.0) == (sigma_p == 0.0)
    assert np.all(errors[:, 2:] == 0.0) == (sigma_v == 0.0)
    spread = errors.std(axis=0)
    assert np.all(np.abs(spread - [sigma_p, sigma_p, sigma_v, sigma_v]) < 0.1)


def test_draw_order_is_report_then_position_then_velocity() -> None:
    """Pedestrians in snapshot order; per report: the Bernoulli, then 2 position, then 2 velocity
    normals; a missed report draws no errors."""
    p, sigma_p, sigma_v = 0.6, 0.3, 0.2
    config = SensorConfig(
        detection_latency_s=0.0, position_sigma_m=sigma_p, velocity_sigma_mps=sigma_v, detection_probability=p
    )
    sensor = PedestrianSensor("av", config, rng=np.random.default_rng(8))
    reference = np.random.default_rng(8)
    shares = {ped.ped_id: 1.0 for ped in CROWD}
    missed = 0
    for k in range(200):
        got = sensor.update(k * STEP_S, CROWD, shares)
        expected = []
        for ped in CROWD:
            if reference.random() >= p:
                missed += 1
                continue
            dx, dy = reference.normal(0.0, sigma_p, 2).tolist()
            dvx, dvy = reference.normal(0.0, sigma_v, 2).tolist()
            expected.append(
                Detection(
                    "av", ped.ped_id, "pedestrian", ped.x_m + dx, ped.y_m + dy,
                    ped.vx_mps + dvx, ped.vy_mps + dvy, k * STEP_S, 1.0,
                )
            )  # fmt: skip
        assert got == expected
    assert 0 < missed < 800
    assert _state(sensor.rng) == _state(reference)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------------
# Detection probability


def test_report_fraction_is_the_detection_probability() -> None:
    p, updates = 0.7, 10000
    sensor = PedestrianSensor("av", SensorConfig(detection_latency_s=0.0, detection_probability=p),
                              rng=np.random.default_rng(21))  # fmt: skip
    reports = [sensor.update(k * STEP_S, (WALKER,), {"p0": 1.0}) for k in range(updates)]
    made = [len(r) for r in reports]
    assert set(made) == {0, 1}
    fraction = sum(made) / updates
    assert abs(fraction - p) < 5.0 * math.sqrt(p * (1.0 - p) / updates)
    # A miss drops the report only: positions are exact (no sigma), and misses are not clustered
    # (a report follows a miss as often as any other update has one).
    assert all((d.x_m, d.y_m) == (WALKER.x_m, WALKER.y_m) for r in reports for d in r)
    after_miss = [made[k + 1] for k in range(updates - 1) if made[k] == 0]
    assert abs(np.mean(after_miss) - p) < 5.0 * math.sqrt(p * (1.0 - p) / len(after_miss))


def test_a_miss_does_not_reset_the_confirmation() -> None:
    """Confirmation takes 0.1 s (5 updates) of visibility; a missed report afterwards keeps the
    pedestrian confirmed, so the very next update may report it again."""
    config = SensorConfig(detection_latency_s=0.1, detection_probability=0.5)
    rng = np.random.default_rng(4)
    sensor = PedestrianSensor("av", config, rng=rng)
    before = _state(rng)
    for k in range(5):
        assert sensor.observe(_plain_view(k)) == []  # still confirming: nothing to report, no draw
    assert _state(rng) == before
    results = [sensor.observe(_plain_view(k)) for k in range(5, 205)]
    assert sensor.visible_since_s == {"p0": 0.0}  # confirmed since t = 0 throughout
    counts = [len(r or []) for r in results]
    assert 0 < sum(counts) < len(counts)
    # A report right after a miss: with a reset it would need another 5 updates.
    assert any(counts[k] == 0 and counts[k + 1] == 1 for k in range(len(counts) - 1))
    assert sensor.last_shares == {"p0": 1.0}


def test_hiding_still_resets_the_confirmation() -> None:
    """The tracker follows visibility as before: hidden, the pedestrian must be confirmed afresh."""
    config = SensorConfig(detection_latency_s=0.04, detection_probability=0.999999)
    sensor = PedestrianSensor("av", config, rng=np.random.default_rng(1))
    for k in range(3):
        sensor.observe(_plain_view(k))
    blocker = VehicleState("c1", 20.0, 0.0, 90.0, 0.0, 0.0, 5.0, 2.0)
    assert sensor.observe(WorldSnapshot(3 * STEP_S, (OBSERVER, blocker), (WALKER,))) == []
    assert sensor.visible_since_s == {}
    assert sensor.observe(_plain_view(4)) == [] and sensor.observe(_plain_view(5)) == []
    assert sensor.observe(_plain_view(6))


# --------------------------------------------------------------------------------------------------
# Seeds, and the suite against sensors run one by one


def test_same_seed_same_detections_different_seed_different() -> None:
    scenes = _moving_scenes(4, 60, vehicles=40, peds=3)
    first = _run_suite(NOISY, 7, scenes)
    assert sum(len(d) for step in first for d in step.values()) > 100
    assert _run_suite(NOISY, 7, scenes) == first
    other = _run_suite(NOISY, 8, scenes)
    assert other != first
    # Only the draws differ: the same vehicles update in the same steps.
    assert [set(step) for step in other] == [set(step) for step in first]


@pytest.mark.parametrize(
    ("scene_seed", "vehicles", "peds", "period_s"),
    [
        pytest.param(4, 40, 3, 0.02, id="bulk"),  # every step through visible_shares_batch
        pytest.param(4, 40, 3, 0.06, id="bulk-slow-sensor"),
        pytest.param(1, 6, 2, 0.02, id="mixed"),  # some steps batched, some per pair
        pytest.param(1, 3, 2, 0.02, id="few-pairs"),  # every step per pair (sensor.visible_share)
    ],
)
def test_suite_equals_separate_sensors_with_noise(
    scene_seed: int, vehicles: int, peds: int, period_s: float
) -> None:
    """The suite (bulk numpy path or few-pair path, idle fast paths) and one sensor per vehicle,
    updated in snapshot order from a generator with the same seed, give identical detections,
    noise included, and leave their generators in the same state."""
    config = SensorConfig(
        update_period_s=period_s, detection_latency_s=0.04, position_sigma_m=0.3, velocity_sigma_mps=0.2,
        detection_probability=0.8,
    )  # fmt: skip
    suite_rng, alone_rng = np.random.default_rng(99), np.random.default_rng(99)
    suite = SensorSuite(config, equipped=None, rng=suite_rng)
    alone: dict[str, PedestrianSensor] = {}
    found = 0
    for snapshot in _moving_scenes(scene_seed, 60, vehicles, peds):
        together = suite.observe(snapshot)
        present = {vehicle.vehicle_id for vehicle in snapshot.vehicles}
        for vehicle_id, sensor in alone.items():
            if vehicle_id not in present:
                assert sensor.observe(snapshot) is None
        for vehicle in snapshot.vehicles:
            sensor = alone.setdefault(
                vehicle.vehicle_id, PedestrianSensor(vehicle.vehicle_id, config, rng=alone_rng)
            )
            expected = sensor.observe(snapshot)
            got = together.get(vehicle.vehicle_id)
            assert got == expected if expected else not got
            found += len(expected or [])
    assert found > 0
    assert _state(suite_rng) == _state(alone_rng)
    assert _state(suite_rng) != _state(np.random.default_rng(99))


def test_cosimulation_gives_the_sensors_its_generator() -> None:
    rng = np.random.default_rng(3)
    config = SensorConfig(detection_latency_s=0.0, position_sigma_m=0.5)
    cosim = CoSimulation(
        ControllerSetup(av_ids=("av",), sensor_ids=None, transmitter_ids=None),
        STRATEGIES["v2v"], config, ChannelConfig(), BrakingConfig(), TTCConfig(), STEP_S, rng,
    )  # fmt: skip
    assert cosim.suite.rng is rng
    outcome = cosim.step(_plain_view(0))
    (detection,) = outcome.detections["av"]
    assert (detection.x_m, detection.y_m) != (WALKER.x_m, WALKER.y_m)
    reference = np.random.default_rng(3)
    reference.spawn(2)  # what the channel takes (it leaves the parent's draws alone)
    dx, dy = reference.normal(0.0, 0.5, 2).tolist()
    assert (detection.x_m, detection.y_m) == (WALKER.x_m + dx, WALKER.y_m + dy)


# --------------------------------------------------------------------------------------------------
# Validation and the generator requirement


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("position_sigma_m", -0.1),
        ("position_sigma_m", math.nan),
        ("position_sigma_m", math.inf),
        ("position_sigma_m", "0.1"),
        ("velocity_sigma_mps", -1.0),
        ("velocity_sigma_mps", math.inf),
        ("velocity_sigma_mps", True),
        ("detection_probability", 0.0),
        ("detection_probability", -0.5),
        ("detection_probability", 1.5),
        ("detection_probability", math.nan),
        ("detection_probability", None),
    ],
)
def test_invalid_values_name_the_key(key: str, value: object) -> None:
    with pytest.raises(ConfigError) as error:
        SensorConfig(**{key: value})  # type: ignore[arg-type]
    assert error.value.field == f"sensor.{key}"
    assert f"sensor.{key}" in str(error.value)


def test_valid_edge_values() -> None:
    SensorConfig(position_sigma_m=0.0, velocity_sigma_mps=0.0, detection_probability=1.0)
    SensorConfig(position_sigma_m=2, velocity_sigma_mps=1e-9, detection_probability=1e-9)


@pytest.mark.parametrize(
    "config",
    [
        SensorConfig(position_sigma_m=0.1),
        SensorConfig(velocity_sigma_mps=0.1),
        SensorConfig(detection_probability=0.9),
    ],
    ids=["position", "velocity", "probability"],
)
def test_realism_without_a_generator_raises(config: SensorConfig) -> None:
    with pytest.raises(ValueError, match="random generator"):
        PedestrianSensor("av", config)
    with pytest.raises(ValueError, match="random generator"):
        SensorSuite(config, equipped=None)
    with pytest.raises(ValueError, match="random generator"):
        SensorSuite(config, equipped=None, rng=None)
