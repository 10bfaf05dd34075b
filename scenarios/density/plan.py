"""The `density` scenario family: random multilane traffic, a share of it equipped with V2V, some of
it AVs, pedestrians crossing midblock at random times, optional cars parked along the kerb.

Everything random is drawn here, up front, from the run's one seeded Generator (`plan_density`):
which vehicle comes when, in which lane, of which type and role; which pedestrian crosses where,
when, which way and how tall. SUMO then drives the human vehicles and the AVs between brake
decisions, and the run (`scenarios.density.run`) adds the controller on top.

Traffic is stationary from the first step: each lane's vehicles form a renewal process of time
headways (a shifted exponential, the classic model of free-flowing traffic), extended backwards in
time, so the vehicles that "entered" before t = 0 start spread along the road and the rest enter
at the road's start as the process goes on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple
from xml.sax.saxutils import quoteattr

import numpy as np

from sumo_net.geometry import CrossingInfo, RoadGeometry, edge_at
from v2v_controller.units import PED_LENGTH_M, PED_WIDTH_M
from v2v_controller.validation import (
    ConfigError,
    require_bool,
    require_choice,
    require_in_range,
    require_int,
    require_non_negative,
    require_positive,
)
from v2v_controller.world import VehicleState

if TYPE_CHECKING:  # pragma: no cover - types only
    from scenarios.run_config import RunConfig


class VehicleType(NamedTuple):
    """A vehicle class: body (m) and SUMO's driving limits (m/s^2)."""

    length_m: float
    width_m: float
    height_m: float
    accel_mps2: float
    decel_mps2: float
    emergency_decel_mps2: float


VEHICLE_TYPES: dict[str, VehicleType] = {
    # Mid-size sedan (Toyota Camry: 4.88 x 1.84 x 1.44 m); SUMO's passenger-car limits.
    "car": VehicleType(4.88, 1.84, 1.44, 2.6, 4.5, 9.0),
    # Mid-size SUV (Toyota Highlander: 4.95 x 1.93 x 1.73 m); passenger-car limits.
    "suv": VehicleType(4.95, 1.93, 1.73, 2.6, 4.5, 9.0),
    # Panel van (Ford Transit 148 in. medium roof: 5.98 x 2.06 x 2.53 m); SUMO's delivery limits.
    "van": VehicleType(5.98, 2.06, 2.53, 2.0, 4.5, 9.0),
    # Box truck (class 6 straight truck, ~8.5 x 2.5 x 3.5 m); SUMO's truck limits.
    "truck": VehicleType(8.5, 2.5, 3.5, 1.3, 4.0, 7.0),
}
"""The vehicle mix's classes, in the order of `DensityConfig.vehicle_mix`."""

TYPE_NAMES: tuple[str, ...] = tuple(VEHICLE_TYPES)
MIN_GAP_M = 2.5  # SUMO's default standstill gap
DRIVER_TAU_S = 1.0  # SUMO's default car-following headway (Krauss tau)
_INSERTION_MARGIN_S = 0.1


def insertion_headway_s(leader: VehicleType, follower: VehicleType, speed_mps: float) -> float:
    """The shortest front-to-front time headway (s) at which SUMO inserts `follower` behind
    `leader`, both at `speed_mps`, without delaying it: the net gap must hold minGap + speed x tau,
    plus the difference of their braking distances where the follower brakes worse (Krauss' safe
    gap), plus 0.1 s to spare. Shorter headways would make SUMO hold vehicles back and the flow
    driven fall below the flow planned.
    """
    extra_brake_m = max(0.0, speed_mps**2 / 2.0 * (1.0 / follower.decel_mps2 - 1.0 / leader.decel_mps2))
    return DRIVER_TAU_S + (MIN_GAP_M + leader.length_m + extra_brake_m) / speed_mps + _INSERTION_MARGIN_S


SIDEWALK_INSET_M = 1.0
"""A pedestrian waits this far behind the kerb line (on the sidewalk, where a car parked at the
kerb can hide it) and walks to as far behind the opposite kerb."""
PARKED_KERB_OFFSET_M = 0.1  # a parked car's side this far from the kerb line, on the kerb strip
PARKED_SPACING_M = 1.0  # bumper to bumper between parked cars


@dataclass(frozen=True)
class DensityConfig:
    """[density]: the traffic, the equipment and the pedestrians. Defaults and their sources:

    - flow_veh_per_h_per_lane = 600: a moderate arterial flow, a third of a lane's capacity
      (~1,800 veh/h); the shipped density sweep covers 200-1,800.
    - min_headway_s = 1.0: the shift of the exponential headways (no two vehicles in a lane enter
      closer than 1 s, roughly the shortest headways drivers keep), raised where SUMO needs more to
      insert a vehicle behind its leader without delay (insertion_headway_s: about 1.65 s for two
      cars at 30 mph); the mean headway stays 3600 / flow.
    - vehicle_mix = (0.55, 0.30, 0.10, 0.05): shares of car, SUV, van and truck (an assumption in the
      spirit of US traffic, where SUVs and pickups are now most new light vehicles; see
      VEHICLE_TYPES for each body).
    - av_share = 0.1: each vehicle is an AV running the controller with this probability.
    - equipped_share = 0.5: each other vehicle carries the sensor and V2V with this probability (the
      penetration rate; the middle of the 0-100 % sweep). AVs are always equipped.
    - ped_rate_per_h = 120: pedestrians per hour and crossing, Poisson arrivals (one every 30 s).
    - child_share = 0.2, adult_height_m = 1.719 (SUMO's person default), child_height_m = 1.2 (a
      7-year-old, CDC growth charts): heights matter only with height-aware occlusion.
    - ped_start_s = 5: no pedestrian steps out earlier (SUMO has filled in the AVs' subscriptions).
    - duration_s = 90: simulated time; pedestrians arrive only while they can finish crossing.
    - parked_per_side = 0, parked_type = "suv", parked_gap_m = 1.0: cars parked at the kerb on the
      approach side of each crossing, both directions, their nearest bumper this far from the
      crossing's edge (the child stepping out from behind a parked car). They are static occluders
      on the kerb strip: SUMO's traffic never meets them.
    - follow_window_s = 5: a braking AV's follower is watched while the AV brakes and this long after.
    - resume_clear_m = 20: an AV that has braked is handed back to SUMO (which drives it on, blind to
      pedestrians) only once its brake is released and no pedestrian it knows of stands in its path
      from its rear to this far ahead (about 2.5 s of SUMO's 2.6 m/s^2 start from rest); until then
      it holds its speed (the paper's eq. 17), at rest included.
    - rear_ttc_s = 1.5, rear_drac_mps2 = 3.35: a follower's conflict thresholds: car-following TTC at
      or under 1.5 s (Hayward's classic threshold), or a deceleration rate to avoid the crash above
      3.35 m/s^2 (Archer's DRAC threshold).
    - lane_changes = false: every vehicle holds its lane (SUMO's lane-change mode 0 from its
      departure on, and again when an AV is handed back). SUMO's lane changes either move a
      vehicle a whole lane (3.66 m) sideways in one 0.02 s step, through anything beside it (its
      default; a pedestrian on the crossing was struck that way at up to 10 m/s), or, made
      continuous, slide and turn a vehicle that stops mid-manoeuvre (measured over the 875 runs of
      the shipped density sweeps: 5,085 steps of vehicles moving sideways at standstill, bodies
      turned up to 53 degrees off their lane, three AV "standstill contacts" that were the AV's
      body sliding into a pedestrian). Holding vehicles in lane keeps every footprint where its
      lane puts it. Traffic still flows in all four lanes; a vehicle behind one stopped at the
      crossing waits (passing a vehicle stopped at a crosswalk is unlawful: Uniform Vehicle Code
      11-502(d)), and the AV that passes it in the next lane, the paper's case, still does.
    - lane_change_duration_s = 5, with lane_changes = true: lane changes move a vehicle sideways
      continuously over 5 s (SUMO's --lanechange.duration; naturalistic lane changes take about
      5-6 s on average, Toledo & Zohar, "Modeling duration of lane changes", TRR 1999, 2007), at
      most 0.1 x its speed sideways and not at all at rest (SUMO's lcMaxSpeedLatFactor and
      lcMaxSpeedLatStanding; an AV under the controller's command likewise). SUMO does not keep
      to those bounds everywhere: a vehicle it stops mid-manoeuvre (for a pedestrian) can still
      slide; prefer the default for collision counts.
    All vehicles drive at the scene's speed (`scene.av_speed_mph`), pedestrians walk at
    `scene.ped_speed_mps`.
    """

    flow_veh_per_h_per_lane: float = 600.0
    min_headway_s: float = 1.0
    vehicle_mix: tuple[float, ...] = (0.55, 0.30, 0.10, 0.05)
    av_share: float = 0.1
    equipped_share: float = 0.5
    ped_rate_per_h: float = 120.0
    child_share: float = 0.2
    adult_height_m: float = 1.719
    child_height_m: float = 1.2
    ped_start_s: float = 5.0
    duration_s: float = 90.0
    parked_per_side: int = 0
    parked_type: str = "suv"
    parked_gap_m: float = 1.0
    follow_window_s: float = 5.0
    resume_clear_m: float = 20.0
    rear_ttc_s: float = 1.5
    rear_drac_mps2: float = 3.35
    lane_changes: bool = False
    lane_change_duration_s: float = 5.0

    ADDED_KEYS: ClassVar[dict[str, Any]] = {"lane_changes": True, "lane_change_duration_s": 0.0}
    """Keys added after results were published, with the value that behaves as before they existed
    (left out of the digest while they hold it: scenarios.run_config.RunConfig.inert_keys)."""

    def __post_init__(self) -> None:
        flow = require_positive("density.flow_veh_per_h_per_lane", self.flow_veh_per_h_per_lane)
        headway = require_positive("density.min_headway_s", self.min_headway_s)
        if 3600.0 / flow <= headway:
            raise ConfigError(
                "density.flow_veh_per_h_per_lane",
                self.flow_veh_per_h_per_lane,
                f"must leave a mean headway above density.min_headway_s ({headway:g} s),"
                f" i.e. be below {3600.0 / headway:g} veh/h/lane",
            )
        mix = self.vehicle_mix
        if not isinstance(mix, list | tuple) or len(mix) != len(TYPE_NAMES):
            raise ConfigError(
                "density.vehicle_mix", mix, f"must list {len(TYPE_NAMES)} shares: {', '.join(TYPE_NAMES)}"
            )
        # Each share checked before it is converted: a string or a nested list is a ConfigError.
        shares = [require_non_negative(f"density.vehicle_mix[{i}]", v) for i, v in enumerate(mix)]
        object.__setattr__(self, "vehicle_mix", tuple(shares))
        mix = self.vehicle_mix
        if abs(sum(mix) - 1.0) > 1e-6:
            raise ConfigError("density.vehicle_mix", list(mix), "shares must add up to 1")
        for name in ("av_share", "equipped_share", "child_share"):
            require_in_range(f"density.{name}", getattr(self, name), 0.0, 1.0)
        require_non_negative("density.ped_rate_per_h", self.ped_rate_per_h)
        require_positive("density.adult_height_m", self.adult_height_m)
        require_positive("density.child_height_m", self.child_height_m)
        require_non_negative("density.ped_start_s", self.ped_start_s)
        require_positive("density.duration_s", self.duration_s)
        require_int("density.parked_per_side", self.parked_per_side, 0)
        require_choice("density.parked_type", self.parked_type, TYPE_NAMES)
        require_non_negative("density.parked_gap_m", self.parked_gap_m)
        require_non_negative("density.follow_window_s", self.follow_window_s)
        require_non_negative("density.resume_clear_m", self.resume_clear_m)
        require_positive("density.rear_ttc_s", self.rear_ttc_s)
        require_positive("density.rear_drac_mps2", self.rear_drac_mps2)
        require_bool("density.lane_changes", self.lane_changes)
        require_positive("density.lane_change_duration_s", self.lane_change_duration_s)


def density_of(config: RunConfig) -> DensityConfig:
    """The [density] table of a density run's configuration."""
    table: DensityConfig = config.table("density")
    return table


class PlannedVehicle(NamedTuple):
    """One vehicle of the plan. `role` is "av", "equipped" or "plain"; `along_m` is where it starts,
    measured from its route's start (0 for a vehicle entering after t = 0).
    """

    vehicle_id: str
    type_name: str
    role: str
    direction: int
    lane_index: int
    depart_s: float
    along_m: float


class PlannedPedestrian(NamedTuple):
    """One crossing: which crossing (index into RoadGeometry.crossings), when the pedestrian steps
    off the sidewalk (s), which way (+1 north, -1 south), its height (m) and walking speed (m/s).
    """

    ped_id: str
    crossing_index: int
    start_s: float
    direction: int
    height_m: float
    speed_mps: float
    child: bool


@dataclass(frozen=True)
class DensityPlan:
    """Everything random about a density run, drawn before SUMO starts."""

    vehicles: tuple[PlannedVehicle, ...]
    pedestrians: tuple[PlannedPedestrian, ...]
    parked: tuple[VehicleState, ...]
    speed_mps: float

    @property
    def av_ids(self) -> tuple[str, ...]:
        return tuple(v.vehicle_id for v in self.vehicles if v.role == "av")

    @property
    def equipped_ids(self) -> tuple[str, ...]:
        """AVs and equipped vehicles: the ones that sense and broadcast."""
        return tuple(v.vehicle_id for v in self.vehicles if v.role != "plain")


def crossing_path(crossing: CrossingInfo, direction: int) -> tuple[float, float]:
    """Start and end y (m) of a pedestrian's walk over `crossing` going `direction` (+1 north)."""
    south = crossing.south_y_m - SIDEWALK_INSET_M
    north = crossing.north_y_m + SIDEWALK_INSET_M
    return (south, north) if direction > 0 else (north, south)


def pedestrian_at(
    ped: PlannedPedestrian, crossing: CrossingInfo, time_s: float
) -> tuple[float, float, float] | None:
    """(x, y, heading_deg) of the pedestrian at `time_s`, or None before it starts or once it has
    crossed.
    """
    start_y, end_y = crossing_path(crossing, ped.direction)
    walked = (time_s - ped.start_s) * ped.speed_mps
    if walked < -1e-9 or walked > abs(end_y - start_y):
        return None
    walked = max(0.0, walked)  # a step time a rounding error short of the start is the start
    return crossing.x_m, start_y + ped.direction * walked, 0.0 if ped.direction > 0 else 180.0


def walk_time_s(crossing: CrossingInfo, speed_mps: float) -> float:
    """How long a pedestrian takes over `crossing`, sidewalk to sidewalk (s)."""
    start_y, end_y = crossing_path(crossing, +1)
    return abs(end_y - start_y) / speed_mps


def require_insertable(config: DensityConfig, speed_mps: float) -> None:
    """ConfigError unless the flow's mean headway exceeds the longest headway SUMO needs to insert
    a vehicle of the mix behind another at `speed_mps` (insertion_headway_s).
    """
    present = [
        VEHICLE_TYPES[name] for name, share in zip(TYPE_NAMES, config.vehicle_mix, strict=True) if share > 0
    ]
    longest = max(insertion_headway_s(a, b, speed_mps) for a in present for b in present)
    # (DensityConfig itself holds the mean headway above min_headway_s.)
    if longest >= 3600.0 / config.flow_veh_per_h_per_lane:
        raise ConfigError(
            "density.flow_veh_per_h_per_lane",
            config.flow_veh_per_h_per_lane,
            f"is above what SUMO can insert at {speed_mps:.2f} m/s with this vehicle mix"
            f" (headways of at least {longest:.2f} s, i.e. below {3600.0 / longest:.0f} veh/h/lane)",
        )


def plan_density(
    config: DensityConfig,
    geometry: RoadGeometry,
    speed_mps: float,
    ped_speed_mps: float,
    rng: np.random.Generator,
) -> DensityPlan:
    """Draw the run's traffic and pedestrians from `rng`, in a fixed order (lanes east then west,
    inner lanes last; then crossings west to east), so the same seed gives the same plan.
    """
    require_insertable(config, speed_mps)
    mean_headway_s = 3600.0 / config.flow_veh_per_h_per_lane
    mix = np.asarray(config.vehicle_mix, dtype=float)
    mix = mix / mix.sum()
    vehicles: list[PlannedVehicle] = []
    for route, direction, lanes, tag in (
        (geometry.eastbound_route, +1, geometry.eastbound_lanes, "e"),
        (geometry.westbound_route, -1, geometry.westbound_lanes, "w"),
    ):
        start, _ = geometry.edge_spans_m[route[0]]
        _, end = geometry.edge_spans_m[route[-1]]
        # Start no nearer the road's end than 20 m, so nobody leaves in its first steps.
        route_length_m = abs(end - start) - 20.0
        for lane in lanes[1:]:
            # Vehicles that entered up to route_length / speed before t = 0 are on the road now.
            t = -route_length_m / speed_mps
            count = 0
            leader: VehicleType | None = None
            while True:
                type_name = TYPE_NAMES[int(rng.choice(len(TYPE_NAMES), p=mix))]
                body = VEHICLE_TYPES[type_name]
                # Shifted exponential headways; the shift is at least what SUMO needs to insert.
                shift_s = config.min_headway_s
                if leader is not None:
                    shift_s = max(shift_s, insertion_headway_s(leader, body, speed_mps))
                t += shift_s + rng.exponential(mean_headway_s - shift_s)
                if t > config.duration_s:
                    break
                leader = body
                if rng.random() < config.av_share:
                    role = "av"
                elif rng.random() < config.equipped_share:
                    role = "equipped"
                else:
                    role = "plain"
                along = max(0.0, -t * speed_mps)
                vehicles.append(
                    PlannedVehicle(
                        f"{tag}{lane.index}_{count:05d}", type_name, role, direction, lane.index,
                        max(0.0, t), along,
                    )
                )  # fmt: skip
                count += 1
    pedestrians: list[PlannedPedestrian] = []
    if config.ped_rate_per_h > 0.0:
        mean_gap_s = 3600.0 / config.ped_rate_per_h
        for index, crossing in enumerate(geometry.crossings):
            latest_s = config.duration_s - walk_time_s(crossing, ped_speed_mps)
            t = config.ped_start_s
            count = 0
            while True:
                t += rng.exponential(mean_gap_s)
                if t > latest_s:
                    break
                direction = 1 if rng.random() < 0.5 else -1
                child = bool(rng.random() < config.child_share)
                height = config.child_height_m if child else config.adult_height_m
                pedestrians.append(
                    PlannedPedestrian(
                        f"ped{index}_{count:04d}", index, round(t, 6), direction, height, ped_speed_mps, child
                    )
                )
                count += 1
    return DensityPlan(
        vehicles=tuple(vehicles),
        pedestrians=tuple(sorted(pedestrians, key=lambda p: (p.start_s, p.ped_id))),
        parked=parked_vehicles(config, geometry),
        speed_mps=speed_mps,
    )


def parked_vehicles(config: DensityConfig, geometry: RoadGeometry) -> tuple[VehicleState, ...]:
    """The static occluders: `parked_per_side` cars at each crossing's approach kerb, per direction.

    Eastbound traffic approaches from the west on the south side, westbound from the east on the
    north side. Each is a VehicleState at rest (front bumper, heading of its kerb's traffic).
    """
    if config.parked_per_side == 0:
        return ()
    body = VEHICLE_TYPES[config.parked_type]
    parked: list[VehicleState] = []
    for index, crossing in enumerate(geometry.crossings):
        edge_x = crossing.width_m / 2.0 + config.parked_gap_m
        for k in range(config.parked_per_side):
            offset = edge_x + k * (body.length_m + PARKED_SPACING_M)
            # Eastbound side: the front bumper faces the crossing from the west.
            parked.append(
                VehicleState(
                    f"parked{index}_s{k}", crossing.x_m - offset,
                    crossing.south_y_m - PARKED_KERB_OFFSET_M - body.width_m / 2.0, 90.0, 0.0, 0.0,
                    body.length_m, body.width_m, body.height_m,
                )
            )  # fmt: skip
            parked.append(
                VehicleState(
                    f"parked{index}_n{k}", crossing.x_m + offset,
                    crossing.north_y_m + PARKED_KERB_OFFSET_M + body.width_m / 2.0, 270.0, 0.0, 0.0,
                    body.length_m, body.width_m, body.height_m,
                )
            )  # fmt: skip
    return tuple(parked)


def density_routes_xml(plan: DensityPlan, geometry: RoadGeometry) -> str:
    """The route file: one vType per class (and an AV variant that SUMO's junction logic does not
    make yield: the AV sees pedestrians only through its sensor and V2V), then every vehicle, those
    on the road at t = 0 leaders first (SUMO inserts in file order), the rest by departure time.
    """
    speed = f"{plan.speed_mps:.4f}"
    lines = ["<routes>"]
    for name, body in VEHICLE_TYPES.items():
        common = (
            f'length="{body.length_m}" width="{body.width_m}" height="{body.height_m}" minGap="{MIN_GAP_M}"'
            f' accel="{body.accel_mps2}" decel="{body.decel_mps2}"'
            f' emergencyDecel="{body.emergency_decel_mps2}" maxSpeed="{speed}" sigma="0" speedDev="0"'
            # With lane changes on (DensityConfig.lane_changes): no sideways motion at rest, at
            # most 0.1 x the speed while moving.
            ' lcMaxSpeedLatStanding="0" lcMaxSpeedLatFactor="0.1"'
        )
        v_class = "truck" if name == "truck" else "delivery" if name == "van" else "passenger"
        lines.append(f'  <vType id="{name}" vClass="{v_class}" {common}/>')
        lines.append(f'  <vType id="{name}_av" vClass="{v_class}" {common} jmIgnoreJunctionFoeProb="1"/>')
    lines.append(
        f'  <vType id="ped_type" vClass="pedestrian" length="{PED_LENGTH_M}" width="{PED_WIDTH_M}"'
        ' speedDev="0"/>'
    )
    entries: list[tuple[float, float, str]] = []
    for vehicle in plan.vehicles:
        route = geometry.eastbound_route if vehicle.direction > 0 else geometry.westbound_route
        edge = edge_at(geometry, route, vehicle.direction, vehicle.along_m)
        origin = geometry.edge_spans_m[route[0]][0]
        start, _ = geometry.edge_spans_m[edge]
        depart_pos = vehicle.direction * (origin + vehicle.direction * vehicle.along_m - start)
        type_id = f"{vehicle.type_name}_av" if vehicle.role == "av" else vehicle.type_name
        remaining = " ".join(route[route.index(edge) :])
        entries.append(
            (
                vehicle.depart_s,
                -vehicle.along_m,
                f'  <vehicle id="{vehicle.vehicle_id}" type="{type_id}" depart="{vehicle.depart_s:.2f}"'
                f' departLane="{vehicle.lane_index}" departPos="{max(0.0, depart_pos):.2f}"'
                f' departSpeed="{speed}"><route edges={quoteattr(remaining)}/></vehicle>',
            )
        )
    lines += [line for _, _, line in sorted(entries, key=lambda item: (item[0], item[1]))]
    lines.append("</routes>")
    return "\n".join(lines) + "\n"
