"""Turn a RoadSpec into SUMO's plain XML (nodes, edges, connections) for netconvert."""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from sumo_net.spec import RoadSpec

# Edge and node ids, fixed so scenarios and tests can name them.
NODE_WEST, NODE_MID, NODE_EAST = "west", "mid", "east"
EB_UP, EB_DOWN = "EB_up", "EB_down"  # eastbound, upstream / downstream of the crossing
WB_UP, WB_DOWN = "WB_up", "WB_down"  # westbound, upstream / downstream of the crossing


def nodes_xml(spec: RoadSpec) -> str:
    """The three nodes: both road ends and the midblock node that carries the crossing."""
    return (
        "<nodes>\n"
        f'  <node id="{NODE_WEST}" x="0.00" y="0.00"/>\n'
        f'  <node id="{NODE_MID}" x="{spec.crossing_x_m:.2f}" y="0.00" type="priority"/>\n'
        f'  <node id="{NODE_EAST}" x="{spec.length_m:.2f}" y="0.00"/>\n'
        "</nodes>\n"
    )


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
    """Four edges (two per direction, split at the crossing); lane 0 of each is the sidewalk."""
    return (
        "<edges>\n"
        + _edge_xml(spec, EB_UP, NODE_WEST, NODE_MID)
        + _edge_xml(spec, EB_DOWN, NODE_MID, NODE_EAST)
        + _edge_xml(spec, WB_UP, NODE_EAST, NODE_MID)
        + _edge_xml(spec, WB_DOWN, NODE_MID, NODE_WEST)
        + "</edges>\n"
    )


def connections_xml(spec: RoadSpec) -> str:
    """The crossing over both directions on the upstream side of the eastbound approach."""
    priority = "true" if spec.crossing_priority else "false"
    return (
        "<connections>\n"
        f'  <crossing node="{NODE_MID}" edges="{EB_UP} {WB_DOWN}" priority="{priority}"'
        f' width="{spec.crossing_width_m:.2f}"/>\n'
        "</connections>\n"
    )
