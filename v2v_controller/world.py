"""Immutable snapshots of the world, as the controller sees it at one instant.

Conventions (SUMO's): x east, y north, metres. A vehicle's position is the centre of its FRONT
bumper; its body extends `length_m` backwards along its heading. Headings are degrees clockwise from
north (eastbound = 90). A pedestrian's position is the centre of its body.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from itertools import chain
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from v2v_controller.walls import NO_WALLS, Walls

TIME_EPS_S = 1e-9
"""Tolerance (s) for comparing simulation times, which are sums of 0.02 s steps."""


@lru_cache(maxsize=4096)
def heading_unit(heading_deg: float) -> tuple[float, float]:
    """Unit vector (east, north) of a SUMO heading in degrees clockwise from north."""
    rad = math.radians(heading_deg)
    return math.sin(rad), math.cos(rad)


class VehicleState(NamedTuple):
    """A vehicle at one instant: front-bumper centre (m), heading (deg), speed (m/s), size (m).

    A NamedTuple (immutable, typed) rather than a frozen dataclass: a crowded step builds hundreds,
    and a tuple is built five times faster. `speed_mps` and `accel_mps2` are NaN where they were not
    read (vehicles read only as sensors and occluders, see SumoSession.watch_near_pedestrians);
    `height_m` is NaN where unknown (the 2-D occlusion model then takes the vehicle as tall enough
    to block any sight line).
    """

    vehicle_id: str
    x_m: float
    y_m: float
    heading_deg: float
    speed_mps: float
    accel_mps2: float
    length_m: float
    width_m: float
    height_m: float = math.nan

    @property
    def unit(self) -> tuple[float, float]:
        """Heading unit vector."""
        return heading_unit(self.heading_deg)

    @property
    def centre(self) -> tuple[float, float]:
        """Centre of the body: half a length behind the front bumper (m)."""
        ux, uy = self.unit
        return self.x_m - ux * self.length_m / 2.0, self.y_m - uy * self.length_m / 2.0

    @property
    def velocity(self) -> tuple[float, float]:
        """Velocity vector (m/s), along the heading."""
        ux, uy = self.unit
        return ux * self.speed_mps, uy * self.speed_mps


class PedestrianState(NamedTuple):
    """A pedestrian at one instant: body centre (m), velocity (m/s), heading (deg), body size (m).

    `length_m` is the body's extent along the heading and `width_m` across it (SUMO's person
    defaults are 0.215 m and 0.478 m); `height_m` its standing height (NaN where unknown).
    `on_road`: whether it is where a vehicle may meet it (a crossing or a vehicle lane) rather than
    on a sidewalk or walking area; only a pedestrian on the road is a braking target (the hazard
    relevance gate; on the generated roads every pedestrian is on a crossing).
    """

    ped_id: str
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    heading_deg: float
    length_m: float
    width_m: float
    height_m: float = math.nan
    on_road: bool = True


class VehicleColumns(NamedTuple):
    """A snapshot's vehicles as arrays (row i = vehicles[i]), in metres: heading unit, front bumper
    and footprint centre (V, 2); length, width and height (V,); the heading in degrees (V,). Built
    once per snapshot and shared by what works on all vehicles at once (sensing, footprint
    contacts), with the same arithmetic as VehicleState.unit and .centre, so every value equals the
    object's bit for bit."""

    unit: npt.NDArray[np.float64]
    front: npt.NDArray[np.float64]
    centre: npt.NDArray[np.float64]
    length: npt.NDArray[np.float64]
    width: npt.NDArray[np.float64]
    height: npt.NDArray[np.float64]
    heading_deg: npt.NDArray[np.float64]


def vehicle_columns(vehicles: tuple[VehicleState, ...]) -> VehicleColumns:
    """The vehicles as VehicleColumns."""
    count = len(vehicles)
    if count == 0:
        empty = np.zeros(0)
        return VehicleColumns(
            np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)), empty, empty, empty, empty
        )
    _, xs, ys, headings, _, _, lengths, widths, heights = zip(*vehicles, strict=True)
    unit = np.fromiter(chain.from_iterable(map(heading_unit, headings)), float, 2 * count).reshape(-1, 2)
    front = np.column_stack([xs, ys])
    length = np.array(lengths, dtype=float)
    centre = front - unit * (length / 2.0)[:, None]
    width, height = np.array(widths, dtype=float), np.array(heights, dtype=float)
    return VehicleColumns(unit, front, centre, length, width, height, np.array(headings, dtype=float))


@dataclass(frozen=True)
class WorldSnapshot:
    """Everything the controller may look at for one step, at simulation time `time_s`.

    `fleet`: every vehicle in the network, read only where a channel model asks for it (the its_g5
    model's radio layer, every 100 ms; v2v_controller.its_g5_channel); None where the snapshot's
    `vehicles` are all there is or nothing asked.

    `paths`: where an AV is about to drive, {AV id: (N, 2) points from its sphere's centre along its
    route's lanes}, where a scenario knows its lanes (scenarios.sumocfg); the AV's TTC follows the
    path where it is not straight (v2v_controller.ttc.time_to_collision_on_path). None on the
    generated straight roads, where the sphere TTC is the TTC.

    `walls`: the scene's static occluders (buildings; v2v_controller.walls), the same object every
    step; none on the generated roads.
    """

    time_s: float
    vehicles: tuple[VehicleState, ...]
    pedestrians: tuple[PedestrianState, ...]
    fleet: tuple[VehicleState, ...] | None = None
    paths: Mapping[str, npt.NDArray[np.float64]] | None = None
    walls: Walls = NO_WALLS
    _vehicle_index: dict[str, VehicleState] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_vehicle_index", {v.vehicle_id: v for v in self.vehicles})

    @cached_property
    def columns(self) -> VehicleColumns:
        """The vehicles as arrays (VehicleColumns), built on first use."""
        return vehicle_columns(self.vehicles)

    def vehicle(self, vehicle_id: str) -> VehicleState | None:
        """The vehicle with this id, or None if it is not (or no longer) in the simulation."""
        return self._vehicle_index.get(vehicle_id)
