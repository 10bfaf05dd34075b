"""The AV's collision-avoidance controller: fuse what it knows, compute TTC, brake (eqs. 1-18).

Each step the controller keeps the latest own detection and the latest V2V message per pedestrian,
uses for each pedestrian whichever of the two was measured most recently (own sensor on a tie), takes
the smallest TTC over pedestrians, turns it into a brake pressure (eq. 17-18), passes that through
the brake actuator and returns the acceleration and speed to command for the next step.

The post-contact rule (beyond the paper, which ends at the collision): while the AV's footprint
touches a pedestrian it brakes at P_max, whatever its TTC; after a contact that began while it moved
(a collision) it keeps braking at P_max to a standstill and stays at rest for the rest of the run,
as a driver stops at the scene. Production cars do the same by themselves: a secondary-collision
brake (e.g. Volkswagen's Multi Collision Brake) brakes automatically once the airbag control unit
has registered an impact. Without it, eq. 17 would hold the AV's speed once the pedestrian, now
under or beside its bumper, gives no valid TTC, and the AV would drive on through it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from v2v_controller.braking import BrakeActuator, BrakingConfig, pressure_to_decel_mps2
from v2v_controller.channel import ChannelConfig, Message, usable_state
from v2v_controller.collision import MOVING_MPS
from v2v_controller.sensor import Detection, SensorConfig
from v2v_controller.strategy import Strategy
from v2v_controller.ttc import (
    AV_RADIUS_M,
    NO_TTC_S,
    OVERLAP_RULES,
    PEDESTRIAN_RADIUS_M,
    OverlapRule,
    path_distance_m,
    time_to_collision_ahead,
    turning,
)
from v2v_controller.validation import require_choice, require_positive
from v2v_controller.world import TIME_EPS_S, VehicleState, WorldSnapshot

INFO_NONE, INFO_V2V, INFO_SENSOR = "none", "v2v", "sensor"
_new_known = tuple.__new__


AV_RADIUS_RULES: tuple[str, ...] = ("fixed", "half_length")


@dataclass(frozen=True)
class TTCConfig:
    """Sphere radii (paper: AV 7.3 ft = half the RX8's length; pedestrian 5 ft) and the eq. 14 rule.

    `av_radius_rule`: "fixed" uses av_radius_m for every AV (the paper's RX8); "half_length" takes
    the paper's definition, half the body length, from each AV's own length (a truck's sphere must
    reach its front bumper: with the RX8's 2.2 m, a pedestrian ahead of an 8.5 m truck's front can
    be off every collision course). For the RX8 both give 2.225 m.
    """

    av_radius_m: float = AV_RADIUS_M
    ped_radius_m: float = PEDESTRIAN_RADIUS_M
    overlap: OverlapRule = "tau_plus"
    av_radius_rule: str = "fixed"

    def __post_init__(self) -> None:
        require_positive("ttc.av_radius_m", self.av_radius_m)
        require_positive("ttc.ped_radius_m", self.ped_radius_m)
        require_choice("ttc.overlap", self.overlap, OVERLAP_RULES)
        require_choice("ttc.av_radius_rule", self.av_radius_rule, AV_RADIUS_RULES)

    def av_radius_for(self, length_m: float) -> float:
        """The AV's sphere radius (m) for a body `length_m` long, under av_radius_rule."""
        return length_m / 2.0 if self.av_radius_rule == "half_length" else self.av_radius_m


class AVDecision(NamedTuple):
    """One step of the controller, all in SI units. `pressure_bar` is eq. 18's command (0 when there
    is no brake decision; P_max under the post-contact rule); `applied_pressure_bar` what the brake
    actuator delivers now; `post_contact` whether the post-contact rule brakes (see the module).
    """

    time_s: float
    ttc_s: float
    info_source: str
    target_id: str
    info_x_m: float
    info_y_m: float
    info_age_s: float
    brake_decision: bool
    pressure_bar: float
    applied_pressure_bar: float
    cmd_accel_mps2: float
    cmd_speed_mps: float
    post_contact: bool = False


class _Known(NamedTuple):
    """A pedestrian state the AV holds: where from, where, how fast, measured when."""

    source: str
    object_id: str
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    measurement_time_s: float


class AVController:
    """The subject AV's controller. Holds its knowledge and brake state; the vehicle is elsewhere."""

    def __init__(
        self,
        av_id: str,
        strategy: Strategy,
        braking: BrakingConfig,
        ttc: TTCConfig,
        channel: ChannelConfig,
        sensor: SensorConfig,
        cruise_speed_mps: float,
        step_length_s: float,
    ) -> None:
        self.av_id = av_id
        self.strategy = strategy
        self.braking = braking
        self.ttc = ttc
        self.channel = channel
        self.sensor = sensor
        self.cruise_speed_mps = cruise_speed_mps
        self.step_length_s = step_length_s
        self._actuator = BrakeActuator(braking)
        self._own_valid_s = sensor.longest_period_s + TIME_EPS_S
        self._own: dict[str, Detection] = {}
        self._v2v: dict[str, Detection] = {}
        """The newest V2V payload (perceived object) per object."""
        self.collided_s: float | None = None
        """When a contact that began while the AV moved began (s); None before any."""
        self._touching = False

    def _remember(self, own: list[Detection] | None, messages: list[Message]) -> None:
        if own is not None:
            # A sensor update replaces the own picture: what it no longer sees is gone.
            self._own = {d.object_id: d for d in own}
        for message in messages:
            payload = message.payload
            held = self._v2v.get(payload.object_id)
            if held is None or payload.measurement_time_s >= held.measurement_time_s:
                self._v2v[payload.object_id] = payload

    def _usable(self, time_s: float) -> dict[str, _Known]:
        known: dict[str, _Known] = {}
        if self.strategy.use_v2v:
            channel = self.channel
            # usable_state, inline for the common case (no extrapolation): a crowded step holds a
            # thousand payloads over its AVs; _new_known is the NamedTuple without its keywords.
            too_old_s = channel.max_age_s + TIME_EPS_S  # usable_state's test, the same arithmetic
            for object_id, payload in self._v2v.items():
                if channel.extrapolate:
                    state = usable_state(payload, time_s, channel)
                else:
                    state = None if time_s - payload.measurement_time_s > too_old_s else payload
                if state is not None and state.on_road:  # the relevance gate, as the sender flagged it
                    known[object_id] = _new_known(_Known, (
                        INFO_V2V, object_id, state.x_m, state.y_m, state.vx_mps, state.vy_mps,
                        state.measurement_time_s,
                    ))  # fmt: skip
        for object_id, detection in self._own.items():
            # Own tracks are valid until the next sensor update replaces them; a pedestrian off the
            # road (a sidewalk, a walking area) is tracked but is no braking target.
            if time_s - detection.measurement_time_s > self._own_valid_s or not detection.on_road:
                continue
            held = known.get(object_id)
            if held is None or detection.measurement_time_s >= held.measurement_time_s:
                known[object_id] = _Known(
                    INFO_SENSOR, object_id, detection.x_m, detection.y_m, detection.vx_mps, detection.vy_mps,
                    detection.measurement_time_s,
                )  # fmt: skip
        return known

    def _unbraked_accel_mps2(self, av: VehicleState) -> float:
        """Without brake pressure: keep the current speed (eq. 17), or resume cruising if so set."""
        if self.braking.no_brake_policy == "resume" and av.speed_mps < self.cruise_speed_mps:
            return min(
                self.braking.resume_accel_mps2, (self.cruise_speed_mps - av.speed_mps) / self.step_length_s
            )
        return 0.0

    def _without_brake(self, av: VehicleState, time_s: float) -> AVDecision:
        """The decision with no information and no pressure: hold the speed (or resume cruising)."""
        dt = self.step_length_s
        speed = max(0.0, av.speed_mps + self._unbraked_accel_mps2(av) * dt)
        nan = float("nan")
        return AVDecision(
            time_s,
            NO_TTC_S,
            INFO_NONE,
            "",
            nan,
            nan,
            nan,
            False,
            0.0,
            0.0,
            (speed - av.speed_mps) / dt,
            speed,
        )

    def _turning_path(self, snapshot: WorldSnapshot, av: VehicleState) -> npt.NDArray[np.float64] | None:
        """The AV's path ahead where the snapshot has one and it is not straight, else None."""
        return turning(snapshot.paths.get(self.av_id) if snapshot.paths is not None else None, av.unit)

    def path_clear(self, snapshot: WorldSnapshot, lookahead_m: float, margin_m: float = 0.5) -> bool:
        """Whether no pedestrian the AV knows of (own sensor, or V2V under its strategy) stands in
        its path: from its rear to `lookahead_m` beyond its front bumper, within half its width plus
        `margin_m` of its centreline. An AV that has braked resumes only on a clear path; True when
        the AV is not in the snapshot.
        """
        av = snapshot.vehicle(self.av_id)
        if av is None or not (self._own or self._v2v):
            return True
        ux, uy = av.unit
        half_width = av.width_m / 2.0 + margin_m
        path = self._turning_path(snapshot, av)
        for item in self._usable(snapshot.time_s).values():
            dx, dy = item.x_m - av.x_m, item.y_m - av.y_m
            ahead = dx * ux + dy * uy
            lateral = -dx * uy + dy * ux
            if -av.length_m <= ahead <= lookahead_m and abs(lateral) <= half_width:
                return False
            if (
                path is not None
                and path_distance_m(path, (item.x_m, item.y_m), lookahead_m + av.length_m) <= half_width
            ):
                return False  # on a turn the path ahead bends away from the straight box
        return True

    @property
    def may_release(self) -> bool:
        """Whether the AV may be handed back to a driver model: not after a collision, and not while
        it touches a pedestrian (the post-contact rule).
        """
        return self.collided_s is None and not self._touching

    def decide(
        self,
        snapshot: WorldSnapshot,
        own: list[Detection] | None,
        messages: list[Message],
        touching: bool = False,
    ) -> AVDecision | None:
        """The decision for this step, or None if the AV is not in the simulation. `touching`:
        whether the AV's footprint touches a pedestrian now (collision.ContactMonitor).
        """
        av = snapshot.vehicle(self.av_id)
        if av is None:
            return None
        time_s = snapshot.time_s
        self._remember(own, messages)
        if touching and not self._touching and self.collided_s is None and av.speed_mps > MOVING_MPS:
            self.collided_s = time_s
        self._touching = touching
        post_contact = touching or self.collided_s is not None
        if not post_contact and not self._own and not self._v2v and self._actuator.idle:
            # Nothing known and the brake released: no TTC, no decision (eq. 17). The common case
            # for AVs in traffic, so it skips the general path (which gives the same decision).
            self._actuator.rest(time_s)
            return self._without_brake(av, time_s)
        known = self._usable(time_s) if self._own or self._v2v else {}
        best: _Known | None = None
        best_ttc = NO_TTC_S
        if known:
            centre, velocity = av.centre, av.velocity
            path = self._turning_path(snapshot, av)
            r_av, r_ped = self.ttc.av_radius_for(av.length_m), self.ttc.ped_radius_m
            for item in sorted(known.values(), key=lambda k: k.object_id):
                # On a turn the conflict lies along the route, not straight ahead.
                ttc = time_to_collision_ahead(
                    centre, velocity, (item.x_m, item.y_m), (item.vx_mps, item.vy_mps),
                    r_av, r_ped, self.ttc.overlap, path, av.speed_mps, self.braking.ttc_max_s + 1.0,
                )  # fmt: skip
                if best is None or ttc < best_ttc:
                    best, best_ttc = item, ttc
        commanded = self.strategy.braking_law.pressure_bar(
            best_ttc, self.braking.ttc_max_s, self.braking.p_max_bar
        )
        if post_contact:
            commanded = self.braking.p_max_bar
        decision = commanded is not None
        pressure = commanded if commanded is not None else 0.0
        applied = self._actuator.update(time_s, pressure if self.braking.enabled else 0.0)
        dt = self.step_length_s
        accel = (
            -pressure_to_decel_mps2(applied, self.braking) if applied > 0.0 else self._unbraked_accel_mps2(av)
        )
        speed = max(0.0, av.speed_mps + accel * dt)
        return AVDecision(
            time_s=time_s,
            ttc_s=best_ttc,
            info_source=best.source if best is not None else INFO_NONE,
            target_id=best.object_id if best is not None else "",
            info_x_m=best.x_m if best is not None else float("nan"),
            info_y_m=best.y_m if best is not None else float("nan"),
            info_age_s=time_s - best.measurement_time_s if best is not None else float("nan"),
            brake_decision=decision,
            pressure_bar=pressure,
            applied_pressure_bar=applied,
            cmd_accel_mps2=(speed - av.speed_mps) / dt,
            cmd_speed_mps=speed,
            post_contact=post_contact,
        )
