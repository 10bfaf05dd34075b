"""The project's own vehicle-pedestrian contact check, on footprints (independent of SUMO's)."""

from __future__ import annotations

from v2v_controller.geometry import box_clearance, box_corners, pedestrian_box, vehicle_box
from v2v_controller.world import PedestrianState, VehicleState


def footprint_clearance_m(vehicle: VehicleState, ped: PedestrianState) -> float:
    """Shortest distance (m) between the vehicle's footprint and the pedestrian's body; 0 on contact."""
    return box_clearance(box_corners(*vehicle_box(vehicle)), box_corners(*pedestrian_box(ped)))


def in_contact(vehicle: VehicleState, ped: PedestrianState) -> bool:
    """Whether the footprints touch or overlap."""
    return footprint_clearance_m(vehicle, ped) == 0.0
