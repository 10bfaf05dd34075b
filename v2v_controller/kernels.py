"""Compiled kernels: the sight-line test of many (sensor, pedestrian) pairs in one loop nest.

Why compiled: a sweep run's time goes mostly to sensing, and there to numpy's per-call overhead on
small arrays (a density run calls the batched sight-line test ~5,700 times with a few dozen lines
each, ~250 us a call of which little is arithmetic). The same test as loops, compiled by numba, costs
~25 us a call (docs/performance.md). numba was chosen because it is a well-maintained package with
binary wheels for Linux, macOS (arm64) and Windows, needs no compiler at install, and compiles plain
Python on numpy arrays: the kernel below is ordinary, typed Python that also runs uncompiled.

Bit for bit: the kernel computes every quantity with the same floating-point operations, in the
same order, as its pure-Python twin `sensor.visible_mask` (sqrt of a sum of squares, the same
Liang-Barsky clipping as `geometry.segment_box_span`, the same occluder cull), and numba is used
without fastmath, so no operation is reordered or fused (tests hold the two equal on random scenes).

Compile time: compiling takes ~1.2 s once; `cache=True` keeps the machine code on disk (next to
this file in `__pycache__`, or numba's user-wide cache if that is not writable; NUMBA_CACHE_DIR
overrides), so later processes load it in ~0.2 s and a sweep's workers do not compile per run.
Nothing is compiled at import: the first call compiles (or loads) it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

NEAR_MARGIN_M = 1e-6
"""Slack on the per-pedestrian occluder pre-cull, which only has to keep a superset."""


def visible_counts(
    origin: FloatArray,
    view: FloatArray,
    centre: FloatArray,
    unit: FloatArray,
    length: FloatArray,
    width: FloatArray,
    reach: FloatArray,
    height: FloatArray,
    outline: FloatArray,
    ped_centre: FloatArray,
    ped_reach: FloatArray,
    ped_height: FloatArray,
    origin_rows: IntArray,
    observer_rows: IntArray,
    ped_rows: IntArray,
    range_m: FloatArray,
    cos_bound: FloatArray,
    mount_h_m: float,
    height_aware: bool,
    parallel_eps: float,
    wall_edges: FloatArray,
    wall_origin: FloatArray,
    wall_cell_m: float,
    wall_nx: int,
    wall_ny: int,
    wall_start: IntArray,
    wall_index: IntArray,
) -> IntArray:
    """For each pair i, how many of pedestrian ped_rows[i]'s outline points the sensor unit at
    origin_rows[i] on vehicle observer_rows[i] sees (`sensor.visible_mask`'s test, counted).

    Sensor units (S rows): origin and view axis (S, 2); a vehicle's units may all be here, so that
    one call tests every unit of every vehicle. Vehicles (V rows, as `sensing.FleetArrays`):
    footprint centre and unit heading (V, 2), length, width, half-diagonal and height (V,), in
    metres. Pedestrians (P rows): outline points (P, K, 2), centre (P, 2), enclosing radius and
    height (P,). Per pair, the unit's range (m) and its cosine bound (sensor.cos_half_fov).
    `mount_h_m` (every unit's: the occlusion model is the vehicle's) is used only if
    `height_aware`. `parallel_eps`: geometry.PARALLEL_EPS, passed in rather than read as a global
    (numba freezes a global into the cached machine code, and the cache only notices edits to this
    file).
    Every vehicle but the observer may occlude, and so does every wall (v2v_controller.walls.Walls:
    its edges, grid origin, cell side, cell counts and cell lists; no wall, E = 0, tests none).
    """
    pairs = observer_rows.shape[0]
    count = outline.shape[1]
    longest_m = 0.0
    for i in range(pairs):
        longest_m = max(longest_m, range_m[i])
    vehicles = centre.shape[0]
    peds = ped_centre.shape[0]
    # Per pedestrian, the vehicles that could come near any sight line to it from a sensor that
    # has a point of it in view (a superset of the exact cull below, so it changes no result: with
    # units of several ranges, the longest range keeps a superset for each).
    near = np.zeros((peds, vehicles), dtype=np.int64)
    near_count = np.zeros(peds, dtype=np.int64)
    wanted = np.zeros(peds, dtype=np.bool_)
    for i in range(pairs):
        wanted[ped_rows[i]] = True
    for p in range(peds):
        if not wanted[p]:
            continue
        px = ped_centre[p, 0]
        py = ped_centre[p, 1]
        n = 0
        for j in range(vehicles):
            ex = centre[j, 0] - px
            ey = centre[j, 1] - py
            if math.sqrt(ex * ex + ey * ey) <= longest_m + reach[j] + 2.0 * ped_reach[p] + NEAR_MARGIN_M:
                near[p, n] = j
                n += 1
        near_count[p] = n
    seen = np.zeros(pairs, dtype=np.int64)
    in_view = np.zeros(count, dtype=np.bool_)
    walls = wall_edges.shape[0]
    stamp = np.full(walls, -1, dtype=np.int64)
    near_walls = np.zeros(walls, dtype=np.int64)
    for i in range(pairs):
        o = observer_rows[i]
        p = ped_rows[i]
        src = origin_rows[i]
        sx = origin[src, 0]
        sy = origin[src, 1]
        hx = view[src, 0]
        hy = view[src, 1]
        reach_m = range_m[i]
        bound = cos_bound[i]
        any_in_view = False
        for k in range(count):
            dx = outline[p, k, 0] - sx
            dy = outline[p, k, 1] - sy
            distance = math.sqrt(dx * dx + dy * dy)
            in_view[k] = distance <= reach_m and (dx * hx + dy * hy) / max(distance, 1e-9) >= bound
            any_in_view = any_in_view or in_view[k]
        if any_in_view:
            # The exact occluder cull: an occluder whose circle stays farther than the pedestrian's
            # circle from the sight line to the pedestrian's centre cannot block any line to its body.
            lx = ped_centre[p, 0] - sx
            ly = ped_centre[p, 1] - sy
            denom = lx * lx + ly * ly
            rise = ped_height[p] - mount_h_m
            for m in range(near_count[p]):
                j = near[p, m]
                if j == o:
                    continue
                cx = centre[j, 0]
                cy = centre[j, 1]
                t = 0.0 if denom <= 1e-18 else min(1.0, max(0.0, ((cx - sx) * lx + (cy - sy) * ly) / denom))
                gx = cx - sx - t * lx
                gy = cy - sy - t * ly
                if not math.sqrt(gx * gx + gy * gy) <= reach[j] + ped_reach[p]:
                    continue
                ax = unit[j, 0]
                ay = unit[j, 1]
                half_l = length[j] / 2.0
                half_w = width[j] / 2.0
                rx = sx - cx
                ry = sy - cy
                p_u = rx * ax + ry * ay
                p_v = -rx * ay + ry * ax
                for k in range(count):
                    if not in_view[k]:
                        continue
                    dx = outline[p, k, 0] - sx
                    dy = outline[p, k, 1] - sy
                    d_u = dx * ax + dy * ay
                    d_v = -dx * ay + dy * ax
                    # Liang-Barsky clipping against the box's two slabs (geometry.segment_box_span).
                    t_low = 0.0
                    t_high = 1.0
                    crosses = True
                    for slab in range(2):
                        q = p_u if slab == 0 else p_v
                        d = d_u if slab == 0 else d_v
                        half = half_l if slab == 0 else half_w
                        if abs(d) < parallel_eps:
                            if abs(q) > half:
                                crosses = False
                            continue
                        t1 = (-half - q) / d
                        t2 = (half - q) / d
                        if t1 > t2:
                            t1, t2 = t2, t1
                        if t1 > t_low:
                            t_low = t1
                        if t2 < t_high:
                            t_high = t2
                    if not crosses or t_low > t_high:
                        continue
                    # Height-aware: blocked only where the line is at or below the box's top
                    # (geometry.sight_line_blocked); unknown heights block as in the 2-D model.
                    box_h = height[j]
                    if (
                        height_aware
                        and not (math.isnan(box_h) or math.isnan(rise))
                        and not min(mount_h_m + t_low * rise, mount_h_m + t_high * rise) <= box_h
                    ):
                        continue
                    in_view[k] = False
        if any_in_view and walls > 0:
            # The walls filed under the cells of the box around the sensor and the pedestrian's
            # circle (every sight line to its body lies in it), each once (stamped with the pair).
            x_lo = min(sx, ped_centre[p, 0] - ped_reach[p]) - NEAR_MARGIN_M
            x_hi = max(sx, ped_centre[p, 0] + ped_reach[p]) + NEAR_MARGIN_M
            y_lo = min(sy, ped_centre[p, 1] - ped_reach[p]) - NEAR_MARGIN_M
            y_hi = max(sy, ped_centre[p, 1] + ped_reach[p]) + NEAR_MARGIN_M
            i_lo = min(max(math.floor((x_lo - wall_origin[0]) / wall_cell_m), 0), wall_nx - 1)
            i_hi = min(max(math.floor((x_hi - wall_origin[0]) / wall_cell_m), 0), wall_nx - 1)
            j_lo = min(max(math.floor((y_lo - wall_origin[1]) / wall_cell_m), 0), wall_ny - 1)
            j_hi = min(max(math.floor((y_hi - wall_origin[1]) / wall_cell_m), 0), wall_ny - 1)
            found = 0
            for j in range(j_lo, j_hi + 1):
                for c in range(j * wall_nx + i_lo, j * wall_nx + i_hi + 1):
                    for m in range(wall_start[c], wall_start[c + 1]):
                        e = wall_index[m]
                        if stamp[e] != i:
                            stamp[e] = i
                            near_walls[found] = e
                            found += 1
            for k in range(count):
                if not in_view[k]:
                    continue
                px = outline[p, k, 0]
                py = outline[p, k, 1]
                for m in range(found):
                    e = near_walls[m]
                    # walls.segments_cross, operation for operation
                    rx = px - sx
                    ry = py - sy
                    qx = wall_edges[e, 2] - wall_edges[e, 0]
                    qy = wall_edges[e, 3] - wall_edges[e, 1]
                    d = rx * qy - ry * qx
                    if d == 0.0:
                        continue
                    wx = wall_edges[e, 0] - sx
                    wy = wall_edges[e, 1] - sy
                    t = (wx * qy - wy * qx) / d
                    u = (wx * ry - wy * rx) / d
                    if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                        in_view[k] = False
                        break
        n = 0
        for k in range(count):
            if in_view[k]:
                n += 1
        seen[i] = n
    return seen


@functools.cache
def compiled_visible_counts() -> Callable[..., IntArray]:
    """`visible_counts` compiled by numba (compiled or loaded from the disk cache on first use)."""
    import numba  # here, not at import: importing numba costs ~0.3 s

    try:
        compiled: Callable[..., IntArray] = numba.njit(cache=True, nogil=True)(visible_counts)
    except RuntimeError:
        # numba found nowhere to keep the cache ("no locator available": a read-only install
        # without a writable home or NUMBA_CACHE_DIR): compile in each process instead (~1.2 s).
        compiled = numba.njit(nogil=True)(visible_counts)
    return compiled
