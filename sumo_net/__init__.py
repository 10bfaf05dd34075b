"""The road: a typed spec, turned into plain XML, built by netconvert, read back through sumolib."""

from sumo_net.build import build_network
from sumo_net.geometry import RoadGeometry, read_geometry
from sumo_net.spec import RoadSpec

__all__ = ["RoadGeometry", "RoadSpec", "build_network", "read_geometry"]
