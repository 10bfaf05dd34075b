"""Read the built network's geometry back through sumolib into plain data for the scenario."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import sumolib

from sumo_net.plainxml import EB_DOWN, EB_UP, NODE_MID, WB_DOWN, WB_UP


@dataclass(frozen=True)
class LaneInfo:
    """One lane: SUMO id, index, width (m) and the y of its centreline (m; the road runs along x)."""

    lane_id: str
    index: int
    width_m: float
    centre_y_m: float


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
    eastbound_route: tuple[str, str] = (EB_UP, EB_DOWN)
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


def read_geometry(net_path: Path) -> RoadGeometry:
    """Parse `net_path` (a network built from a RoadSpec) into a RoadGeometry."""
    net = sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)
    crossings = [
        edge
        for edge in net.getEdges(withInternal=True)
        if edge.getFunction() == "crossing" and edge.getID().startswith(f":{NODE_MID}_")
    ]
    if len(crossings) != 1:
        raise ValueError(f"{net_path}: expected one crossing at node {NODE_MID!r}, found {len(crossings)}")
    crossing_lane = crossings[0].getLanes()[0]
    shape = crossing_lane.getShape()
    xs = [point[0] for point in shape]
    ys = [point[1] for point in shape]
    eb_up = net.getEdge(EB_UP)
    stop_line_x = max(point[0] for lane in eb_up.getLanes() for point in lane.getShape())
    return RoadGeometry(
        net_path=str(net_path),
        eastbound_lanes=_lanes(eb_up),
        westbound_lanes=_lanes(net.getEdge(WB_UP)),
        crossing_edge_id=crossings[0].getID(),
        crossing_lane_id=crossing_lane.getID(),
        crossing_x_m=float(sum(xs) / len(xs)),
        crossing_south_y_m=float(min(ys)),
        crossing_north_y_m=float(max(ys)),
        crossing_width_m=float(crossing_lane.getWidth()),
        stop_line_x_m=float(stop_line_x),
        road_start_x_m=float(min(point[0] for lane in eb_up.getLanes() for point in lane.getShape())),
        road_end_x_m=float(
            max(point[0] for lane in net.getEdge(EB_DOWN).getLanes() for point in lane.getShape())
        ),
    )
