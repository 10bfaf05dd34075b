"""The density scenario: the plan it draws, its configuration errors, parked occluders, the hand-back
rule, and small seeded runs on real libsumo (equipped vehicles detect, AVs brake, results repeat)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from footprints import first_contacts

from scenarios.config import RunConfig, apply_overrides
from scenarios.density.plan import (
    VEHICLE_TYPES,
    DensityConfig,
    crossing_path,
    density_routes_xml,
    insertion_headway_s,
    parked_vehicles,
    pedestrian_at,
    plan_density,
)
from scenarios.density.run import run_density
from scenarios.sumo.adapter import SumoOptions, SumoSession
from scenarios.trajectories import TRAJECTORY_COLUMNS
from sumo_net import RoadSpec, build_network, read_geometry
from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import ChannelConfig
from v2v_controller.controller import AVController, TTCConfig
from v2v_controller.sensor import Detection, SensorConfig, visible_share
from v2v_controller.strategy import get_strategy
from v2v_controller.validation import ConfigError
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot

pytestmark = pytest.mark.sumo  # runs real SUMO

ROAD = RoadSpec(length_m=1200.0, crossing_x_m=600.0)

# The density row as published (its order is part of every stored record): the declared
# measures (scenarios.density.measures) must give exactly these columns.
DENSITY_COLUMNS: tuple[str, ...] = (
    "run_id", "scenario", "speed_mph", "strategy", "latency_s", "latency_distribution",
    "loss_probability", "seed", "flow_veh_per_h_per_lane", "equipped_share", "av_share",
    "ped_rate_per_h", "parked_per_side", "height_aware", "v2v_model", "vehicles_planned", "avs_planned",
    "equipped_planned", "avs_seen", "max_vehicles", "pedestrians", "encounters", "conflicts",
    "collisions", "collision_rate", "conflict_rate", "standstill_contacts", "impact_speed_mean_mps",
    "impact_speed_max_mps", "min_ttc_s", "min_gap_m", "lead_time_mean_s", "v2v_first_share",
    "v2v_first_encounters",
    "braking_avs", "peak_decel_max_mps2", "peak_decel_mean_mps2", "peak_jerk_max_mps3",
    "hard_braking_mean_s",
    "brake_episodes", "followed_episodes", "follower_min_gap_m", "follower_min_ttc_s",
    "follower_max_drac_mps2", "follower_contacts", "rear_end_conflicts", "rear_end_conflict_rate",
    "rear_end_collisions",
    "av_rear_end_collisions", "human_ped_contacts", "human_ped_collisions", "sumo_av_ped_contacts",
    "sumo_disagreements", "v2v_age_mean_s", "vehicles_departed",
    "depart_delay_mean_s", "depart_delay_max_s", "messages_sent",
    "messages_delivered", "messages_lost", "messages_out_of_range", "messages_too_old",
    "cbr_mean", "cbr_p95", "load_mean", "packet_bytes_mean", "pdr_50m", "pdr_100m", "pdr_200m",
    "latency_mean_ms", "latency_p95_ms",
    "cam_packets", "cpm_packets", "cpm_objects_mean", "dcc_dropped", "dcc_interval_mean_s",
    "sumo_warnings", "sumo_dropped", "sumo_teleported", "steps", "end_time_s", "error",
)  # fmt: skip


@pytest.fixture(scope="module")
def geometry():
    return read_geometry(build_network(ROAD))


def _config(**density: object) -> RunConfig:
    values = {"duration_s": 40.0, "ped_rate_per_h": 360.0, "av_share": 0.3, **density}
    return apply_overrides(
        RunConfig(),
        {
            "run": {"scenario": "density", "seed": 3},
            "scene": {"av_speed_mph": 30.0},
            "road": {"length_m": ROAD.length_m, "crossing_x_m": ROAD.crossing_x_m},
            "density": values,
        },
    )


def test_plan_is_seeded_and_follows_the_configured_rates(geometry) -> None:
    config = DensityConfig(flow_veh_per_h_per_lane=900.0, duration_s=600.0, ped_rate_per_h=600.0)
    a = plan_density(config, geometry, 13.4, 1.2192, np.random.default_rng(7))
    b = plan_density(config, geometry, 13.4, 1.2192, np.random.default_rng(7))
    c = plan_density(config, geometry, 13.4, 1.2192, np.random.default_rng(8))
    assert a == b and a != c
    # Entries after t = 0 over 600 s in 4 lanes at 900 veh/h/lane: 600 expected (Poisson-like).
    entering = [v for v in a.vehicles if v.depart_s > 0.0]
    assert abs(len(entering) - 600) < 4 * math.sqrt(600)
    # No two entries of a lane closer than the minimum headway.
    for lane in {(v.direction, v.lane_index) for v in a.vehicles}:
        times = sorted(v.depart_s for v in entering if (v.direction, v.lane_index) == lane)
        assert min(np.diff(times)) >= config.min_headway_s - 1e-9
    # Roles: AVs av_share, equipped equipped_share of the rest.
    roles = [v.role for v in a.vehicles]
    n = len(roles)
    assert abs(roles.count("av") / n - 0.1) < 4 * math.sqrt(0.1 * 0.9 / n)
    others = n - roles.count("av")
    assert abs(roles.count("equipped") / others - 0.5) < 4 * math.sqrt(0.25 / others)
    # Pedestrians: Poisson arrivals at 600/h over the ~585 s they may start in.
    assert abs(len(a.pedestrians) - 600 * 585 / 3600) < 4 * math.sqrt(97.5)
    assert all(p.start_s >= config.ped_start_s for p in a.pedestrians)
    children = sum(p.child for p in a.pedestrians)
    assert 0 < children < len(a.pedestrians)


def test_flow_beyond_what_sumo_can_insert_is_refused(geometry) -> None:
    # At 10 mph a car behind a truck needs a 3.6 s headway: 1800 veh/h/lane (2 s) cannot be driven.
    with pytest.raises(ConfigError, match=r"density\.flow_veh_per_h_per_lane"):
        plan_density(
            DensityConfig(flow_veh_per_h_per_lane=1800.0), geometry, 4.47, 1.2192, np.random.default_rng(1)
        )
    assert insertion_headway_s(VEHICLE_TYPES["car"], VEHICLE_TYPES["car"], 13.41) == pytest.approx(
        1.0 + (2.5 + 4.88) / 13.41 + 0.1
    )


def test_vehicles_on_the_road_at_start_are_listed_leaders_first(geometry) -> None:
    plan = plan_density(DensityConfig(), geometry, 20.0, 1.2192, np.random.default_rng(1))
    xml = density_routes_xml(plan, geometry)
    assert xml.count("<vehicle ") == len(plan.vehicles)
    at_start = [v for v in plan.vehicles if v.depart_s == 0.0]
    assert at_start, "a stationary road starts with vehicles on it"
    order = [line for line in xml.splitlines() if 'depart="0.00"' in line]
    alongs = {v.vehicle_id: v.along_m for v in at_start}
    listed = [alongs[line.split('id="')[1].split('"')[0]] for line in order]
    assert listed == sorted(listed, reverse=True)
    assert 'jmIgnoreJunctionFoeProb="1"' in xml  # AVs do not see pedestrians through SUMO


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("vehicle_mix", [0.5, 0.5], "density.vehicle_mix"),
        ("vehicle_mix", [0.5, 0.5, 0.5, 0.5], "add up to 1"),
        ("flow_veh_per_h_per_lane", 4000.0, "density.flow_veh_per_h_per_lane"),
        ("av_share", 1.5, "density.av_share"),
        ("parked_type", "bus", "density.parked_type"),
        ("parked_per_side", -1, "density.parked_per_side"),
    ],
)
def test_bad_density_values_name_the_key(key: str, value: object, needle: str) -> None:
    with pytest.raises(ConfigError, match=needle.replace(".", r"\.")):
        apply_overrides(RunConfig(), {"density": {key: value}})


def test_paper_run_ids_do_not_change_with_the_density_table() -> None:
    # The paper scene ignores [density]. With the single sensor unit of the first published runs
    # and velocities reported as measured, its ids are those published before the scenario families;
    # the near-field units and the tracker's velocity settling (the defaults since) change what a
    # run sees, so the default's id differs.
    single = {"sensor": {"extra_units": [], "velocity_settle_s": 0.0}}
    assert apply_overrides(RunConfig(), single).run_id() == "45mph_v2v_e24f3513"
    assert (
        apply_overrides(RunConfig(), {**single, "density": {"av_share": 0.5}}).run_id()
        == "45mph_v2v_e24f3513"
    )
    default = RunConfig().run_id()
    assert default != "45mph_v2v_e24f3513"
    assert apply_overrides(RunConfig(), {"density": {"av_share": 0.5}}).run_id() == default
    assert _config().run_id().startswith("density_30mph_v2v_")


def test_a_parked_suv_hides_a_child_stepping_out(geometry) -> None:
    crossing = geometry.crossings[0]
    config = DensityConfig(parked_per_side=1, parked_type="suv")
    parked = parked_vehicles(config, geometry)
    assert len(parked) == 2  # one per approach kerb
    # An eastbound AV in the outside lane, 40 m before the crossing.
    lane_y = geometry.eastbound_lanes[1].centre_y_m
    av = VehicleState("av", crossing.x_m - 40.0, lane_y, 90.0, 13.0, 0.0, 4.88, 1.84, 1.44)
    start_y, _ = crossing_path(crossing, +1)
    child = PedestrianState("p", crossing.x_m, start_y + 0.5, 0.0, 1.2, 0.0, 0.215, 0.478, 1.2)
    sensor = SensorConfig(mount_height_m=1.9)
    assert visible_share(av, child, [av], sensor) == 1.0
    assert visible_share(av, child, [av, *parked], sensor) == 0.0
    # Once in the lane, past the parked car's side, the child is in view again.
    out = child._replace(y_m=crossing.south_y_m + 1.0)
    assert visible_share(av, out, [av, *parked], sensor) == 1.0


def test_pedestrian_walks_sidewalk_to_sidewalk(geometry) -> None:
    crossing = geometry.crossings[0]
    plan = plan_density(DensityConfig(ped_rate_per_h=600.0), geometry, 13.4, 1.2192, np.random.default_rng(2))
    ped = plan.pedestrians[0]
    start, end = crossing_path(crossing, ped.direction)
    assert pedestrian_at(ped, crossing, ped.start_s - 0.01) is None
    assert pedestrian_at(ped, crossing, ped.start_s)[1] == pytest.approx(start)
    walk_s = abs(end - start) / ped.speed_mps
    assert pedestrian_at(ped, crossing, ped.start_s + walk_s - 1e-6)[1] == pytest.approx(end, abs=1e-5)
    assert pedestrian_at(ped, crossing, ped.start_s + walk_s + 0.01) is None


def test_an_av_resumes_only_on_a_clear_path() -> None:
    controller = AVController(
        "av", get_strategy("v2v", "strategy"), BrakingConfig(), TTCConfig(), ChannelConfig(),
        SensorConfig(), 13.0, 0.02,
    )  # fmt: skip
    av = VehicleState("av", 100.0, 0.0, 90.0, 0.0, 0.0, 4.5, 1.8)
    snapshot = WorldSnapshot(10.0, (av,), ())
    assert controller.path_clear(snapshot, 20.0)
    for y_m, clear in ((0.0, False), (1.3, False), (1.5, True), (-1.3, False)):
        own = [Detection("av", "p", "pedestrian", 105.0, y_m, 0.0, 1.2, 10.0, 1.0)]
        controller.decide(snapshot, own, [])
        assert controller.path_clear(snapshot, 20.0) is clear, y_m
    own = [Detection("av", "p", "pedestrian", 125.5, 0.0, 0.0, 1.2, 10.0, 1.0)]  # beyond 20 m ahead
    controller.decide(snapshot, own, [])
    assert controller.path_clear(snapshot, 20.0)


def test_sumo_follower_gap_is_the_bumper_to_bumper_distance(geometry) -> None:
    route = " ".join(geometry.eastbound_route)
    xml = f"""<routes>
  <vType id="car" length="4.88" width="1.84" minGap="2.5" sigma="0" speedDev="0"/>
  <vType id="truck" length="8.5" width="2.5" minGap="3.0" sigma="0" speedDev="0"/>
  <vehicle id="lead" type="car" depart="0" departLane="1" departPos="300" departSpeed="10">
    <route edges="{route}"/></vehicle>
  <vehicle id="back" type="truck" depart="0" departLane="1" departPos="260" departSpeed="10">
    <route edges="{route}"/></vehicle>
</routes>"""
    with SumoSession(build_network(ROAD), xml, SumoOptions(0.02, 1)) as sim:
        sim.step()
        found = sim.follower("lead", 150.0)
        lead_x = sim.api.vehicle.getPosition("lead")[0]
        back_x = sim.api.vehicle.getPosition("back")[0]
    assert found is not None and found[0] == "back"
    assert found[1] == pytest.approx(lead_x - 4.88 - back_x, abs=1e-6)
    assert found[2] == pytest.approx(10.0, abs=0.1)


@pytest.fixture(scope="module")
def small_run():
    return run_density(_config(), trajectories=True)


def test_small_density_run_detects_brakes_and_measures(small_run) -> None:
    row = small_run.summary
    assert tuple(row) == DENSITY_COLUMNS
    assert row["error"] == ""
    assert row["messages_delivered"] > 0, "equipped vehicles broadcast what they see"
    assert row["encounters"] > 0 and row["braking_avs"] > 0, "AVs meet pedestrians and brake"
    assert row["followed_episodes"] > 0 and math.isfinite(row["follower_min_gap_m"])
    assert 0.0 < row["peak_decel_mean_mps2"] <= row["peak_decel_max_mps2"] <= 9.0 + 1e-6
    # Headways leave SUMO room to insert every vehicle on time: the planned flow is the one driven.
    assert row["vehicles_departed"] >= row["vehicles_planned"] - 2
    assert row["depart_delay_max_s"] <= 0.5
    events = small_run.series
    assert {"encounter", "av", "episode"} <= set(events["kind"]) <= {"encounter", "contact", "av", "episode"}
    assert (events["kind"] == "encounter").sum() == row["encounters"]


def test_episode_conflict_flags_recheck_against_the_followers_ttc_and_drac(small_run) -> None:
    """Each followed episode's rear_end_conflict flag is its follower's TTC <= 1.5 s or DRAC >
    3.35 m/s^2 (recomputed here from the row's own columns); the recheck agrees with the stored
    row, and names rear_end_conflicts once a flag is flipped."""
    from scenarios.density.summary import recheck_row

    events = small_run.series
    episodes = events[events["kind"] == "episode"]
    followed = episodes[episodes["samples"] > 0]
    expected = (followed["follower_min_ttc_s"] <= 1.5) | (followed["follower_max_drac_mps2"] > 3.35)
    assert (followed["rear_end_conflict"].astype(bool) == expected).all()
    assert not episodes[episodes["samples"] == 0]["rear_end_conflict"].astype(bool).any()
    assert int(expected.sum()) == small_run.summary["rear_end_conflicts"]
    assert len(followed) == small_run.summary["followed_episodes"]
    assert recheck_row(_config(), events, small_run.summary) == []
    flipped = events.copy()
    first = followed.index[0]
    flipped.loc[first, "rear_end_conflict"] = not bool(flipped.loc[first, "rear_end_conflict"])
    assert "rear_end_conflicts" in recheck_row(_config(), flipped, small_run.summary)


def test_density_run_repeats_exactly_and_the_cull_is_exact(small_run) -> None:
    # The fixture recorded trajectories (every vehicle read every step); the culled run and the
    # unculled one without trajectories give the same results.
    again = run_density(_config())
    unculled = run_density(_config(), watch=False)
    first = json.dumps(small_run.summary, sort_keys=True, default=str)
    assert json.dumps(again.summary, sort_keys=True, default=str) == first
    assert json.dumps(unculled.summary, sort_keys=True, default=str) == first
    assert small_run.series.equals(again.series)


def test_contacts_of_record_are_the_footprint_overlaps_in_the_trajectories(small_run) -> None:
    # An independent geometry (tests/footprints.py: corners inside, edges crossing) on the saved
    # trajectories finds exactly the contacts the run counts: AV-pedestrian collisions plus
    # standstill contacts, and human drivers' contacts, each pair once, at its first step.
    row, events, trajectories = small_run.summary, small_run.series, small_run.trajectories
    assert tuple(trajectories.columns) == TRAJECTORY_COLUMNS
    found = first_contacts(trajectories)
    found = found[found["role"] != "parked"]
    av = found[found["role"] == "av"]
    assert len(av) == row["collisions"] + row["standstill_contacts"]
    assert len(found) - len(av) == row["human_ped_contacts"]
    contacts = events[events["kind"] == "contact"]
    ours = {(r.vehicle_id, r.other_id, round(r.t_s, 6)) for r in contacts.itertuples()}
    assert ours == {(r.vehicle_id, r.person_id, round(r.t_s, 6)) for r in found.itertuples()}
    moving = contacts[contacts["role"] == "av"]["moving"].astype(bool)
    assert moving.sum() == row["collisions"] and (~moving).sum() == row["standstill_contacts"]
    # This run has contacts SUMO does not report (a pedestrian walking into the side of an AV
    # standing on the crossing, a human driver at speed): the cross-check counts them.
    assert len(found) > 0
    sumo = {(r.vehicle_id, r.other_id) for r in contacts.itertuples() if r.sumo_collision}
    assert row["sumo_disagreements"] >= len(found) - len(sumo) > 0


def test_vehicles_hold_their_lanes(small_run) -> None:
    # density.lane_changes = false (the default): no vehicle moves sideways or turns, ever.
    vehicles = small_run.trajectories
    vehicles = vehicles[vehicles["role"].isin(["av", "equipped", "plain"])]
    assert set(vehicles["heading_deg"].round(9)) <= {90.0, 270.0}
    assert (vehicles.groupby("id", observed=True)["y_m"].agg(lambda y: y.max() - y.min()) < 1e-9).all()


def test_lane_changes_if_on_move_vehicles_sideways_continuously() -> None:
    # SUMO's default lane change moves a vehicle 3.66 m sideways in one step; with
    # density.lane_changes = true they take density.lane_change_duration_s = 5 s: the front bumper
    # moves at most 3.66 / 5 m/s sideways (0.0146 m per step; the body turns about it).
    result = run_density(_config(lane_changes=True), trajectories=True)
    vehicles = result.trajectories
    vehicles = vehicles[vehicles["role"].isin(["av", "equipped", "plain"])].sort_values(["id", "t_s"])
    front_y = vehicles["y_m"] + np.cos(np.radians(vehicles["heading_deg"])) * vehicles["length_m"] / 2
    step = vehicles.assign(front_y=front_y).groupby("id", observed=True)[["t_s", "front_y"]].diff()
    lateral = step.loc[(step["t_s"] - 0.02).abs() < 1e-6, "front_y"].abs()
    assert lateral.max() <= 3.66 / 5.0 * 0.02 + 1e-6
    span = vehicles.groupby("id", observed=True)["y_m"].agg(lambda y: y.max() - y.min())
    assert (span > 3.0).any(), "some vehicle changed lanes"


def test_strategies_share_the_scene() -> None:
    # Same seed: the same traffic and pedestrians, whatever the strategy.
    base = _config(duration_s=20.0)
    other = dataclasses.replace(base, run=dataclasses.replace(base.run, strategy="no_v2v"))
    a, b = run_density(base).summary, run_density(other).summary
    assert a["vehicles_planned"] == b["vehicles_planned"] and a["pedestrians"] == b["pedestrians"]
    assert a["avs_planned"] == b["avs_planned"]


@pytest.mark.slow
def test_sensor_realism_runs_seeded_in_traffic() -> None:
    # Noisy, unreliable sensors (issue 5's sensor realism) on the same scene: fewer reports, other
    # positions, and the same again with the same seed.
    ideal = _config()
    noisy = apply_overrides(
        ideal, {"sensor": {"position_sigma_m": 0.5, "velocity_sigma_mps": 0.3, "detection_probability": 0.7}}
    )
    a, b, c = run_density(ideal).summary, run_density(noisy).summary, run_density(noisy).summary
    assert b == c
    assert b["messages_sent"] < a["messages_sent"], "missed reports are not broadcast"
    assert a["vehicles_planned"] == b["vehicles_planned"]


def test_a_failed_density_run_keeps_its_identity_columns() -> None:
    # A failed run must still group with its grid point in the report (penetration, flow, ...).
    from scenarios.sweeps.engine import failed_row

    config = _config(equipped_share=0.25, flow_veh_per_h_per_lane=900.0)
    row = failed_row(config, RuntimeError("boom"))
    assert tuple(row) == DENSITY_COLUMNS
    assert (row["scenario"], row["equipped_share"], row["flow_veh_per_h_per_lane"]) == (
        "density",
        0.25,
        900.0,
    )
    assert row["error"] == "RuntimeError: boom" and math.isnan(row["collisions"])


@pytest.mark.slow
def test_messages_do_not_depend_on_the_region_read_around_pedestrians() -> None:
    # Two crossings: vehicles that saw a pedestrian at one leave the region read around the
    # pedestrians and come back to it. Reading every vehicle (watch=False) must give the same run,
    # messages included; before the fix the culled run re-sent detections from before a vehicle
    # left (104,459 messages sent and 1,321 too old, against 101,990 and 0 reading every vehicle).
    config = apply_overrides(
        RunConfig(),
        {
            "run": {"scenario": "density", "seed": 23012616, "strategy": "v2v"},
            "scene": {"av_speed_mph": 40.0},
            "road": {"length_m": 1200.0, "crossing_x_m": 400.0, "extra_crossings_x_m": [800.0]},
            "sensor": {"mount_height_m": 1.3, "velocity_settle_s": 0.0},
            "ttc": {"av_radius_rule": "half_length"},
            "density": {"duration_s": 60.0, "ped_rate_per_h": 240.0, "av_share": 0.2},
        },
    )
    culled, unculled = run_density(config), run_density(config, watch=False)
    assert json.dumps(culled.summary, sort_keys=True, default=str) == json.dumps(
        unculled.summary, sort_keys=True, default=str
    )
    assert culled.summary["messages_too_old"] == 0 and culled.summary["messages_sent"] == 101_990
