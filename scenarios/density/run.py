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
from collections import deque
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from scenarios.density.metrics import DensityMetrics
from scenarios.density.plan import (
    PED_LENGTH_M,
    PED_WIDTH_M,
    VEHICLE_TYPES,
    DensityPlan,
    PlannedPedestrian,
    density_of,
    density_routes_xml,
    pedestrian_at,
    plan_density,
)
from scenarios.density.summary import summary_row
from scenarios.family import RunResult, controller_side
from scenarios.loop import ControlWhileBraking, NoHandover, StepTimer, run_loop
from scenarios.run_config import RunConfig, check_speeds
from scenarios.sumo.adapter import FOLLOWING_SPEED_MODE, Backend, SumoOptions, SumoSession
from scenarios.trajectories import TrajectoryRecorder
from sumo_net import build_network, read_geometry
from sumo_net.geometry import RoadGeometry
from v2v_controller.cosim import ControllerSetup, CoSimulation, StepOutcome
from v2v_controller.sensor import reach_m as sensor_reach_m
from v2v_controller.world import PedestrianState, WorldSnapshot

FOLLOWER_HORIZON_M = 150.0
"""How far behind a braking AV its follower is looked for (m)."""

EVENT_COLUMNS: tuple[str, ...] = (
    "kind", "av_id", "other_id", "t_s", "min_ttc_s", "min_gap_m", "collision_s", "impact_speed_mps",
    "own_detection_s", "v2v_first_s", "sumo_collision", "vehicle_id", "role", "speed_mps", "moving",
    "peak_decel_mps2", "peak_jerk_mps3", "hard_braking_s", "brake_steps", "released_s",
    "follower_min_gap_m", "follower_min_ttc_s", "follower_max_drac_mps2", "samples", "rear_end_conflict",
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


class _DensitySteps:
    """The density scene's hooks of the run loop (scenarios.loop): pedestrians placed for each
    step, lanes held, the world read (with the parked cars, which only the controller's world
    holds) and every measure recorded."""

    def __init__(
        self,
        config: RunConfig,
        geometry: RoadGeometry,
        plan: DensityPlan,
        metrics: DensityMetrics,
        recorder: TrajectoryRecorder | None,
        cosim: CoSimulation | None = None,
    ) -> None:
        self.config = config
        self.cosim = cosim
        self.geometry = geometry
        self.plan = plan
        self.metrics = metrics
        self.recorder = recorder
        self.pending: deque[PlannedPedestrian] = deque(plan.pedestrians)
        self.walking: dict[str, PlannedPedestrian] = {}
        self._departed: list[tuple[str, float]] = []

    def before_step(self, sim: SumoSession, next_time_s: float) -> None:
        _place_pedestrians(sim, self.pending, self.walking, self.geometry, next_time_s)

    def after_step(self, sim: SumoSession, time_s: float) -> None:
        self._departed = sim.departures()
        if not density_of(self.config).lane_changes:
            for vehicle_id, _ in self._departed:
                sim.hold_lane(vehicle_id)

    def snapshot(self, sim: SumoSession, time_s: float) -> WorldSnapshot | None:
        snapshot = sim.snapshot()
        fleet = sim.fleet() if self.cosim is not None and self.cosim.needs_fleet(time_s) else None
        if self.plan.parked or fleet is not None:
            snapshot = WorldSnapshot(
                time_s, snapshot.vehicles + self.plan.parked, snapshot.pedestrians, fleet
            )
        return snapshot

    def record(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        time_s, metrics = snapshot.time_s, self.metrics
        truth = _true_motion(snapshot.pedestrians, self.walking)
        metrics.observe(time_s, snapshot.vehicles, truth, outcome, sim.vehicle_count())
        if self.recorder is not None:
            self.recorder.record(time_s, snapshot.vehicles, truth)
        metrics.brake_decision_steps(outcome.decisions)
        metrics.departures(self._departed)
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

    def done(self, time_s: float) -> bool:
        return False  # the run lasts density.duration_s (the loop's until_s)


class _Scene(NamedTuple):
    net_path: Path
    geometry: RoadGeometry
    plan: DensityPlan
    cosim: CoSimulation
    options: SumoOptions


def _scene(config: RunConfig, cache_dir: Path | None) -> _Scene:
    """The run's network, plan, controller side and SUMO options, from its configuration and seed."""
    check_speeds(config)
    net_path = build_network(config.road, cache_dir)
    geometry = read_geometry(net_path)
    rng = np.random.default_rng(config.run.seed)
    speed_mps = config.scene.av_speed_mps
    plan = plan_density(density_of(config), geometry, speed_mps, config.scene.ped_speed_mps, rng)
    cosim = controller_side(
        config,
        ControllerSetup(
            av_ids=plan.av_ids,
            sensor_ids=plan.equipped_ids,
            transmitter_ids=None,
            cruise_speeds_mps=dict.fromkeys(plan.av_ids, speed_mps),
        ),
        rng,
    )
    density = density_of(config)
    continuous = density.lane_change_duration_s if density.lane_changes else 0.0
    options = SumoOptions(config.run.step_length_s, config.run.seed, lane_change_duration_s=continuous)
    return _Scene(net_path, geometry, plan, cosim, options)


def _metrics(config: RunConfig, scene: _Scene) -> DensityMetrics:
    density, geometry, plan = density_of(config), scene.geometry, scene.plan
    return DensityMetrics(
        av_ids=frozenset(plan.av_ids),
        ped_ids=frozenset(p.ped_id for p in plan.pedestrians),
        step_s=config.run.step_length_s,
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


def run_density(
    config: RunConfig,
    cache_dir: Path | None = None,
    *,
    backend: Backend = "libsumo",
    watch: bool = True,
    trajectories: bool = False,
    timer: StepTimer | None = None,
) -> RunResult:
    """Run one density scenario; the result's series is its event table (EVENT_COLUMNS), and with
    `trajectories` every body's trajectory is recorded (scenarios.trajectories; every vehicle is
    then read every step, which changes no result).

    `watch` False reads every vehicle every step (the same results, slower; for tests of the cull).
    `timer` sees every step's wall times (scenarios.loop.StepTimer; for benchmarks; it changes no
    result). Raises ConfigError for a scene that does not fit, SumoError if SUMO fails.
    """
    scene = _scene(config, cache_dir)
    plan, cosim = scene.plan, scene.cosim
    metrics = _metrics(config, scene)
    recorder = None
    if trajectories:
        roles = {vehicle.vehicle_id: vehicle.role for vehicle in plan.vehicles}
        roles.update((parked.vehicle_id, "parked") for parked in plan.parked)
        recorder = TrajectoryRecorder(roles)
    hooks = _DensitySteps(config, scene.geometry, plan, metrics, recorder, cosim)
    density = density_of(config)
    handover = ControlWhileBraking(
        cosim,
        FOLLOWING_SPEED_MODE,
        density.lane_changes,
        density.resume_clear_m,
        on_take=metrics.brake_started,
        on_release=metrics.brake_released,
    )
    routes = density_routes_xml(plan, scene.geometry)
    with SumoSession(scene.net_path, routes, scene.options, backend) as sim:
        sim.prune_arrivals()
        if watch and recorder is None:
            sim.watch_near_pedestrians(watch_radius_m(config), plan.av_ids)
        ended = run_loop(
            sim,
            cosim,
            hooks,
            handover,
            step_s=config.run.step_length_s,
            until_s=density.duration_s,
            timer=timer,
        )
    row = summary_row(config, plan, metrics, cosim.channel, ended.steps, ended.time_s, sim.log.counts())
    events = pd.DataFrame(metrics.events(), columns=list(EVENT_COLUMNS))
    return RunResult(
        run_id=config.run_id(),
        config=config,
        series=events,
        summary=row,
        loop_wall_s=ended.wall_s,
        trajectories=recorder.frame() if recorder is not None else None,
        sumo_log=sim.log.text,
    )


def run_sumo_alone(
    config: RunConfig, cache_dir: Path | None = None, *, backend: Backend = "libsumo", timer: StepTimer
) -> int:
    """SUMO alone on the run's traffic and pedestrian moves (nothing read, sensed or decided): the
    baseline a benchmark compares the co-simulation with. Returns the steps taken."""
    scene = _scene(config, cache_dir)
    hooks = _DensitySteps(config, scene.geometry, scene.plan, _metrics(config, scene), None)
    routes = density_routes_xml(scene.plan, scene.geometry)
    with SumoSession(scene.net_path, routes, scene.options, backend) as sim:
        sim.prune_arrivals()
        ended = run_loop(
            sim,
            None,
            hooks,
            NoHandover(),
            step_s=config.run.step_length_s,
            until_s=density_of(config).duration_s,
            timer=timer,
        )
    return ended.steps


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
