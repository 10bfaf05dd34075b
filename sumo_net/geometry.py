"""Read the built network's geometry back through sumolib into plain data for the scenario."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import sumolib

from sumo_net.plainxml import EB_UP, NODE_MID, NODE_WEST, WB_DOWN, WB_UP


@dataclass(frozen=True)
class LaneInfo:
    """One lane: SUMO id, index, width (m) and the y of its centreline (m; the road runs along x)."""

    lane_id: str
    index: int
    width_m: float
    centre_y_m: float


@dataclass(frozen=True)
class CrossingInfo:
    """One crossing: its SUMO edge and lane, centreline x, kerb-to-kerb y extent and width (m), and
    the walking route over it (the two road edges whose sidewalks it joins).
    """

    node_id: str
    edge_id: str
    lane_id: str
    x_m: float
    south_y_m: float
    north_y_m: float
    width_m: float
    pedestrian_route: tuple[str, str]


@dataclass(frozen=True)
class RoadGeometry:
    """What the scenario needs from the built network, in network coordinates (m).

    `eastbound_lanes[0]` is the sidewalk; car lanes follow, index 1 is the outside (right) lane.
    The crossing runs along y at x = `crossing_x_m`, from the south kerb `crossing_south_y_m`
    (the eastbound right kerb) to the north kerb `crossing_north_y_m`.
    """

    net_path: str
    eastbound_lanes: tuple[LaneInfo, ...]
    westbound_lanes: tuple[LaneInfo, ...]
    crossing_edge_id: str
    crossing_lane_id: str
    crossing_x_m: float
    crossing_south_y_m: float
    crossing_north_y_m: float
    crossing_width_m: float
    stop_line_x_m: float
    road_start_x_m: float
    road_end_x_m: float
    eastbound_route: tuple[str, ...]
    westbound_route: tuple[str, ...]
    crossings: tuple[CrossingInfo, ...]
    """Every crossing, west to east (the main one included)."""
    edge_spans_m: dict[str, tuple[float, float]]
    """For each road edge: the x (m) of its lanes' start and end, in its driving direction."""
    pedestrian_route: tuple[str, str] = (EB_UP, WB_DOWN)


def _lanes(edge: sumolib.net.edge.Edge) -> tuple[LaneInfo, ...]:
    infos = []
    for lane in edge.getLanes():
        shape = lane.getShape()
        infos.append(
            LaneInfo(
                lane_id=lane.getID(),
                index=lane.getIndex(),
                width_m=float(lane.getWidth()),
                centre_y_m=float(sum(point[1] for point in shape) / len(shape)),
            )
        )
    return tuple(sorted(infos, key=lambda info: info.index))


def _span(edge: sumolib.net.edge.Edge) -> tuple[float, float]:
    shape = edge.getLanes()[-1].getShape()
    return float(shape[0][0]), float(shape[-1][0])


def _crossing(net: sumolib.net.Net, node_id: str, route: tuple[str, str]) -> CrossingInfo:
    found = [
        edge
        for edge in net.getEdges(withInternal=True)
        if edge.getFunction() == "crossing" and edge.getID().startswith(f":{node_id}_")
    ]
    if len(found) != 1:
        raise ValueError(f"expected one crossing at node {node_id!r}, found {len(found)}")
    lane = found[0].getLanes()[0]
    xs = [point[0] for point in lane.getShape()]
    ys = [point[1] for point in lane.getShape()]
    return CrossingInfo(
        node_id=node_id,
        edge_id=found[0].getID(),
        lane_id=lane.getID(),
        x_m=float(sum(xs) / len(xs)),
        south_y_m=float(min(ys)),
        north_y_m=float(max(ys)),
        width_m=float(lane.getWidth()),
        pedestrian_route=route,
    )


def _chain(net: sumolib.net.Net, first: sumolib.net.edge.Edge) -> tuple[str, ...]:
    """Edge ids from `first` on, following the single straight successor each time."""
    chain = [first]
    while True:
        successors = [
            edge for edge in chain[-1].getOutgoing() if edge.getFunction() == "" and edge not in chain
        ]
        straight = [edge for edge in successors if edge.getToNode() != chain[-1].getFromNode()]
        if not straight:
            return tuple(edge.getID() for edge in chain)
        chain.append(straight[0])


def read_geometry(net_path: Path) -> RoadGeometry:
    """Parse `net_path` (a network built from a RoadSpec) into a RoadGeometry."""
    net = sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)
    west = net.getNode(NODE_WEST)
    eastbound = _chain(net, next(e for e in west.getOutgoing() if e.getFunction() == ""))
    east_node = net.getEdge(eastbound[-1]).getToNode()
    westbound = _chain(net, next(e for e in east_node.getOutgoing() if e.getFunction() == ""))
    crossings = []
    for edge_id in eastbound[:-1]:
        node_id = net.getEdge(edge_id).getToNode().getID()
        leaving_west = next(wb for wb in westbound if net.getEdge(wb).getFromNode().getID() == node_id)
        try:
            crossings.append(_crossing(net, node_id, (edge_id, leaving_west)))
        except ValueError as error:
            raise ValueError(f"{net_path}: {error}") from None
    main = next(c for c in crossings if c.node_id == NODE_MID)
    eb_up = net.getEdge(EB_UP)
    stop_line_x = max(point[0] for lane in eb_up.getLanes() for point in lane.getShape())
    first, last = net.getEdge(eastbound[0]), net.getEdge(eastbound[-1])
    return RoadGeometry(
        net_path=str(net_path),
        eastbound_lanes=_lanes(eb_up),
        westbound_lanes=_lanes(net.getEdge(WB_UP)),
        crossing_edge_id=main.edge_id,
        crossing_lane_id=main.lane_id,
        crossing_x_m=main.x_m,
        crossing_south_y_m=main.south_y_m,
        crossing_north_y_m=main.north_y_m,
        crossing_width_m=main.width_m,
        stop_line_x_m=float(stop_line_x),
        road_start_x_m=float(min(point[0] for lane in first.getLanes() for point in lane.getShape())),
        road_end_x_m=float(max(point[0] for lane in last.getLanes() for point in lane.getShape())),
        eastbound_route=eastbound,
        westbound_route=westbound,
        crossings=tuple(crossings),
        edge_spans_m={edge_id: _span(net.getEdge(edge_id)) for edge_id in (*eastbound, *westbound)},
        pedestrian_route=main.pedestrian_route,
    )


def edge_at(geometry: RoadGeometry, route: tuple[str, ...], direction: int, along_m: float) -> str:
    """The edge of `route` that holds the point `along_m` from the route's start (not within 3 m
    of a junction, so that a departure never lands on an internal lane).
    """
    origin = geometry.edge_spans_m[route[0]][0]
    x = origin + direction * along_m
    for edge in route:
        start, end = geometry.edge_spans_m[edge]
        low, high = min(start, end), max(start, end)
        if low + 3.0 <= x <= high - 3.0:
            return edge
    # On a junction: move to the next edge's start.
    for edge in route:
        start, _ = geometry.edge_spans_m[edge]
        if direction * (start - x) >= 0:
            return edge
    return route[-1]
