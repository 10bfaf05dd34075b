"""The built road, checked from the .net.xml through sumolib (real netconvert)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest
import sumolib

from sumo_net import RoadSpec, build_network, read_geometry
from v2v_controller.validation import ConfigError

pytestmark = pytest.mark.sumo  # runs real SUMO


@pytest.fixture(scope="module")
def net_path(tmp_path_factory: pytest.TempPathFactory):
    return build_network(RoadSpec(), tmp_path_factory.mktemp("nets"))


def test_four_car_lanes_of_12_ft_with_sidewalks(net_path) -> None:
    net = sumolib.net.readNet(str(net_path))
    for edge_id in ("EB_up", "EB_down", "WB_up", "WB_down"):
        lanes = net.getEdge(edge_id).getLanes()
        assert len(lanes) == 3
        assert lanes[0].allows("pedestrian") and not lanes[1].allows("pedestrian")
        assert [round(lane.getWidth(), 2) for lane in lanes[1:]] == [3.66, 3.66]
    geometry = read_geometry(net_path)
    assert [round(lane.centre_y_m, 2) for lane in geometry.eastbound_lanes] == [-8.32, -5.49, -1.83]
    assert geometry.road_start_x_m == 0.0 and geometry.road_end_x_m == 800.0


def test_midblock_crossing_is_unmarked_and_spans_the_road(net_path) -> None:
    geometry = read_geometry(net_path)
    assert geometry.crossing_x_m == pytest.approx(600.0)
    assert geometry.crossing_south_y_m == pytest.approx(-7.32)
    assert geometry.crossing_north_y_m == pytest.approx(7.32)
    assert geometry.crossing_width_m == pytest.approx(4.0)
    assert geometry.stop_line_x_m == pytest.approx(598.0)
    # Unmarked (priority="false"): pedestrians enter the crossing on a minor link ("m"), cars keep
    # their major links ("M") through the midblock node.
    root = ET.parse(net_path).getroot()
    states = {(c.get("from"), c.get("to")): c.get("state") for c in root.iter("connection")}
    into_crossing = [state for (src, dst), state in states.items() if dst == geometry.crossing_edge_id]
    assert into_crossing and set(into_crossing) == {"m"}
    assert states[("EB_up", "EB_down")] == "M"


def test_networks_are_cached_by_spec_hash(tmp_path) -> None:
    first = build_network(RoadSpec(), tmp_path)
    stamp = first.stat().st_mtime_ns
    assert build_network(RoadSpec(), tmp_path) == first
    assert first.stat().st_mtime_ns == stamp
    other = build_network(RoadSpec(crossing_x_m=500.0), tmp_path)
    assert other != first
    assert read_geometry(other).crossing_x_m == pytest.approx(500.0)


def test_invalid_spec_names_the_field() -> None:
    with pytest.raises(ConfigError, match=r"road\.lane_width_m"):
        RoadSpec(lane_width_m=0.0)
    with pytest.raises(ConfigError, match=r"road\.crossing_x_m"):
        RoadSpec(crossing_x_m=799.0)


def test_a_longer_road_carries_extra_crossings_west_to_east() -> None:

    spec = RoadSpec(length_m=2000.0, crossing_x_m=600.0, extra_crossings_x_m=(1500.0, 250.0))
    geometry = read_geometry(build_network(spec))
    assert [round(c.x_m, 6) for c in geometry.crossings] == [250.0, 600.0, 1500.0]
    assert geometry.crossing_edge_id == ":mid_c0"  # the main crossing keeps its id
    assert geometry.road_end_x_m == pytest.approx(2000.0)
    # Each crossing joins the sidewalks of the two edges it spans; the eastbound route runs through all.
    for crossing in geometry.crossings:
        assert crossing.pedestrian_route[0] in geometry.eastbound_route
        assert crossing.pedestrian_route[1] in geometry.westbound_route
        assert crossing.south_y_m < 0 < crossing.north_y_m
    assert len(geometry.eastbound_route) == len(geometry.westbound_route) == 4


@pytest.mark.parametrize("extra", [(605.0,), (5.0,), (1e6,)])
def test_extra_crossings_too_close_or_off_the_road_are_config_errors(extra: tuple[float, ...]) -> None:
    with pytest.raises(ConfigError, match=r"road\.extra_crossings_x_m"):
        RoadSpec(extra_crossings_x_m=extra)
