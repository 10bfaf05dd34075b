"""The project's own vehicle-pedestrian contact check, on footprints (independent of SUMO's).

A vehicle's footprint is the rectangle of its length and width behind its front bumper, along its
heading; a pedestrian's is its body's rectangle (length along its heading, width across) around its
centre. Two footprints that touch or overlap are in contact. `ContactMonitor` applies the test to
every vehicle and every pedestrian of each step's snapshot and reports the contacts that begin: the
collisions of record of every scenario (SUMO's own report is kept beside them as a cross-check).
"""

from __future__ import annotations

import math
from collections.abc import Sized
from typing import NamedTuple

import numpy as np

from v2v_controller.geometry import FloatArray, box_clearance, box_corners, pedestrian_box, vehicle_box
from v2v_controller.world import (
    PedestrianState,
    VehicleColumns,
    VehicleState,
    WorldSnapshot,
    heading_unit,
    vehicle_columns,
)

MOVING_MPS = 0.1
"""A vehicle slower than this (m/s) is at rest: a contact that begins then is the pedestrian's
walking into it (a standstill contact), not a collision."""

# Above this many vehicle-pedestrian pairs in a step, one numpy pass is cheaper than Python.
_BULK_PAIRS = 64


def footprint_clearance_m(vehicle: VehicleState, ped: PedestrianState) -> float:
    """Shortest distance (m) between the vehicle's footprint and the pedestrian's body; 0 on contact."""
    return box_clearance(box_corners(*vehicle_box(vehicle)), box_corners(*pedestrian_box(ped)))


def _corners_many(
    cx: FloatArray, cy: FloatArray, heading_deg: FloatArray, half_length: FloatArray, half_width: FloatArray
) -> FloatArray:
    """Corners (N, 4, 2) of N rectangles, in `box_corners`' order."""
    rad = np.radians(heading_deg)
    ax, ay = np.sin(rad), np.cos(rad)
    lx, ly, wx, wy = ax * half_length, ay * half_length, -ay * half_width, ax * half_width
    xs = np.stack([cx + lx + wx, cx - lx + wx, cx - lx - wx, cx + lx - wx], axis=1)
    ys = np.stack([cy + ly + wy, cy - ly + wy, cy - ly - wy, cy + ly - wy], axis=1)
    return np.stack([xs, ys], axis=2)


def footprint_clearance_many_m(
    vehicle_front_xy: tuple[FloatArray, FloatArray],
    vehicle_heading_deg: FloatArray,
    vehicle_size_m: tuple[float, float],
    ped_xy: tuple[FloatArray, FloatArray],
    ped_heading_deg: FloatArray,
    ped_size_m: tuple[float, float],
) -> FloatArray:
    """`footprint_clearance_m` for N vehicle-pedestrian pairs at once (m; 0 on contact; NaN where
    the pedestrian's position is NaN). Vehicle positions are front bumpers, as in VehicleState.
    """
    length, width = vehicle_size_m
    rad = np.radians(vehicle_heading_deg)
    vx = vehicle_front_xy[0] - np.sin(rad) * length / 2.0
    vy = vehicle_front_xy[1] - np.cos(rad) * length / 2.0
    count = len(vx)
    a = _corners_many(vx, vy, vehicle_heading_deg, np.full(count, length / 2.0), np.full(count, width / 2.0))
    b = _corners_many(
        ped_xy[0],
        ped_xy[1],
        ped_heading_deg,
        np.full(count, ped_size_m[0] / 2.0),
        np.full(count, ped_size_m[1] / 2.0),
    )
    # Separating axes: the edge normals of both rectangles.
    separated = np.zeros(count, dtype=bool)
    for corners in (a, b):
        edges = np.roll(corners, -1, axis=1) - corners  # (N, 4, 2)
        normals = np.stack([-edges[..., 1], edges[..., 0]], axis=2)  # (N, 4, 2)
        proj_a = np.einsum("nkd,nad->nka", normals, a)  # (N, 4 axes, 4 corners)
        proj_b = np.einsum("nkd,nad->nka", normals, b)
        gap = (proj_a.max(axis=2) < proj_b.min(axis=2)) | (proj_b.max(axis=2) < proj_a.min(axis=2))
        separated |= gap.any(axis=1)
    best = np.full(count, np.inf)
    for points, polygon in ((a, b), (b, a)):
        starts = polygon  # (N, 4, 2)
        seg = np.roll(polygon, -1, axis=1) - polygon
        rel = points[:, :, None, :] - starts[:, None, :, :]  # (N, 4 points, 4 edges, 2)
        denom = np.einsum("ned,ned->ne", seg, seg)[:, None, :]
        t = np.clip(np.einsum("nped,ned->npe", rel, seg) / np.where(denom <= 1e-24, 1.0, denom), 0.0, 1.0)
        t = np.where(denom <= 1e-24, 0.0, t)
        diff = rel - t[..., None] * seg[:, None, :, :]
        best = np.minimum(best, np.sqrt(np.einsum("nped,nped->npe", diff, diff)).min(axis=(1, 2)))
    result = np.where(separated, best, 0.0)
    return np.where(np.isnan(ped_xy[0]), np.nan, result)


class Contact(NamedTuple):
    """A vehicle-pedestrian contact that began at `time_s` (s): the vehicle's speed then (m/s; NaN
    where the snapshot did not read it) decides whether it was a collision (moving) or not.
    """

    time_s: float
    vehicle_id: str
    ped_id: str
    speed_mps: float

    @property
    def moving(self) -> bool:
        """Whether the vehicle moved when the contact began (NaN speed: unknown, reported False)."""
        return self.speed_mps > MOVING_MPS


def _rectangles_touch(
    a: tuple[float, float, float, float, float, float], b: tuple[float, float, float, float, float, float]
) -> bool:
    """Separating-axis test of two rectangles (centre x, y, unit axis x, y, half-length, half-width):
    True if they touch or overlap. Pure Python: the few-pairs twin of `_touching_pairs_bulk`.
    """
    dx, dy = b[0] - a[0], b[1] - a[1]
    for ux, uy in ((a[2], a[3]), (-a[3], a[2]), (b[2], b[3]), (-b[3], b[2])):
        reach = (
            a[4] * abs(a[2] * ux + a[3] * uy)
            + a[5] * abs(-a[3] * ux + a[2] * uy)
            + b[4] * abs(b[2] * ux + b[3] * uy)
            + b[5] * abs(-b[3] * ux + b[2] * uy)
        )
        if abs(dx * ux + dy * uy) > reach:
            return False
    return True


def _vehicle_rect(v: VehicleState) -> tuple[float, float, float, float, float, float]:
    ux, uy = heading_unit(v.heading_deg)
    half = v.length_m / 2.0
    return v.x_m - ux * half, v.y_m - uy * half, ux, uy, half, v.width_m / 2.0


def _ped_rect(p: PedestrianState) -> tuple[float, float, float, float, float, float]:
    ux, uy = heading_unit(p.heading_deg)
    return p.x_m, p.y_m, ux, uy, p.length_m / 2.0, p.width_m / 2.0


def _as_arrays(rects: list[tuple[float, float, float, float, float, float]]) -> FloatArray:
    return np.array(rects, dtype=float).reshape(-1, 6)


def _touching_pairs_bulk(a: FloatArray, b: FloatArray) -> list[tuple[int, int]]:
    """`_rectangles_touch` for every (vehicle, pedestrian) pair at once: the indices that touch.
    `a`, `b`: the vehicles' and pedestrians' rectangles as (N, 6) arrays (as _vehicle_rect)."""
    reach_a = np.sqrt(a[:, 4] ** 2 + a[:, 5] ** 2)
    reach_b = np.sqrt(b[:, 4] ** 2 + b[:, 5] ** 2)
    dx = b[None, :, 0] - a[:, None, 0]
    dy = b[None, :, 1] - a[:, None, 1]
    # Circles around both bodies: only pairs whose circles meet can touch.
    vi, pi = np.nonzero(dx * dx + dy * dy <= (reach_a[:, None] + reach_b[None, :] + 1e-9) ** 2)
    if vi.size == 0:
        return []
    ra, rb = a[vi], b[pi]
    ddx, ddy = dx[vi, pi], dy[vi, pi]
    touch = np.ones(vi.size, dtype=bool)
    for ux, uy in ((ra[:, 2], ra[:, 3]), (-ra[:, 3], ra[:, 2]), (rb[:, 2], rb[:, 3]), (-rb[:, 3], rb[:, 2])):
        reach = (
            ra[:, 4] * np.abs(ra[:, 2] * ux + ra[:, 3] * uy)
            + ra[:, 5] * np.abs(-ra[:, 3] * ux + ra[:, 2] * uy)
            + rb[:, 4] * np.abs(rb[:, 2] * ux + rb[:, 3] * uy)
            + rb[:, 5] * np.abs(-rb[:, 3] * ux + rb[:, 2] * uy)
        )
        touch &= np.abs(ddx * ux + ddy * uy) <= reach
    return list(zip(vi[touch].tolist(), pi[touch].tolist(), strict=True))


def _in_bulk(vehicles: Sized, pedestrians: Sized) -> bool:
    """Whether touching_pairs tests these in numpy (then from the vehicles' columns)."""
    return len(vehicles) * len(pedestrians) > _BULK_PAIRS


def touching_pairs(
    vehicles: tuple[VehicleState, ...] | list[VehicleState],
    pedestrians: tuple[PedestrianState, ...] | list[PedestrianState],
    columns: VehicleColumns | None = None,
) -> list[tuple[int, int]]:
    """(vehicle index, pedestrian index) of every vehicle and pedestrian whose footprints touch or
    overlap, ordered by vehicle then pedestrian. `columns`: the vehicles' arrays if the caller has
    them (WorldSnapshot.columns; built from the objects otherwise; the rectangles equal
    _vehicle_rect's bit for bit).
    """
    if not vehicles or not pedestrians:
        return []
    peds = [_ped_rect(p) for p in pedestrians]
    if _in_bulk(vehicles, pedestrians):
        bodies = columns if columns is not None else vehicle_columns(tuple(vehicles))
        rects = np.column_stack([bodies.centre, bodies.unit, bodies.length / 2.0, bodies.width / 2.0])
        return sorted(_touching_pairs_bulk(rects, _as_arrays(peds)))
    found = []
    for i, vehicle in enumerate(vehicles):
        rect = _vehicle_rect(vehicle)
        reach = math.sqrt(rect[4] * rect[4] + rect[5] * rect[5])
        for j, ped in enumerate(peds):
            dx, dy = ped[0] - rect[0], ped[1] - rect[1]
            limit = reach + math.sqrt(ped[4] * ped[4] + ped[5] * ped[5]) + 1e-9
            if dx * dx + dy * dy <= limit * limit and _rectangles_touch(rect, ped):
                found.append((i, j))
    return found


class ContactMonitor:
    """Footprint contacts over a run: each step, which vehicle-pedestrian pairs touch, and which of
    those contacts begin now (a pair that separates and touches again begins again).
    """

    def __init__(self) -> None:
        self.touching: frozenset[tuple[str, str]] = frozenset()
        """(vehicle id, pedestrian id) of the pairs in contact at the last update."""

    def update(self, snapshot: WorldSnapshot) -> list[Contact]:
        """The contacts that begin at `snapshot.time_s`, ordered by vehicle id, then pedestrian id."""
        vehicles, peds = snapshot.vehicles, snapshot.pedestrians
        # The snapshot's columns, built once a step and shared with sensing, where numpy tests.
        pairs = touching_pairs(vehicles, peds, snapshot.columns if _in_bulk(vehicles, peds) else None)
        if not pairs and not self.touching:
            return []
        now = {(vehicles[i].vehicle_id, peds[j].ped_id): vehicles[i].speed_mps for i, j in pairs}
        begun = sorted(key for key in now if key not in self.touching)
        self.touching = frozenset(now)
        return [Contact(snapshot.time_s, vid, pid, now[(vid, pid)]) for vid, pid in begun]
