"""One run of the `density` scenario: random traffic from `scenarios.density.plan`, the controller on
every AV, the measures of `scenarios.density.metrics`.

Each 0.02 s step: the pedestrians are placed for the step's end; SUMO advances (human vehicles and
AVs between brake decisions drive by its car-following model; humans stop for a pedestrian on the
crossing, AVs do not see it through SUMO); the adapter reads the AVs and the vehicles near a
pedestrian (plus the parked cars, which only the controller's world holds); every equipped vehicle
senses and broadcasts, every AV decides. An AV with a brake decision is commanded by the
controller (SUMO still keeps it from running into its leader), and handed back once its brake is
released and no pedestrian it knows of stands in its path (DensityConfig.resume_clear_m).
Followers of braking AVs are read from SUMO for the secondary-risk measures.
"""

from __future__ import annotations

import math
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.summary import run_identity
from scenarios.config import RunConfig, check_speeds
from scenarios.density.metrics import DensityMetrics
from scenarios.density.plan import (
    PED_LENGTH_M,
    PED_WIDTH_M,
    VEHICLE_TYPES,
    DensityPlan,
    PlannedPedestrian,
    density_routes_xml,
    pedestrian_at,
    plan_density,
)
from scenarios.paper.run import RunResult, controller_side
from scenarios.sumo_adapter import FOLLOWING_SPEED_MODE, Backend, SumoOptions, SumoSession
from scenarios.trajectories import TrajectoryRecorder
from sumo_net import build_network, read_geometry
from sumo_net.geometry import RoadGeometry
from v2v_controller.cosim import ControllerSetup, CoSimulation
from v2v_controller.sensor import reach_m as sensor_reach_m
from v2v_controller.world import PedestrianState, WorldSnapshot

FOLLOWER_HORIZON_M = 150.0
"""How far behind a braking AV its follower is looked for (m)."""

EVENT_COLUMNS: tuple[str, ...] = (
    "kind", "av_id", "other_id", "t_s", "min_ttc_s", "min_gap_m", "collision_s", "impact_speed_mps",
    "own_detection_s", "v2v_first_s", "sumo_collision", "vehicle_id", "role", "speed_mps", "moving",
    "peak_decel_mps2", "peak_jerk_mps3", "hard_braking_s", "brake_steps", "released_s",
    "follower_min_gap_m", "follower_min_ttc_s", "follower_max_drac_mps2", "samples",
)  # fmt: skip


def watch_radius_m(config: RunConfig) -> float:
    """The exact cull radius around pedestrians (see SumoSession.watch_near_pedestrians): the
    farthest any sensor unit sees (range and mount offsets), the farthest footprint point of the
    longest vehicle class, the pedestrian's radius, and 1 m to spare.
    """
    farthest = max(math.hypot(t.length_m, t.width_m / 2.0) for t in VEHICLE_TYPES.values())
    widest = max(t.width_m for t in VEHICLE_TYPES.values())
    ped_radius = 0.5 * math.hypot(PED_LENGTH_M, PED_WIDTH_M)
    return sensor_reach_m(config.sensor, widest) + farthest + ped_radius + 1.0


def run_density(
    config: RunConfig,
    cache_dir: Path | None = None,
    *,
    backend: Backend = "libsumo",
    watch: bool = True,
    controller: bool = True,
    step_times: list[tuple[float, float, int, int]] | None = None,
    trajectories: bool = False,
) -> RunResult:
    """Run one density scenario; the result's series is its event table (EVENT_COLUMNS), and with
    `trajectories` every body's trajectory is recorded (scenarios.trajectories; every vehicle is
    then read every step, which changes no result).

    `watch` False reads every vehicle every step (the same results, slower; for tests of the cull).
    For benchmarks: `controller` False runs SUMO alone on the same traffic and pedestrian moves (no
    reading, sensing or braking; the measures stay empty), and `step_times` collects, per step,
    (SUMO's step s, the whole step s, vehicles read, pedestrians read). Neither changes a result.
    Raises ConfigError for a scene that does not fit, SumoError if SUMO fails.
    """
    check_speeds(config)
    net_path = build_network(config.road, cache_dir)
    geometry = read_geometry(net_path)
    step_s = config.run.step_length_s
    rng = np.random.default_rng(config.run.seed)
    speed_mps = config.scene.av_speed_mps
    plan = plan_density(config.density, geometry, speed_mps, config.scene.ped_speed_mps, rng)
    avs = plan.av_ids
    cosim = controller_side(
        config,
        ControllerSetup(
            av_ids=avs,
            sensor_ids=plan.equipped_ids,
            transmitter_ids=None,
            cruise_speeds_mps=dict.fromkeys(avs, speed_mps),
        ),
        rng,
    )
    density = config.density
    metrics = DensityMetrics(
        av_ids=frozenset(avs),
        ped_ids=frozenset(p.ped_id for p in plan.pedestrians),
        step_s=step_s,
        ttc_max_s=config.braking.ttc_max_s,
        conflict_ttc_s=1.5,
        av_radius_m=config.ttc.av_radius_m,
        ped_radius_m=config.ttc.ped_radius_m,
        follow_window_s=density.follow_window_s,
        rear_ttc_s=density.rear_ttc_s,
        rear_drac_mps2=density.rear_drac_mps2,
        kerb_y_m=(geometry.crossing_south_y_m, geometry.crossing_north_y_m),
        overlap=config.ttc.overlap,
        av_radius_rule=config.ttc.av_radius_rule,
        roles={vehicle.vehicle_id: vehicle.role for vehicle in plan.vehicles},
    )
    recorder = None
    if trajectories:
        roles = {vehicle.vehicle_id: vehicle.role for vehicle in plan.vehicles}
        roles.update((parked.vehicle_id, "parked") for parked in plan.parked)
        recorder = TrajectoryRecorder(roles)
    pending: deque[PlannedPedestrian] = deque(plan.pedestrians)
    walking: dict[str, PlannedPedestrian] = {}
    controlled: set[str] = set()
    steps = 0
    continuous = density.lane_change_duration_s if density.lane_changes else 0.0
    options = SumoOptions(step_s, config.run.seed, lane_change_duration_s=continuous)
    with SumoSession(net_path, density_routes_xml(plan, geometry), options, backend) as sim:
        sim.prune_arrivals()
        if watch and controller and recorder is None:
            sim.watch_near_pedestrians(watch_radius_m(config), avs)
        loop_started = time.perf_counter()
        time_s = sim.time_s
        while time_s < density.duration_s - 1e-9:
            next_s = time_s + step_s
            _place_pedestrians(sim, pending, walking, geometry, next_s)
            started = time.perf_counter()
            time_s = sim.step()
            stepped = time.perf_counter()
            steps += 1
            departed = sim.departures()
            if not density.lane_changes:
                for vehicle_id, _ in departed:
                    sim.hold_lane(vehicle_id)
            if not controller:
                if step_times is not None:
                    step_times.append((stepped - started, stepped - started, 0, 0))
                continue
            snapshot = sim.snapshot()
            if plan.parked:
                snapshot = WorldSnapshot(time_s, snapshot.vehicles + plan.parked, snapshot.pedestrians)
            outcome = cosim.step(snapshot)
            for av_id, decision in outcome.decisions.items():
                if decision.brake_decision:
                    if av_id not in controlled:
                        sim.take_control(av_id, FOLLOWING_SPEED_MODE)
                        controlled.add(av_id)
                        metrics.brake_started(av_id, time_s)
                    _command(sim, av_id, decision.cmd_speed_mps, density.lane_changes)
                elif av_id in controlled:
                    av_controller = cosim.controllers[av_id]
                    if (
                        decision.applied_pressure_bar == 0.0
                        and av_controller.may_release
                        and av_controller.path_clear(snapshot, density.resume_clear_m)
                    ):
                        sim.release_control(av_id, density.lane_changes)
                        controlled.discard(av_id)
                        metrics.brake_released(av_id, time_s)
                    else:
                        # No decision, but still commanded: a lagging brake, or holding (eq. 17).
                        _command(sim, av_id, decision.cmd_speed_mps, density.lane_changes)
            truth = _true_motion(snapshot.pedestrians, walking)
            metrics.observe(time_s, snapshot.vehicles, truth, outcome, sim.vehicle_count())
            if recorder is not None:
                recorder.record(time_s, snapshot.vehicles, truth)
            metrics.brake_decision_steps(outcome.decisions)
            metrics.departures(departed)
            # Our footprint contacts are the collisions of record; a vehicle read only for sensing
            # has no speed in the snapshot, so it is read from SUMO at its contact (rare).
            metrics.footprint_contacts(
                c if math.isfinite(c.speed_mps) else c._replace(speed_mps=sim.speed(c.vehicle_id))
                for c in outcome.contacts
            )
            metrics.sumo_contacts(time_s, ((c.collider, c.victim) for c in sim.contacts()))
            for av_id in metrics.watched_leaders(time_s):
                av = snapshot.vehicle(av_id)
                found = sim.follower(av_id, FOLLOWER_HORIZON_M) if av is not None else None
                if av is not None and found is not None:
                    metrics.follower(av_id, found[0], found[1], found[2], av.speed_mps)
            if step_times is not None:
                step_times.append(
                    (
                        stepped - started,
                        time.perf_counter() - started,
                        len(snapshot.vehicles),
                        len(snapshot.pedestrians),
                    )
                )
        loop_wall_s = time.perf_counter() - loop_started
    row = _summary_row(config, plan, metrics, cosim, steps, time_s)
    events = pd.DataFrame(metrics.events(), columns=list(EVENT_COLUMNS))
    return RunResult(
        run_id=config.run_id(),
        config=config,
        series=events,
        summary=row,
        loop_wall_s=loop_wall_s,
        trajectories=recorder.frame() if recorder is not None else None,
    )


def _command(sim: SumoSession, av_id: str, speed_mps: float, lane_changes: bool) -> None:
    """The controller's speed for the next step; with lane changes on, a lane change SUMO still
    finishes under the command moves the AV sideways at most 0.1 x that speed.
    """
    sim.set_speed(av_id, speed_mps)
    if lane_changes:
        sim.cap_lateral_speed(av_id, 0.1 * speed_mps)


def _place_pedestrians(
    sim: SumoSession,
    pending: deque[PlannedPedestrian],
    walking: dict[str, PlannedPedestrian],
    geometry: RoadGeometry,
    at_s: float,
) -> None:
    """Add the pedestrians who step out by `at_s`, move every walker to where it is then, and take
    out those who have crossed.
    """
    crossings = geometry.crossings
    while pending and pending[0].start_s <= at_s + 1e-9:
        ped = pending.popleft()
        crossing = crossings[ped.crossing_index]
        start, end = geometry.edge_spans_m[crossing.pedestrian_route[0]]
        walking[ped.ped_id] = ped
        # Inserted on its first edge's sidewalk near the crossing; placed on the crossing at once.
        sim.add_pedestrian(
            ped.ped_id, crossing.pedestrian_route, max(0.0, abs(end - start) - 0.5), "ped_type",
            (PED_LENGTH_M, PED_WIDTH_M), height_m=ped.height_m,
        )  # fmt: skip
    for ped_id, ped in list(walking.items()):
        crossing = crossings[ped.crossing_index]
        state = pedestrian_at(ped, crossing, at_s)
        if state is None:
            sim.remove_pedestrian(ped_id)
            del walking[ped_id]
            continue
        sim.place_pedestrian(ped_id, crossing.edge_id, *state)


def _true_motion(
    pedestrians: tuple[PedestrianState, ...], walking: dict[str, PlannedPedestrian]
) -> tuple[PedestrianState, ...]:
    """The pedestrians with their true velocity (the plan's), not the one-step displacement the
    snapshot carries for the sensors (zero in a pedestrian's first step): the measures' ground truth.
    """
    out = []
    for ped in pedestrians:
        plan = walking.get(ped.ped_id)
        out.append(ped if plan is None else ped._replace(vx_mps=0.0, vy_mps=plan.direction * plan.speed_mps))
    return tuple(out)


def _summary_row(
    config: RunConfig,
    plan: DensityPlan,
    metrics: DensityMetrics,
    cosim: CoSimulation,
    steps: int,
    end_s: float,
) -> dict[str, Any]:
    stats = cosim.channel.stats
    return {
        **run_identity(config),
        "vehicles_planned": len(plan.vehicles),
        "avs_planned": len(plan.av_ids),
        "equipped_planned": len(plan.equipped_ids),
        **metrics.row(),
        "messages_sent": stats.sent,
        "messages_delivered": stats.delivered,
        "messages_lost": stats.lost,
        "messages_out_of_range": stats.out_of_range,
        "messages_too_old": stats.too_old,
        "steps": steps,
        "end_time_s": end_s,
        "error": "",
    }
