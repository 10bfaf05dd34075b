"""Where a pedestrian is, by the lane it walks on: what the hazard relevance gate and the contact
report's location classes read from the scenario's network (sumolib)."""

from __future__ import annotations

import functools
from pathlib import Path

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
