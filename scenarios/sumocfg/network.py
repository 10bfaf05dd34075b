"""Where a pedestrian is, by the lane it walks on: what the hazard relevance gate and the contact
report's location classes read from the scenario's network (sumolib)."""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import numpy as np

LOCATIONS: tuple[str, ...] = ("crossing", "lane", "walkingarea", "sidewalk", "other")
"""A pedestrian's location class: on a crossing, on a vehicle lane (including a junction's
internal lanes), on a walking area, on a sidewalk (a lane only pedestrians may use), elsewhere."""

ON_ROAD: frozenset[str] = frozenset({"crossing", "lane"})
"""The classes where a vehicle may meet a pedestrian: a braking target only there."""


@functools.cache
def lane_locations(net_file: Path) -> dict[str, str]:
    """Every lane of the network with its location class (read once per network and process)."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True, withPedestrianConnections=True)
    kinds: dict[str, str] = {}
    for edge in net.getEdges(withInternal=True):
        function = edge.getFunction()
        for lane in edge.getLanes():
            if function in ("crossing", "walkingarea"):
                kinds[lane.getID()] = function
            elif lane.getPermissions() == {"pedestrian"}:
                kinds[lane.getID()] = "sidewalk"
            else:
                kinds[lane.getID()] = "lane"
    return kinds


def location_of(kinds: dict[str, str], lane_id: str) -> str:
    """The location class of a lane ("other" for none, e.g. between lanes)."""
    return kinds.get(lane_id, "other")


CELL_M = 10.0
"""The side of the grid cells that index the road's segments (m)."""


class RoadShapes:
    """The road's lanes (crossings and vehicle lanes) as segments with their half widths, indexed by
    a grid of CELL_M cells, to tell whether a pedestrian off the road is about to step onto it."""

    def __init__(self, segments: np.ndarray) -> None:
        self.segments = segments  # (N, 5): x0, y0, x1, y1, half width (m)
        self._cells: dict[tuple[int, int], list[int]] = {}
        for index, (x0, y0, x1, y1, half) in enumerate(segments):
            for cx in range(
                int(np.floor((min(x0, x1) - half) / CELL_M)), int(np.floor((max(x0, x1) + half) / CELL_M)) + 1
            ):
                for cy in range(
                    int(np.floor((min(y0, y1) - half) / CELL_M)),
                    int(np.floor((max(y0, y1) + half) / CELL_M)) + 1,
                ):
                    self._cells.setdefault((cx, cy), []).append(index)

    def _near(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """The segments in the cells the points' bounding box covers."""
        found: set[int] = set()
        for cx in range(int(np.floor(xs.min() / CELL_M)), int(np.floor(xs.max() / CELL_M)) + 1):
            for cy in range(int(np.floor(ys.min() / CELL_M)), int(np.floor(ys.max() / CELL_M)) + 1):
                found.update(self._cells.get((cx, cy), ()))
        return self.segments[sorted(found)]

    def contains(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """For each point, whether it lies on a lane of the road (within half a lane's width of its
        centreline)."""
        if not len(xs):
            return np.zeros(0, dtype=bool)
        s = self._near(xs, ys)
        if not len(s):
            return np.zeros(len(xs), dtype=bool)
        x0, y0, dx, dy = s[:, 0], s[:, 1], s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
        px, py = xs[:, None] - x0, ys[:, None] - y0
        length2 = np.maximum(dx * dx + dy * dy, 1e-12)
        t = np.clip((px * dx + py * dy) / length2, 0.0, 1.0)
        ex, ey = px - t * dx, py - t * dy
        return np.asarray(((ex * ex + ey * ey) <= s[:, 4] ** 2).any(axis=1))

    def entering(self, x: float, y: float, vx: float, vy: float, horizon_s: float) -> bool:
        """Whether a pedestrian at (x, y) walking at (vx, vy) reaches the road within horizon_s
        (its straight path sampled every 0.25 s)."""
        if horizon_s <= 0.0 or vx * vx + vy * vy < 0.04:  # standing (< 0.2 m/s): not stepping out
            return False
        times = np.arange(0.25, horizon_s + 1e-9, 0.25)
        return bool(self.contains(x + vx * times, y + vy * times).any())


@functools.cache
def road_shapes(net_file: Path) -> RoadShapes:
    """The crossings and vehicle lanes of the network (read once per network and process)."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True, withPedestrianConnections=True)
    kinds = lane_locations(net_file)
    rows = []
    for edge in net.getEdges(withInternal=True):
        for lane in edge.getLanes():
            if kinds.get(lane.getID()) not in ON_ROAD:
                continue
            shape = lane.getShape()
            half = float(lane.getWidth()) / 2.0
            rows += [(*a, *b, half) for a, b in itertools.pairwise(shape)]
    return RoadShapes(np.array(rows, dtype=float).reshape(-1, 5))
