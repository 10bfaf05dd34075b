"""The paper scene's variants on real libsumo: in both an unbraked AV strikes the pedestrian at every
speed; in the walking one the transmitter's yielding model stops it short of the pedestrian, at
the comfortable rate, at every speed (checked with the independent footprint test on the
trajectories)."""

from __future__ import annotations

import numpy as np
import pytest
from footprints import overlaps

from scenarios.config import RunConfig, apply_overrides
from scenarios.paper.run import run_paper_scene
from scenarios.paper.timeline import TRANSMITTER_ID, paper_timeline
from sumo_net import build_network, read_geometry
from v2v_controller.sensor import Detection
from v2v_controller.world import VehicleState
from v2v_controller.yielding import COMFORTABLE_DECEL_MPS2, YieldingDriver

pytestmark = pytest.mark.sumo

SPEEDS_MPH = [float(s) for s in range(10, 75, 5)]


def _config(speed_mph: float, variant: str, strategy: str = "no_v2v", **tables: dict) -> RunConfig:
    data = {"scene": {"av_speed_mph": speed_mph, "variant": variant}, "run": {"strategy": strategy}}
    for table, values in tables.items():
        data.setdefault(table, {}).update(values)
    return apply_overrides(RunConfig(), data)


@pytest.mark.parametrize("variant", ["waiting", "walking"])
@pytest.mark.parametrize("speed_mph", SPEEDS_MPH)
def test_an_unbraked_av_strikes_the_pedestrian(speed_mph: float, variant: str) -> None:
    config = _config(speed_mph, variant, braking={"enabled": False})
    summary = run_paper_scene(config).summary
    reach_s = 0.3 / config.scene.av_speed_mps + 0.02
    assert summary["collision"] and summary["impact_speed_mps"] == pytest.approx(config.scene.av_speed_mps)
    # It strikes at the timing rule's strike time: within the time its front needs for the
    # pedestrian's half body (0.24 m) before it, and three steps after (the placement's step lag).
    assert (
        summary["strike_time_s"] - reach_s <= summary["collision_time_s"] <= summary["strike_time_s"] + 0.06
    )


@pytest.mark.parametrize("speed_mph", SPEEDS_MPH)
def test_the_yielding_transmitter_stops_short_of_the_pedestrian(speed_mph: float) -> None:
    config = _config(speed_mph, "walking", strategy="v2v")
    result = run_paper_scene(config, trajectories=True)
    series, trajectories = result.series, result.trajectories
    assert trajectories is not None
    touching = overlaps(trajectories)
    assert not (touching["vehicle_id"] == TRANSMITTER_ID).any()
    # At rest before the pedestrian's path (the crossing's centre less half the body's width),
    # and at its planned stop, 1 m before the stop line.
    at_rest = series[series["tx_speed_mps"] <= 1e-6]
    assert len(at_rest) and at_rest["tx_x_m"].max() < 600.0 - 0.478 / 2
    assert at_rest["tx_x_m"].iloc[0] == pytest.approx(597.0, abs=0.05)
    # It never needs more than the comfortable deceleration (a step's rounding aside), and it rests
    # before the pedestrian steps off the kerb (into the transmitter's lane, y > -7.32 - 0.239).
    decel = -np.diff(series["tx_speed_mps"].to_numpy()) / 0.02
    assert decel.max() <= COMFORTABLE_DECEL_MPS2 * 1.05
    stepped_out = series.loc[series["ped_y_m"] + 0.478 / 2 > -7.32, "t_s"].iloc[0]
    assert at_rest["t_s"].iloc[0] < stepped_out


def test_the_walking_pedestrian_starts_on_the_sidewalk_and_walks_continuously() -> None:
    config = _config(45, "walking")
    timeline = paper_timeline(config, read_geometry(build_network(config.road)))
    assert timeline.ped_wait_y_m == pytest.approx(-7.32 - 1.0)  # 1 m behind the kerb
    states = [
        timeline.ped_state(t) for t in np.arange(timeline.ped_walk_time_s, timeline.ped_done_time_s, 0.02)
    ]
    assert all(s is not None and s[3] == pytest.approx(config.scene.ped_speed_mps) for s in states)
    # The transmitter's plan: it starts braking v^2/2b before its stop, v/b before it rests.
    v = timeline.transmitter_speed_mps
    assert timeline.transmitter_rest_time_s - timeline.transmitter_brake_time_s == pytest.approx(v / 3.4)
    assert timeline.ped_appear_time_s <= timeline.transmitter_brake_time_s - config.scene.ped_notice_s + 1e-9


def test_the_waiting_variant_keeps_its_run_ids() -> None:
    default = RunConfig()
    assert (
        _config(45, "waiting", strategy="v2v").run_id()
        == default.run_id()
        == "45mph_v2v_" + default.digest()[:8]
    )
    assert _config(45, "walking", strategy="v2v").run_id() != default.run_id()


def _vehicle(x_m: float, speed_mps: float) -> VehicleState:
    return VehicleState("tx", x_m, -5.49, 90.0, speed_mps, 0.0, 5.14, 1.95)


def _pedestrian(x_m: float = 600.0, y_m: float = -8.0) -> Detection:
    return Detection("tx", "ped", "pedestrian", x_m, y_m, 0.0, 1.2, 0.0, 1.0)


def test_the_yielding_model_brakes_at_the_last_comfortable_moment_and_stays_at_rest() -> None:
    driver = YieldingDriver("tx", stop_x_m=597.0, lane_far_y_m=-3.66)
    v = 20.0
    comfortable_m = v * v / (2 * 3.4)  # 58.8 m
    assert driver.speed_mps(_vehicle(597.0 - comfortable_m - 1.0, v), [_pedestrian()], 0.0, 0.02) is None
    assert driver.speed_mps(_vehicle(597.0 - 10.0, v), None, 0.0, 0.02) is None  # sees nobody: keeps going
    assert driver.speed_mps(_vehicle(597.0 - comfortable_m, v), [_pedestrian(y_m=-2.0)], 0.0, 0.02) is None
    command = driver.speed_mps(_vehicle(597.0 - comfortable_m + 0.01, v), [_pedestrian()], 1.0, 0.02)
    assert command == pytest.approx(v - 3.4 * 0.02, rel=1e-3) and driver.braking_since_s == 1.0
    assert driver.speed_mps(_vehicle(597.0, 0.0), None, 9.0, 0.02) == 0.0  # at rest, it stays
