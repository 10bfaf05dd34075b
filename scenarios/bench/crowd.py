"""A crowded road for the scaling benchmark: many vehicles in all four lanes, every one equipped to
sense and transmit, some of them AVs running the controller, and pedestrians crossing at several
midblock crossings, back and forth, all the time.

The road is lengthened with the vehicle count so that the density stays the same (one vehicle per
`spacing_m` per lane at t = 0): 200 vehicles on 2.2 km, 1000 on 10.2 km at the default 40 m.
Vehicles are SUMO-driven (car following, yielding at crossings) until an AV's controller has a brake
decision; then the controller commands it, as in the paper scene, and hands it back afterwards.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import numpy as np

from scenarios.loop import run_loop
from scenarios.sumo.adapter import Backend, SumoOptions, SumoSession
from sumo_net import RoadSpec, build_network, read_geometry
from sumo_net.geometry import CrossingInfo, RoadGeometry, edge_at
from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import ChannelConfig
from v2v_controller.controller import TTCConfig
from v2v_controller.cosim import ControllerSetup, CoSimulation, StepOutcome
from v2v_controller.sensor import SensorConfig
from v2v_controller.sensor import reach_m as sensor_reach_m
from v2v_controller.strategy import get_strategy
from v2v_controller.units import PED_LENGTH_M, PED_SPEED_MPS, PED_WIDTH_M
from v2v_controller.validation import require_int, require_positive
from v2v_controller.world import WorldSnapshot

CAR_LENGTH_M, CAR_WIDTH_M = 5.0, 1.8  # SUMO's default passenger car


@dataclass(frozen=True)
class CrowdSpec:
    """The crowded scene. Defaults: 1000 vehicles (250 per lane) 40 m apart at 13.41 m/s (30 mph),
    every 10th an AV, 10 pedestrians at 10 crossings evenly spread along the road.
    """

    vehicles: int = 1000
    pedestrians: int = 10
    av_every: int = 10
    spacing_m: float = 40.0
    speed_mps: float = 13.41
    margin_m: float = 100.0

    def __post_init__(self) -> None:
        require_int("crowd.vehicles", self.vehicles, 4)
        require_int("crowd.pedestrians", self.pedestrians, 1)
        require_int("crowd.av_every", self.av_every, 1)
        require_positive("crowd.spacing_m", self.spacing_m)
        require_positive("crowd.speed_mps", self.speed_mps)
        require_positive("crowd.margin_m", self.margin_m)

    @property
    def per_lane(self) -> int:
        """Vehicles per lane (the count is split evenly over the four lanes, rounded up)."""
        return math.ceil(self.vehicles / 4)

    def road(self) -> RoadSpec:
        """The road: long enough for `per_lane` vehicles per lane, one crossing per pedestrian."""
        length = 2.0 * self.margin_m + self.per_lane * self.spacing_m
        stride = length / self.pedestrians
        xs = [round(stride * (k + 0.5), 2) for k in range(self.pedestrians)]
        return RoadSpec(length_m=length, crossing_x_m=xs[0], extra_crossings_x_m=tuple(xs[1:]))

    def vehicle_ids(self) -> list[str]:
        """Ids in insertion order."""
        return [f"veh{i:05d}" for i in range(self.vehicles)]

    def av_ids(self) -> tuple[str, ...]:
        """Every `av_every`-th vehicle."""
        return tuple(vid for i, vid in enumerate(self.vehicle_ids()) if i % self.av_every == 0)


def crowd_routes_xml(spec: CrowdSpec, geometry: RoadGeometry) -> str:
    """Route file: every vehicle departs at t = 0 on its lane and position, leaders listed first
    (SUMO inserts in file order, and a follower listed before its leader would block it).
    """
    lines = [
        "<routes>",
        f'  <vType id="car" vClass="passenger" length="{CAR_LENGTH_M}" width="{CAR_WIDTH_M}" minGap="2.5"'
        ' accel="2.6" decel="4.5" emergencyDecel="9.0" sigma="0" speedDev="0"/>',
        f'  <vType id="ped_type" vClass="pedestrian" length="{PED_LENGTH_M}" width="{PED_WIDTH_M}"'
        ' speedDev="0"/>',
    ]
    ids = iter(spec.vehicle_ids())
    placed = 0
    routes = (
        (geometry.eastbound_route, +1, range(1, len(geometry.eastbound_lanes))),
        (geometry.westbound_route, -1, range(1, len(geometry.westbound_lanes))),
    )
    departures: list[tuple[float, str]] = []
    for route, direction, lanes in routes:
        for lane in lanes:
            for k in range(spec.per_lane):
                if placed == spec.vehicles:
                    break
                # Distance travelled from the road's start in the driving direction, leaders first.
                along = (
                    spec.margin_m + (spec.per_lane - 1 - k) * spec.spacing_m + (lane - 1) * spec.spacing_m / 2
                )
                edge = edge_at(geometry, route, direction, along)
                start, _ = geometry.edge_spans_m[edge]
                origin = geometry.edge_spans_m[route[0]][0]
                x = origin + direction * along
                depart_pos = direction * (x - start)
                remaining = " ".join(route[route.index(edge) :])
                vid = next(ids)
                placed += 1
                departures.append(
                    (
                        -along,
                        f'  <vehicle id="{vid}" type="car" depart="0" departLane="{lane}"'
                        f' departPos="{depart_pos:.2f}" departSpeed="{spec.speed_mps:.2f}">'
                        f"<route edges={quoteattr(remaining)}/></vehicle>",
                    )
                )
    lines += [line for _, line in sorted(departures, key=lambda item: item[0])]
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def pedestrian_position(
    crossing: CrossingInfo, index: int, count: int, time_s: float
) -> tuple[float, float, float]:
    """(x, y, heading_deg) of pedestrian `index` at `time_s`: walking kerb to kerb and back over its
    crossing at PED_SPEED_MPS (4 ft/s), each pedestrian a different phase of the round trip.
    """
    span = crossing.north_y_m - crossing.south_y_m - 1.0
    period = 2.0 * span / PED_SPEED_MPS
    phase = (time_s / period + index / count) % 1.0
    if phase < 0.5:
        return crossing.x_m, crossing.south_y_m + 0.5 + 2.0 * phase * span, 0.0
    return crossing.x_m, crossing.south_y_m + 0.5 + 2.0 * (1.0 - phase) * span, 180.0


@dataclass(frozen=True)
class CrowdTiming:
    """Per-step wall times (s) of one crowded run: SUMO's own step (`simulationStep`) and the whole
    loop (SUMO + reading state + sensing + messaging + braking + commands), with what it did.
    """

    vehicles: int
    pedestrians: int
    avs: int
    sumo_step_s: list[float]
    loop_step_s: list[float]
    vehicles_read: list[int]
    detections: int
    messages_delivered: int
    brake_decisions: int
    decisions: list[tuple[float, str, float]]
    """(time, AV id, commanded speed) of every brake decision, for comparing runs."""


@dataclass
class _ReleaseOnIdleBrake:
    """The crowded road's hand-over: an AV is the controller's from its first brake decision
    (every SUMO check off) and handed back as soon as its brake has released (a brake model may
    lag); no path check (the benchmark measures cost, not behaviour)."""

    controlled: set[str] = field(default_factory=set)

    def start(self, sim: SumoSession, time_s: float) -> None:
        pass

    def apply(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        for av_id, decision in outcome.decisions.items():
            if decision.brake_decision:
                if av_id not in self.controlled:
                    sim.take_control(av_id)
                    self.controlled.add(av_id)
                sim.set_speed(av_id, decision.cmd_speed_mps)
            elif av_id in self.controlled and decision.applied_pressure_bar == 0.0:
                sim.release_control(av_id)
                self.controlled.discard(av_id)


class _CrowdSteps:
    """The crowded road's hooks: pedestrians moved along their crossings, counters and timings
    kept after the warm-up, the run ended after warmup + steps steps."""

    def __init__(self, crossings: tuple[CrossingInfo, ...], warmup_steps: int, steps: int) -> None:
        self.crossings = crossings
        self.warmup_steps = warmup_steps
        self.total_steps = warmup_steps + steps
        self.taken = 0
        self.sumo_s: list[float] = []
        self.loop_s: list[float] = []
        self.read: list[int] = []
        self.detections = self.delivered = self.braking = 0
        self.decisions: list[tuple[float, str, float]] = []

    def before_step(self, sim: SumoSession, next_time_s: float) -> None:
        for k, crossing in enumerate(self.crossings):
            x, y, heading = pedestrian_position(crossing, k, len(self.crossings), next_time_s)
            sim.place_pedestrian(f"ped{k:03d}", crossing.edge_id, x, y, heading)

    def after_step(self, sim: SumoSession, time_s: float) -> None:
        self.taken += 1

    def snapshot(self, sim: SumoSession, time_s: float) -> WorldSnapshot | None:
        return sim.snapshot()

    def record(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        for av_id, decision in outcome.decisions.items():
            if decision.brake_decision:
                self.decisions.append((snapshot.time_s, av_id, decision.cmd_speed_mps))
        if self.taken > self.warmup_steps:
            self.detections += sum(len(d) for d in outcome.detections.values())
            self.delivered += sum(len(m) for m in outcome.delivered.values())
            self.braking += sum(d.brake_decision for d in outcome.decisions.values())

    def timer(self, sumo_s: float, total_s: float, snapshot: WorldSnapshot | None) -> None:
        if self.taken > self.warmup_steps:
            self.sumo_s.append(sumo_s)
            self.loop_s.append(total_s)
            if snapshot is not None:
                self.read.append(len(snapshot.vehicles))

    def done(self, time_s: float) -> bool:
        return self.taken >= self.total_steps


def run_crowd(
    spec: CrowdSpec,
    steps: int,
    *,
    warmup_steps: int = 25,
    seed: int = 1,
    backend: Backend = "libsumo",
    sensor: SensorConfig | None = None,
    channel: ChannelConfig | None = None,
    step_length_s: float = 0.02,
    controller: bool = True,
    watch: bool = True,
) -> CrowdTiming:
    """Run the crowded scene for `warmup_steps` + `steps` steps (scenarios.loop) and time each
    measured step.

    With `controller`, the full co-simulation: every vehicle senses and transmits, every
    `av_every`-th is an AV. Without, SUMO alone on the same scene (pedestrians moved the same way):
    the floor the co-simulation's cost is measured against. `watch` False reads every vehicle every
    step instead of the AVs and the vehicles near pedestrians (the same results, slower).
    """
    sensor = sensor or SensorConfig()
    channel = channel or ChannelConfig()
    net_path = build_network(spec.road())
    geometry = read_geometry(net_path)
    avs = spec.av_ids()
    cosim = CoSimulation(
        ControllerSetup(
            av_ids=avs,
            sensor_ids=None,
            transmitter_ids=None,
            cruise_speeds_mps=dict.fromkeys(avs, spec.speed_mps),
        ),
        get_strategy("v2v", "strategy"),
        sensor,
        channel,
        BrakingConfig(),
        TTCConfig(),
        step_length_s,
        np.random.default_rng(seed),
    )
    # Exact cull: a vehicle whose front bumper is farther than this from every pedestrian can
    # neither see one nor stand between one and a sensor.
    radius_m = sensor_reach_m(sensor, CAR_WIDTH_M) + 2.0 * CAR_LENGTH_M + 1.0
    crossings = geometry.crossings[: spec.pedestrians]
    hooks = _CrowdSteps(crossings, warmup_steps, steps)
    with SumoSession(
        net_path, crowd_routes_xml(spec, geometry), SumoOptions(step_length_s, seed), backend
    ) as sim:
        if controller and watch:
            sim.watch_near_pedestrians(radius_m, avs)
        sim.step()  # the vehicles in, then the pedestrians (they need their first edge loaded)
        for k, crossing in enumerate(crossings):
            first_edge = crossing.pedestrian_route[0]
            start, end = geometry.edge_spans_m[first_edge]
            sim.add_pedestrian(
                f"ped{k:03d}", crossing.pedestrian_route, max(0.0, abs(end - start) - 0.5), "ped_type",
                (PED_LENGTH_M, PED_WIDTH_M),
            )  # fmt: skip
        run_loop(
            sim, cosim if controller else None, hooks, _ReleaseOnIdleBrake(), step_s=step_length_s,
            timer=hooks.timer,
        )  # fmt: skip
    return CrowdTiming(
        vehicles=spec.vehicles,
        pedestrians=len(crossings),
        avs=len(avs),
        sumo_step_s=hooks.sumo_s,
        loop_step_s=hooks.loop_s,
        vehicles_read=hooks.read,
        detections=hooks.detections,
        messages_delivered=hooks.delivered,
        brake_decisions=hooks.braking,
        decisions=hooks.decisions,
    )
