"""A human driver yielding to a pedestrian it sees: the transmitter of the paper's walking scene.

SUMO's junction model reacts to a person only once it is on the crossing, too late for a car at
speed; the paper's transmitter "slows down for the pedestrian". This driver uses its own sensor:
once it detects a pedestrian ahead that has not yet crossed its lane, it brakes at the latest
moment a comfortable deceleration still stops it at `stop_x_m` (a constant deceleration, recomputed
each step as v^2 / 2d so that discretisation does not carry it past), and it stays at rest. Before
that moment, or without a detection, it keeps its speed.

The comfortable deceleration's default, 3.4 m/s^2 (11.2 ft/s^2), is AASHTO's deceleration rate for
stopping sight distance ("A Policy on Geometric Design of Highways and Streets", 2018, 3.2.2): most
drivers brake at or above it. `max_decel_mps2` caps what it may use if it starts late (then the
scene is wrong, and a test says so: it never needs more than the comfortable rate).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from v2v_controller.sensor import Detection
from v2v_controller.world import VehicleState

COMFORTABLE_DECEL_MPS2 = 3.4
"""AASHTO's deceleration rate for stopping sight distance (see the module)."""


@dataclass
class YieldingDriver:
    """The speed a yielding driver commands each step (m/s), or None to keep its current one.

    `stop_x_m`: where its front bumper comes to rest (x grows along its direction of travel);
    `lane_far_y_m`: its lane's far edge, beyond which a pedestrian has crossed its path (y grows
    in the pedestrian's direction of walking).
    """

    vehicle_id: str
    stop_x_m: float
    lane_far_y_m: float
    comfortable_decel_mps2: float = COMFORTABLE_DECEL_MPS2
    max_decel_mps2: float = 9.0
    braking_since_s: float | None = field(default=None, init=False)
    """When it began to brake (s); None before."""
    largest_decel_mps2: float = field(default=0.0, init=False)
    """The largest deceleration it has commanded."""

    def _yields_to(self, vehicle: VehicleState, detections: list[Detection]) -> bool:
        return any(d.x_m > vehicle.x_m and d.y_m < self.lane_far_y_m for d in detections)

    def speed_mps(
        self, vehicle: VehicleState, detections: list[Detection] | None, time_s: float, step_s: float
    ) -> float | None:
        """Its command for the next step: None while it has no reason to yield (it keeps its speed)."""
        v = vehicle.speed_mps
        if self.braking_since_s is None:
            if not detections or not self._yields_to(vehicle, detections):
                return None
            distance_m = self.stop_x_m - vehicle.x_m
            if distance_m > 0.0 and v * v / (2.0 * distance_m) < self.comfortable_decel_mps2:
                return None  # not yet: a comfortable stop is still possible later
            self.braking_since_s = time_s
        distance_m = self.stop_x_m - vehicle.x_m
        if distance_m <= 1e-6 or v <= 1e-6:
            return 0.0
        decel = min(v * v / (2.0 * distance_m), self.max_decel_mps2)
        self.largest_decel_mps2 = max(self.largest_decel_mps2, decel)
        return max(0.0, v - decel * step_s)
