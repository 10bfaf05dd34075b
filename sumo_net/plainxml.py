"""Turn a RoadSpec into SUMO's plain XML (nodes, edges, connections) for netconvert."""

from __future__ import annotations

import itertools
from xml.sax.saxutils import quoteattr

from sumo_net.spec import RoadSpec

# Edge and node ids, fixed so scenarios and tests can name them. The edges next to the main
# crossing keep these names whatever other crossings the road has.
NODE_WEST, NODE_MID, NODE_EAST = "west", "mid", "east"
EB_UP, EB_DOWN = "EB_up", "EB_down"  # eastbound, upstream / downstream of the main crossing
WB_UP, WB_DOWN = "WB_up", "WB_down"  # westbound, upstream / downstream of the main crossing


def crossing_nodes(spec: RoadSpec) -> list[tuple[str, float]]:
    """(node id, x) of every crossing node, west to east: the main one is `mid`, others `x<k>`
    numbered in the order of `spec.extra_crossings_x_m`.
    """
    nodes = [(NODE_MID, spec.crossing_x_m)]
    nodes += [(f"x{k}", float(x)) for k, x in enumerate(spec.extra_crossings_x_m)]
    return sorted(nodes, key=lambda node: node[1])


def road_nodes(spec: RoadSpec) -> list[tuple[str, float]]:
    """Every node west to east: the two road ends and the crossing nodes."""
    return [(NODE_WEST, 0.0), *crossing_nodes(spec), (NODE_EAST, spec.length_m)]


def eastbound_edge_id(from_node: str, to_node: str) -> str:
    """Id of the eastbound edge between two consecutive nodes."""
    if to_node == NODE_MID:
        return EB_UP
    if from_node == NODE_MID:
        return EB_DOWN
    return f"EB_{from_node}_{to_node}"


def westbound_edge_id(from_node: str, to_node: str) -> str:
    """Id of the westbound edge between two consecutive nodes (from east to west)."""
    if to_node == NODE_MID:
        return WB_UP
    if from_node == NODE_MID:
        return WB_DOWN
    return f"WB_{from_node}_{to_node}"


def nodes_xml(spec: RoadSpec) -> str:
    """The nodes: both road ends and one node per crossing."""
    lines = []
    for node_id, x in road_nodes(spec):
        kind = ' type="priority"' if node_id not in (NODE_WEST, NODE_EAST) else ""
        lines.append(f'  <node id="{node_id}" x="{x:.2f}" y="0.00"{kind}/>\n')
    return "<nodes>\n" + "".join(lines) + "</nodes>\n"


def _edge_xml(spec: RoadSpec, edge_id: str, from_node: str, to_node: str) -> str:
    lanes = [f'    <lane index="0" allow="pedestrian" width="{spec.sidewalk_width_m:.2f}"/>']
    for index in range(1, spec.lanes_per_direction + 1):
        lanes.append(f'    <lane index="{index}" disallow="pedestrian" width="{spec.lane_width_m:.2f}"/>')
    return (
        f"  <edge id={quoteattr(edge_id)} from={quoteattr(from_node)} to={quoteattr(to_node)}"
        f' priority="2" numLanes="{spec.lanes_per_direction + 1}" speed="{spec.speed_limit_mps:.2f}">\n'
        + "\n".join(lanes)
        + "\n  </edge>\n"
    )


def edges_xml(spec: RoadSpec) -> str:
    """Two edges per direction and per stretch between nodes; lane 0 of each is the sidewalk."""
    nodes = [node for node, _ in road_nodes(spec)]
    parts = ["<edges>\n"]
    for a, b in itertools.pairwise(nodes):
        parts.append(_edge_xml(spec, eastbound_edge_id(a, b), a, b))
    for a, b in zip(nodes[::-1], nodes[::-1][1:], strict=False):
        parts.append(_edge_xml(spec, westbound_edge_id(a, b), a, b))
    return "".join(parts) + "</edges>\n"


def crossing_edges(spec: RoadSpec) -> dict[str, tuple[str, str]]:
    """For each crossing node: (eastbound edge arriving at it, westbound edge leaving it westwards),
    the two edges its crossing spans (on the upstream side of the eastbound approach).
    """
    nodes = [node for node, _ in road_nodes(spec)]
    spans = {}
    for i in range(1, len(nodes) - 1):
        spans[nodes[i]] = (
            eastbound_edge_id(nodes[i - 1], nodes[i]),
            westbound_edge_id(nodes[i], nodes[i - 1]),
        )
    return spans


def connections_xml(spec: RoadSpec) -> str:
    """One crossing per crossing node, over both directions."""
    priority = "true" if spec.crossing_priority else "false"
    lines = [
        f'  <crossing node="{node}" edges="{eb} {wb}" priority="{priority}"'
        f' width="{spec.crossing_width_m:.2f}"/>\n'
        for node, (eb, wb) in crossing_edges(spec).items()
    ]
    return "<connections>\n" + "".join(lines) + "</connections>\n"
