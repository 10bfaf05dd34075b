"""The paper's case study as a timing rule: where everyone starts and when the pedestrian walks.

The rule (all derived from the configuration, never from outcomes):

1. The AV starts `av_start_distance_m` before the crossing's centreline in the inside (left) lane at
   its cruise speed. An AV that never changes speed reaches the centreline at the strike time
   T = av_start_distance_m / v_av.
2. The pedestrian walks at 4 ft/s straight along the crossing from the right kerb. It starts walking
   at T minus the time it needs from its waiting spot to the strike point: its centre on the AV's
   right side line (+ strike_lateral_m). So an unbraked AV strikes it.
3. Before walking it waits in the outside lane, its body just inside the line of the transmitter's right
   side (ped_wait_inset_m), so that the transmitter stops for it by SUMO's own junction model and,
   once stopped, hides it from the AV's lane.
4. The transmitter drives at transmitter_speed_factor x v_av. It is placed so that, braking at its
   transmitter_decel_mps2 from the last moment, it comes to rest at the stop line
   transmitter_settle_s before the pedestrian walks; the pedestrian appears ped_notice_s before the
   transmitter has to start braking. At rest the transmitter hides the pedestrian from the AV until
   the pedestrian steps out in front of it into the AV's lane.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from scenarios.run_config import RunConfig, blame, check_speeds
from sumo_net.geometry import RoadGeometry
from v2v_controller.validation import ConfigError

AV_ID = "av"
TRANSMITTER_ID = "transmitter"
PED_ID = "ped"

# Measured on SUMO 1.28: a car stopping for a pedestrian on this crossing halts with its front
# bumper 1.0 m before the stop line. Used only to place the transmitter; SUMO decides where it stops.
TRANSMITTER_STOP_BEFORE_LINE_M = 1.0
# The pedestrian stays this far inside the crossing polygon at the far kerb: off it SUMO maps the
# person onto the walking area, where neither yielding nor collision checks happen.
KERB_INSET_M = 0.05


@dataclass(frozen=True)
class PaperTimeline:
    """Positions (m, network x/y), speeds (m/s) and times (s) of the case study."""

    av_speed_mps: float
    av_start_x_m: float
    av_lane_index: int
    av_lane_y_m: float
    strike_time_s: float
    ped_x_m: float
    ped_wait_y_m: float
    ped_strike_y_m: float
    ped_end_y_m: float
    ped_speed_mps: float
    ped_appear_time_s: float
    ped_walk_time_s: float
    ped_done_time_s: float
    transmitter_speed_mps: float
    transmitter_start_x_m: float
    transmitter_lane_index: int
    transmitter_lane_y_m: float
    transmitter_stop_x_m: float
    transmitter_rest_time_s: float
    variant: str = "waiting"
    transmitter_brake_time_s: float = float("nan")
    """Walking: when the transmitter's yielding model (v2v_controller.yielding) is planned to start
    braking at scene.yield_decel_mps2; waiting: NaN (SUMO's junction model stops it)."""
    transmitter_lane_far_y_m: float = float("nan")
    """The outside lane's far (left) edge: a pedestrian beyond it has crossed the transmitter's path."""

    def ped_state(self, time_s: float) -> tuple[float, float, float, float] | None:
        """The pedestrian's (x, y, vx, vy) at `time_s`, or None before it appears."""
        if time_s + 1e-9 < self.ped_appear_time_s:
            return None
        walked_s = min(max(time_s - self.ped_walk_time_s, 0.0), self.ped_done_time_s - self.ped_walk_time_s)
        moving = self.ped_walk_time_s <= time_s < self.ped_done_time_s
        return (
            self.ped_x_m,
            self.ped_wait_y_m + walked_s * self.ped_speed_mps,
            0.0,
            self.ped_speed_mps if moving else 0.0,
        )


def paper_timeline(config: RunConfig, geometry: RoadGeometry) -> PaperTimeline:
    """Apply the timing rule. Raises ConfigError if the scene does not fit on the road, or a car
    (the transmitter drives at transmitter_speed_factor x the AV's speed) would exceed its limit."""
    scene = config.scene
    check_speeds(config, max(1.0, scene.transmitter_speed_factor))
    car_lanes = geometry.eastbound_lanes[1:]
    if len(car_lanes) < 2:
        raise ConfigError("road.lanes_per_direction", config.road.lanes_per_direction, "the scene needs 2")
    outside, inside = car_lanes[0], car_lanes[1]
    v_av = scene.av_speed_mps
    strike_time = scene.av_start_distance_m / v_av
    av_start_x = geometry.crossing_x_m - scene.av_start_distance_m
    if av_start_x - scene.av_length_m < geometry.road_start_x_m:
        raise blame(
            config,
            ("scene.av_start_distance_m", "scene.av_length_m"),
            f"the AV's rear would start {geometry.road_start_x_m - av_start_x + scene.av_length_m:.2f} m"
            " before the start of the road",
        )
    # The pedestrian walks north (+y) from the south (right) kerb of the eastbound carriageway:
    # waiting, from inside the line of the stopped transmitter's right side; walking, from the
    # sidewalk, ped_start_back_m behind the kerb.
    walking = scene.variant == "walking"
    if walking:
        wait_y = geometry.crossing_south_y_m - scene.ped_start_back_m
    else:
        wait_y = (
            outside.centre_y_m
            - scene.transmitter_width_m / 2.0
            + scene.ped_width_m / 2.0
            + scene.ped_wait_inset_m
        )
    strike_y = inside.centre_y_m - scene.av_width_m / 2.0 + scene.strike_lateral_m
    if strike_y <= wait_y:
        raise blame(
            config,
            ("scene.strike_lateral_m", "scene.av_width_m", "scene.transmitter_width_m",
             "scene.ped_width_m", "scene.ped_wait_inset_m"),
            f"the strike point (y = {strike_y:.2f} m, the AV's right side + strike_lateral_m) would lie"
            f" at or behind where the pedestrian waits (y = {wait_y:.2f} m)",
        )  # fmt: skip
    end_y = geometry.crossing_north_y_m - KERB_INSET_M
    walk_time = strike_time - (strike_y - wait_y) / scene.ped_speed_mps
    done_time = walk_time + (end_y - wait_y) / scene.ped_speed_mps

    v_tx = scene.transmitter_speed_factor * v_av
    stop_x = geometry.stop_line_x_m - TRANSMITTER_STOP_BEFORE_LINE_M
    lane_far_y = outside.centre_y_m + outside.width_m / 2.0
    brake_time = float("nan")
    if walking:
        # As in the waiting scene, the transmitter is at rest transmitter_settle_s before the
        # pedestrian steps into the road (its body over the kerb, into the transmitter's lane),
        # braking at yield_decel_mps2 from the moment its yielding model starts (the last moment
        # that comfortable rate still stops it: v^2 / 2b before its stop).
        kerb_y = geometry.crossing_south_y_m
        # It walks north, so its body's extent along y is its length (SUMO's person is ped_length_m
        # along its heading).
        steps_out = walk_time + (kerb_y - scene.ped_length_m / 2.0 - wait_y) / scene.ped_speed_mps
        rest_time = steps_out - scene.transmitter_settle_s
        brake_time = rest_time - v_tx / scene.yield_decel_mps2
        tx_start_x = stop_x - v_tx * v_tx / (2.0 * scene.yield_decel_mps2) - v_tx * brake_time
        # It must see the pedestrian before then: the pedestrian stands on the sidewalk from
        # ped_notice_s before (or from when it starts walking, if that is earlier).
        appear_time = min(walk_time, brake_time - scene.ped_notice_s)
    else:
        half_brake_s = v_tx / (2.0 * scene.transmitter_decel_mps2)
        rest_time = walk_time - scene.transmitter_settle_s
        # Braking from v at b takes v/b and covers v^2/2b, which the unbraked car covers in v/2b: so it
        # starts braking v/2b before, and comes to rest v/2b after, the moment it would pass unbraked.
        unbraked_arrival = rest_time - half_brake_s
        tx_start_x = stop_x - v_tx * unbraked_arrival
        appear_time = unbraked_arrival - half_brake_s - scene.ped_notice_s
    timing = ("scene.av_speed_mph", "scene.av_start_distance_m", "scene.transmitter_speed_factor",
              "scene.transmitter_decel_mps2", "scene.yield_decel_mps2", "scene.transmitter_settle_s",
              "scene.ped_notice_s", "scene.ped_speed_mps", "scene.strike_lateral_m")  # fmt: skip
    if appear_time < 0.0:
        raise blame(
            config,
            timing,
            f"the pedestrian would have to appear at {appear_time:.2f} s, before the run starts, for"
            " the transmitter to stop for it",
        )
    if tx_start_x - scene.transmitter_length_m <= av_start_x:
        raise blame(
            config,
            timing,
            f"the transmitter would start at x = {tx_start_x:.1f} m, not ahead of the AV"
            f" (x = {av_start_x:.1f} m) in the next lane",
        )
    return PaperTimeline(
        av_speed_mps=v_av,
        av_start_x_m=av_start_x,
        av_lane_index=inside.index,
        av_lane_y_m=inside.centre_y_m,
        strike_time_s=strike_time,
        ped_x_m=geometry.crossing_x_m,
        ped_wait_y_m=wait_y,
        ped_strike_y_m=strike_y,
        ped_end_y_m=end_y,
        ped_speed_mps=scene.ped_speed_mps,
        ped_appear_time_s=appear_time,
        ped_walk_time_s=walk_time,
        ped_done_time_s=done_time,
        transmitter_speed_mps=v_tx,
        transmitter_start_x_m=tx_start_x,
        transmitter_lane_index=outside.index,
        transmitter_lane_y_m=outside.centre_y_m,
        transmitter_stop_x_m=stop_x,
        transmitter_rest_time_s=rest_time,
        variant=scene.variant,
        transmitter_brake_time_s=brake_time,
        transmitter_lane_far_y_m=lane_far_y,
    )


def paper_routes_xml(config: RunConfig, geometry: RoadGeometry, timeline: PaperTimeline) -> str:
    """SUMO route file: vehicle types (no driver imperfection: sigma = speedDev = 0) and the two cars.

    The AV ignores junction foes (jmIgnoreJunctionFoeProb = 1); with speed mode 34 set by the adapter,
    only the project's controller ever brakes it.
    """
    scene = config.scene
    road_speed = config.road.speed_limit_mps
    route = " ".join(geometry.eastbound_route)
    start = geometry.road_start_x_m
    return f"""<routes>
  <vType id="av_type" vClass="passenger" length="{scene.av_length_m:.4f}" width="{scene.av_width_m:.4f}"
         minGap="2.5" accel="2.6" decel="4.5" emergencyDecel="{config.braking.max_decel_mps2:.4f}"
         maxSpeed="{max(road_speed, timeline.av_speed_mps):.4f}" sigma="0" speedDev="0"
         jmIgnoreJunctionFoeProb="1" jmIgnoreFoeProb="1" jmIgnoreFoeSpeed="1000"/>
  <vType id="transmitter_type" vClass="passenger" length="{scene.transmitter_length_m:.4f}"
         width="{scene.transmitter_width_m:.4f}" minGap="2.5" accel="2.6"
         decel="{scene.transmitter_decel_mps2:.4f}" emergencyDecel="9.0"
         maxSpeed="{timeline.transmitter_speed_mps:.4f}" sigma="0" speedDev="0"/>
  <vType id="ped_type" vClass="pedestrian" length="{scene.ped_length_m:.4f}" width="{scene.ped_width_m:.4f}"
         speedDev="0"/>
  <route id="eastbound" edges={quoteattr(route)}/>
  <vehicle id="{TRANSMITTER_ID}" type="transmitter_type" route="eastbound" depart="0"
           departLane="{timeline.transmitter_lane_index}"
           departPos="{timeline.transmitter_start_x_m - start:.4f}"
           departSpeed="{timeline.transmitter_speed_mps:.4f}"/>
  <vehicle id="{AV_ID}" type="av_type" route="eastbound" depart="0" departLane="{timeline.av_lane_index}"
           departPos="{timeline.av_start_x_m - start:.4f}" departSpeed="{timeline.av_speed_mps:.4f}"/>
</routes>
"""
