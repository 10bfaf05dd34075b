"""Planar geometry on oriented rectangles (vehicle and pedestrian footprints), vectorised with numpy.

Rectangles are given as arrays: centre (R, 2), unit axis along the length (R, 2), half-length (R,)
and half-width (R,). Segments are (S, 2) start and end points. Each test has a scalar, pure-Python
twin for the few-object case, where numpy's per-call overhead would dominate.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from v2v_controller.world import PedestrianState, VehicleState, heading_unit

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]

PARALLEL_EPS = 1e-12
"""A segment this close to parallel to a box side is treated as parallel (Liang-Barsky clipping)."""
_EPS = PARALLEL_EPS


def vehicle_box(vehicle: VehicleState) -> tuple[FloatArray, FloatArray, float, float]:
    """A vehicle's footprint as (centre, axis, half_length, half_width)."""
    cx, cy = vehicle.centre
    return (
        np.array([cx, cy]),
        np.array(vehicle.unit),
        vehicle.length_m / 2.0,
        vehicle.width_m / 2.0,
    )


def pedestrian_box(ped: PedestrianState) -> tuple[FloatArray, FloatArray, float, float]:
    """A pedestrian's body as (centre, axis, half_length, half_width)."""
    return (
        np.array([ped.x_m, ped.y_m]),
        np.array(heading_unit(ped.heading_deg)),
        ped.length_m / 2.0,
        ped.width_m / 2.0,
    )


def box_corners(centre: FloatArray, axis: FloatArray, half_length: float, half_width: float) -> FloatArray:
    """The 4 corners (4, 2) of one oriented rectangle, counter-clockwise from front-left."""
    normal = np.array([-axis[1], axis[0]])
    along = axis * half_length
    across = normal * half_width
    return np.array(
        [centre + along + across, centre - along + across, centre - along - across, centre + along - across]
    )


def outline_points(
    centre: FloatArray, axis: FloatArray, half_length: float, half_width: float, count: int
) -> FloatArray:
    """`count` points spread evenly along the perimeter of one rectangle (count, 2), corners first.

    With count = 8 these are the 4 corners and the 4 edge midpoints.
    """
    corners = box_corners(centre, axis, half_length, half_width)
    closed = np.vstack([corners, corners[:1]])
    edge_lengths = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    perimeter = float(edge_lengths.sum())
    cumulative = np.concatenate([[0.0], np.cumsum(edge_lengths)])
    distances = np.arange(count) * perimeter / count
    if count >= 4 and count % 4 == 0:
        # Put the corners exactly on samples: sample each edge evenly.
        per_edge = count // 4
        fractions = np.arange(per_edge) / per_edge
        points = [corners[i] + f * (closed[i + 1] - corners[i]) for i in range(4) for f in fractions]
        return np.array(points)
    index = np.searchsorted(cumulative, distances, side="right") - 1
    fraction = (distances - cumulative[index]) / edge_lengths[index]
    return np.asarray(closed[index] + fraction[:, None] * (closed[index + 1] - closed[index]), dtype=float)


def outline_points_xy(
    cx: float, cy: float, ax: float, ay: float, half_length: float, half_width: float, count: int
) -> list[tuple[float, float]]:
    """Pure-Python twin of `outline_points` for one rectangle (centre, unit axis): the same points,
    without numpy's per-call overhead (which dominates for a handful of points).
    """
    nx, ny = -ay, ax
    lx, ly = ax * half_length, ay * half_length
    wx, wy = nx * half_width, ny * half_width
    corners = [
        (cx + lx + wx, cy + ly + wy),
        (cx - lx + wx, cy - ly + wy),
        (cx - lx - wx, cy - ly - wy),
        (cx + lx - wx, cy + ly - wy),
    ]
    if count >= 4 and count % 4 == 0:
        per_edge = count // 4
        points = []
        for i in range(4):
            (x0, y0), (x1, y1) = corners[i], corners[(i + 1) % 4]
            for k in range(per_edge):
                f = k / per_edge
                points.append((x0 + f * (x1 - x0), y0 + f * (y1 - y0)))
        return points
    return [(float(x), float(y)) for x, y in outline_points(
        np.array([cx, cy]), np.array([ax, ay]), half_length, half_width, count
    )]  # fmt: skip


def segment_hits_box(
    sx: float,
    sy: float,
    ex: float,
    ey: float,
    cx: float,
    cy: float,
    ax: float,
    ay: float,
    half_length: float,
    half_width: float,
) -> bool:
    """Whether the segment (sx, sy)-(ex, ey) crosses or touches one rectangle (Liang-Barsky
    clipping, `segment_box_span`; the compiled twin is in kernels.visible_counts).
    """
    return segment_box_span(sx, sy, ex, ey, cx, cy, ax, ay, half_length, half_width) is not None


def sight_line_blocked(
    span: tuple[float, float], from_height_m: float, to_height_m: float, box_height_m: float
) -> bool:
    """Whether a box of `box_height_m` (standing on the ground) blocks a sight line that rises or
    falls linearly from `from_height_m` to `to_height_m` and crosses the box's footprint over the
    segment parameters `span` (t_low, t_high): it does if the line is at or below the box's top
    anywhere over the footprint, i.e. at either end of the span.
    """
    t_low, t_high = span
    rise = to_height_m - from_height_m
    return min(from_height_m + t_low * rise, from_height_m + t_high * rise) <= box_height_m


def segment_box_span(
    sx: float,
    sy: float,
    ex: float,
    ey: float,
    cx: float,
    cy: float,
    ax: float,
    ay: float,
    half_length: float,
    half_width: float,
) -> tuple[float, float] | None:
    """Where the segment crosses the rectangle, as the parameters (t_low, t_high) in [0, 1] of its
    entry and exit (Liang-Barsky), or None if it misses it.
    """
    rx, ry = sx - cx, sy - cy
    dx, dy = ex - sx, ey - sy
    t_low, t_high = 0.0, 1.0
    for p, d, half in (
        (rx * ax + ry * ay, dx * ax + dy * ay, half_length),
        (-rx * ay + ry * ax, -dx * ay + dy * ax, half_width),
    ):
        if abs(d) < _EPS:
            if abs(p) > half:
                return None
            continue
        t1 = (-half - p) / d
        t2 = (half - p) / d
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > t_low:
            t_low = t1
        if t2 < t_high:
            t_high = t2
        if t_low > t_high:
            return None
    return t_low, t_high


def _project(corners: FloatArray, axis: FloatArray) -> tuple[float, float]:
    values = corners @ axis
    return float(values.min()), float(values.max())


def boxes_overlap(corners_a: FloatArray, corners_b: FloatArray) -> bool:
    """Separating-axis test for two convex quadrilaterals (4, 2): True if they touch or overlap."""
    for corners in (corners_a, corners_b):
        for i in range(4):
            edge = corners[(i + 1) % 4] - corners[i]
            axis = np.array([-edge[1], edge[0]])
            lo_a, hi_a = _project(corners_a, axis)
            lo_b, hi_b = _project(corners_b, axis)
            if hi_a < lo_b or hi_b < lo_a:
                return False
    return True


def _point_segment_distance(point: FloatArray, a: FloatArray, b: FloatArray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom <= _EPS else float(np.clip((point - a) @ ab / denom, 0.0, 1.0))
    return float(np.linalg.norm(point - (a + t * ab)))


def box_clearance(corners_a: FloatArray, corners_b: FloatArray) -> float:
    """Shortest distance between two convex quadrilaterals (m); 0 when they touch or overlap."""
    if boxes_overlap(corners_a, corners_b):
        return 0.0
    best = np.inf
    for points, edges in ((corners_a, corners_b), (corners_b, corners_a)):
        for point in points:
            for i in range(4):
                best = min(best, _point_segment_distance(point, edges[i], edges[(i + 1) % 4]))
    return float(best)
