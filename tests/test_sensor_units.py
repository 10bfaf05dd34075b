"""A vehicle's set of sensor units: no blind spot beside the front corners, the bulk path equal to
the per-pair reference for every mount, merged reports, and the [[sensor.extra_units]] tables."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scenes import batch_and_reference, random_scene

from scenarios.config import RunConfig, apply_overrides
from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import ChannelConfig
from v2v_controller.collision import footprint_clearance_m
from v2v_controller.controller import TTCConfig
from v2v_controller.cosim import ControllerSetup, CoSimulation
from v2v_controller.sensing import SensorSet
from v2v_controller.sensor import NEAR_FIELD_UNITS, SensorConfig, SensorUnit, sensor_origin
from v2v_controller.strategy import STRATEGIES
from v2v_controller.validation import ConfigError
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot


@pytest.mark.parametrize("unit", (*NEAR_FIELD_UNITS, SensorUnit("odd", -0.7, "left", 0.3, 33.0, 60.0, 120.0)))
def test_batch_shares_equal_the_per_pair_reference_for_every_mount(unit: SensorUnit) -> None:
    config = SensorConfig(extra_units=(unit,)).units()[1]
    for seed in range(3):
        snapshot = random_scene(seed, vehicles=60, peds=4)
        batch, reference = batch_and_reference(snapshot.vehicles, snapshot.pedestrians, config)
        np.testing.assert_array_equal(batch, reference)


def test_side_mounts_sit_on_the_body_side_lines() -> None:
    car = VehicleState("c", 10.0, 0.0, 90.0, 0.0, 0.0, 4.45, 1.77)
    left, right = (SensorConfig(extra_units=NEAR_FIELD_UNITS).units()[k] for k in (2, 3))
    assert sensor_origin(car, left) == pytest.approx((10.0 - 1.9, 1.77 / 2))
    assert sensor_origin(car, right) == pytest.approx((10.0 - 1.9, -1.77 / 2))


def _detected(config: SensorConfig, av: VehicleState, ped: PedestrianState) -> bool:
    """Whether the AV's sensor set reports the pedestrian after its confirmation time (at rest)."""
    suite = SensorSet(config, equipped=("av",))
    found = {}
    for k in range(round(config.detection_latency_s / 0.02) + 2):
        found = suite.observe(WorldSnapshot(0.02 * k, (av,), (ped,)))
    return any(d.object_id == ped.ped_id for d in found.get("av", []))


def _around_front_half(av: VehicleState) -> list[PedestrianState]:
    """Pedestrians (two headings) on a 0.4 m grid whose footprints lie within (0, 5] m of the front
    half of the AV's footprint and do not touch the AV; not behind its rear bumper (there the rear
    half stands between them and the front half, and no unit looks back: nothing behind the AV
    changes its braking).
    """
    front_half = av._replace(length_m=av.length_m / 2.0)
    peds = []
    for dx in np.arange(-av.length_m, 5.51, 0.4):
        for dy in np.arange(-av.width_m / 2 - 5.5, av.width_m / 2 + 5.51, 0.4):
            for heading in (0.0, 90.0):
                ped = PedestrianState("p", av.x_m + dx, av.y_m + dy, 0.0, 0.0, heading, 0.215, 0.478, 1.7)
                if footprint_clearance_m(av, ped) > 0.0 and footprint_clearance_m(front_half, ped) <= 5.0:
                    peds.append(ped)
    return peds


@pytest.mark.parametrize(("length_m", "width_m"), [(4.45, 1.77), (8.5, 2.5)], ids=["rx8", "truck"])
def test_an_unoccluded_pedestrian_near_the_front_half_is_detected(length_m: float, width_m: float) -> None:
    av = VehicleState("av", 100.0, 0.0, 90.0, 0.0, 0.0, length_m, width_m)
    peds = _around_front_half(av)
    assert len(peds) > 800
    missed = [
        (round(p.x_m - av.x_m, 2), round(p.y_m, 2), p.heading_deg)
        for p in peds
        if not _detected(SensorConfig(), av, p)
    ]
    assert missed == []
    # The single forward unit of the first version (90 degrees at the bumper centre) was blind there.
    single = SensorConfig(extra_units=())
    blind = [p for p in peds if not _detected(single, av, p)]
    assert len(blind) > len(peds) / 3
    assert any(0.0 < p.x_m - av.x_m < 1.0 and abs(p.y_m) < width_m for p in blind), (
        "right in front of a corner"
    )


def test_a_vehicle_reports_what_any_unit_confirms() -> None:
    av = VehicleState("av", 100.0, 0.0, 90.0, 10.0, 0.0, 4.45, 1.77)
    beside = PedestrianState("p", 99.0, -2.0, 0.0, 0.0, 0.0, 0.215, 0.478)  # right of the front corner
    ahead = PedestrianState("q", 130.0, 0.0, 0.0, 0.0, 0.0, 0.215, 0.478)
    suite = SensorSet(SensorConfig(detection_latency_s=0.0), equipped=None)
    found = suite.observe(WorldSnapshot(0.0, (av,), (beside, ahead)))
    assert sorted(d.object_id for d in found["av"]) == ["p", "q"]
    assert suite.shares("av") == {"p": 1.0, "q": 1.0}
    assert "p" not in suite.sensors["av"].last_shares  # the forward unit alone does not see it


def test_a_slower_unit_keeps_its_report_until_its_next_update() -> None:
    slow = SensorUnit("slow", range_m=30.0, fov_deg=360.0, update_period_s=0.1)
    config = SensorConfig(detection_latency_s=0.0, fov_deg=10.0, extra_units=(slow,))
    av = VehicleState("av", 100.0, 0.0, 90.0, 0.0, 0.0, 4.45, 1.77)
    beside = PedestrianState("p", 100.0, -5.0, 0.0, 0.0, 0.0, 0.215, 0.478)  # only the slow unit
    ahead = PedestrianState("q", 120.0, 0.0, 0.0, 0.0, 0.0, 0.215, 0.478)  # the forward unit too
    suite = SensorSet(config, equipped=None)
    measured = []
    for k in range(12):
        found = {d.object_id: d for d in suite.observe(WorldSnapshot(0.02 * k, (av,), (beside, ahead)))["av"]}
        assert found["q"].measurement_time_s == pytest.approx(0.02 * k)
        measured.append(found["p"].measurement_time_s)
    # The forward unit reports every step; with it goes the slow unit's last detection while it is
    # valid (one slow period, 0.1 s); the slow unit measures at 0, 0.1 and 0.2 s.
    assert measured == pytest.approx([0.0] * 5 + [0.1] * 5 + [0.2] * 2)


def test_extra_units_load_from_toml_tables() -> None:
    data = {
        "sensor": {
            "extra_units": [
                {"name": "corner", "mount_side": "right", "yaw_deg": -45, "range_m": 80, "fov_deg": 150},
            ]
        }
    }
    config = apply_overrides(RunConfig(), data)
    (unit,) = config.sensor.extra_units
    assert unit == SensorUnit("corner", 0.0, "right", 0.0, -45.0, 80.0, 150.0, 0.02)
    assert isinstance(unit.yaw_deg, float)
    none = apply_overrides(RunConfig(), {"sensor": {"extra_units": []}})
    assert none.sensor.extra_units == () and len(none.sensor.units()) == 1
    assert config.digest() != none.digest() != RunConfig().digest()


@pytest.mark.parametrize(
    ("units", "field"),
    [
        ([{"name": "a", "range_km": 3}], "sensor.extra_units[0].range_km"),
        ([{"name": "a", "mount_side": "top"}], "sensor.extra_units[a].mount_side"),
        ([{"name": "a", "fov_deg": 0}], "sensor.extra_units[a].fov_deg"),
        ([{"range_m": 3}], "sensor.extra_units[0]"),
        ([{"name": "a"}, {"name": "a"}], "sensor.extra_units"),
        (["front"], "sensor.extra_units[0]"),
    ],
)
def test_bad_extra_units_name_the_key(units: list, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), {"sensor": {"extra_units": units}})
    assert str(info.value).startswith(field + ":")


def test_units_share_the_occlusion_model() -> None:
    config = SensorConfig(visible_share=0.75, detection_latency_s=0.3, mount_height_m=1.2)
    for unit in config.units():
        assert (unit.visible_share, unit.detection_latency_s, unit.mount_height_m) == (0.75, 0.3, 1.2)
        assert unit.extra_units == ()
    assert dataclasses.replace(config, extra_units=()).units()[0] == config.units()[0]
    assert math.isclose(config.longest_period_s, 0.02)


def test_a_vehicle_that_leaves_the_snapshot_reports_that_it_holds_nothing() -> None:
    """A vehicle tracking a pedestrian that leaves the snapshot (the region read around
    pedestrians) says at once that it holds no detection; back, and seeing nothing, it is left out.
    Before, it was left out at both steps, and the V2V sender kept its last report and sent
    detections from before it left (a density run's messages then depended on the read region)."""
    config = SensorConfig(detection_latency_s=0.0)
    car = VehicleState("car", 0.0, 0.0, 90.0, 0.0, 0.0, 4.45, 1.77)
    ped = PedestrianState("p", 20.0, 0.0, 0.0, 0.0, 0.0, 0.215, 0.478)
    units = SensorSet(config, equipped=("car",))
    seen = units.observe(WorldSnapshot(0.0, (car,), (ped,)))
    assert [d.object_id for d in seen["car"]] == ["p"]
    assert units.observe(WorldSnapshot(0.02, (), (ped,))) == {"car": []}  # away: nothing held
    assert units.observe(WorldSnapshot(0.04, (car,), ())) == {}  # back, nothing in view


def test_a_sender_that_was_away_does_not_send_what_it_saw_before() -> None:
    """The co-simulation broadcasts each sensing vehicle's latest report. A transmitter that sees a
    pedestrian, leaves the snapshot (the region read around pedestrians) and comes back seeing
    nothing sends nothing measured before it left (it used to re-send its old report every step)."""

    cosim = CoSimulation(
        ControllerSetup(av_ids=("av",), sensor_ids=("tx",), transmitter_ids=None),
        STRATEGIES["v2v"], SensorConfig(detection_latency_s=0.0), ChannelConfig(), BrakingConfig(),
        TTCConfig(), 0.02, np.random.default_rng(0),
    )  # fmt: skip
    sent: list[tuple[float, float]] = []  # (send time, measurement time)
    broadcast = cosim.channel.broadcast_many

    def spy(sends: list, receivers: list, time_s: float) -> None:
        sent.extend((time_s, d.measurement_time_s) for _, detections in sends for d in detections)
        broadcast(sends, receivers, time_s)

    cosim.channel.broadcast_many = spy  # type: ignore[method-assign]
    av = VehicleState("av", -100.0, 0.0, 90.0, 10.0, 0.0, 4.45, 1.77)
    ped = PedestrianState("p", 20.0, 0.0, 0.0, 0.0, 0.0, 0.215, 0.478)
    seeing = VehicleState("tx", 0.0, 0.0, 90.0, 10.0, 0.0, 4.45, 1.77)
    facing_away = seeing._replace(x_m=-60.0, heading_deg=270.0)  # back, out of every unit's view
    steps = [(seeing,)] * 5 + [()] * 5 + [(facing_away,)] * 10
    for k, vehicles in enumerate(steps):
        cosim.step(WorldSnapshot(0.02 * k, (av, *vehicles), (ped,)))
    left_s = 0.02 * 4
    assert sent and max(t for t, _ in sent) <= left_s + 1e-9  # sent while it saw the pedestrian
    assert all(measured <= sent_s for sent_s, measured in sent)
