"""The project's own vehicle-pedestrian contact check, on footprints (independent of SUMO's)."""

from __future__ import annotations

import numpy as np

from v2v_controller.geometry import FloatArray, box_clearance, box_corners, pedestrian_box, vehicle_box
from v2v_controller.world import PedestrianState, VehicleState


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
