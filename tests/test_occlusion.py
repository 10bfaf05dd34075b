"""Line-of-sight sensing: a table of geometries for visible_share, the detection latency of
PedestrianSensor, and the rectangle geometry underneath."""

from __future__ import annotations

import math

import numpy as np
import pytest

from v2v_controller.geometry import (
    box_clearance,
    box_corners,
    boxes_overlap,
    segment_hits_box,
)
from v2v_controller.sensor import PedestrianSensor, SensorConfig, visible_share
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot

LANE_M = 3.66
STEP_S = 0.02


def car(vehicle_id: str, x: float, y: float, heading: float = 90.0, length: float = 5.0, width: float = 2.0,
        speed: float = 0.0) -> VehicleState:  # fmt: skip
    """A vehicle with its FRONT bumper centre at (x, y)."""
    return VehicleState(vehicle_id, x, y, heading, speed, 0.0, length, width)


def ped(x: float, y: float, heading: float = 0.0, vx: float = 0.0, vy: float = 0.0) -> PedestrianState:
    return PedestrianState("p0", x, y, vx, vy, heading, length_m=0.215, width_m=0.478)


OBSERVER = car("av", 0.0, 0.0, length=4.45, width=1.77)
# Off-axis by 80 degrees (left of the eastbound heading), 30 m away.
OFF_AXIS_80 = (30.0 * math.cos(math.radians(80.0)), 30.0 * math.sin(math.radians(80.0)))

# Paper geometry: AV in the left eastbound lane, transmitter stopped in the right lane, pedestrian
# in front of the transmitter.
PAPER_AV = car("av", 560.0, -1.83, length=4.45, width=1.77, speed=20.0)
PAPER_TX = car("tx", 597.0, -5.49, length=5.14, width=1.95)

# (observer, pedestrian, occluders, sensor config, expected share; "partial" = strictly in (0, 1))
CASES = [
    pytest.param(OBSERVER, ped(30.0, 0.0), [], SensorConfig(), 1.0, id="a-fully-visible"),
    pytest.param(OBSERVER, ped(30.0, 0.0), [car("c1", 20.0, 0.0)], SensorConfig(), 0.0, id="b-fully-hidden"),
    # Occluder's lower edge at y=0.05: it hides the pedestrian's upper row and leaves the lower row
    # and the two side midpoints (y=0) in view -> 5 of the 8 outline points.
    pytest.param(
        OBSERVER, ped(30.0, 0.0), [car("c1", 20.0, 1.05)], SensorConfig(), "partial", id="c-partly-visible"
    ),
    pytest.param(OBSERVER, ped(60.0, 0.0), [], SensorConfig(range_m=50.0), 0.0, id="d-out-of-range"),
    pytest.param(OBSERVER, ped(40.0, 0.0), [], SensorConfig(range_m=50.0), 1.0, id="d-within-range"),
    pytest.param(OBSERVER, ped(-30.0, 0.0), [], SensorConfig(), 0.0, id="e-behind"),
    pytest.param(OBSERVER, ped(*OFF_AXIS_80), [], SensorConfig(fov_deg=90.0), 0.0, id="e-80deg-off-axis"),
    pytest.param(OBSERVER, ped(*OFF_AXIS_80), [], SensorConfig(fov_deg=180.0), 1.0, id="e-80deg-wide-fov"),
    pytest.param(
        OBSERVER, ped(30.0, 0.0), [car("c1", 20.0, LANE_M)], SensorConfig(), 1.0, id="f-adjacent-lane-left"
    ),
    pytest.param(
        OBSERVER, ped(30.0, 0.0), [car("c1", 20.0, -LANE_M)], SensorConfig(), 1.0, id="f-adjacent-lane-right"
    ),
    # Sensor mounted 1 m inside the observer's own body: its footprint would block every ray if used.
    pytest.param(
        OBSERVER, ped(30.0, 0.0), [OBSERVER], SensorConfig(mount_forward_m=-1.0), 1.0, id="g-own-footprint"
    ),
    pytest.param(
        OBSERVER, ped(30.0, 0.0), [car("c1", 45.0, 0.0)], SensorConfig(), 1.0, id="h-occluder-beyond"
    ),
    pytest.param(
        OBSERVER,
        ped(30.0, 0.0),
        [car("c1", 20.0, 0.0, speed=10.0), car("c2", 20.0, LANE_M)],
        SensorConfig(),
        0.0,
        id="b-hidden-among-several",
    ),
    pytest.param(
        PAPER_AV, ped(600.0, -6.18), [PAPER_AV, PAPER_TX], SensorConfig(), 0.0, id="i-paper-occluded"
    ),
    pytest.param(
        PAPER_AV, ped(600.0, -1.83), [PAPER_AV, PAPER_TX], SensorConfig(), 1.0, id="i-paper-in-av-lane"
    ),
]


@pytest.mark.parametrize(("observer", "pedestrian", "occluders", "config", "expected"), CASES)
def test_visible_share_table(observer, pedestrian, occluders, config, expected) -> None:
    share = visible_share(observer, pedestrian, occluders, config)
    if expected == "partial":
        assert 0.0 < share < 1.0
    else:
        assert share == expected


def test_partly_visible_share_is_five_eighths() -> None:
    share = visible_share(OBSERVER, ped(30.0, 0.0), [car("c1", 20.0, 1.05)], SensorConfig())
    assert share == pytest.approx(5 / 8)


def test_own_footprint_would_block_if_it_were_someone_else() -> None:
    # Control for case g: the same box under another id does block.
    twin = car("twin", 0.0, 0.0, length=4.45, width=1.77)
    assert visible_share(OBSERVER, ped(30.0, 0.0), [twin], SensorConfig(mount_forward_m=-1.0)) == 0.0


def test_paper_geometry_hidden_from_far_behind_too() -> None:
    far_av = car("av", 400.0, -1.83, length=4.45, width=1.77)
    assert visible_share(far_av, ped(600.0, -6.18), [far_av, PAPER_TX], SensorConfig()) == 0.0


def test_paper_geometry_visible_without_the_transmitter() -> None:
    assert visible_share(PAPER_AV, ped(600.0, -6.18), [PAPER_AV], SensorConfig()) == 1.0


@pytest.mark.parametrize("heading", [0.0, 90.0, 180.0, 270.0, 33.0])
def test_occlusion_is_rotation_invariant(heading) -> None:
    # Rotate the hidden scene (b) to another observer heading: still hidden; without occluder visible.
    ux, uy = math.sin(math.radians(heading)), math.cos(math.radians(heading))
    observer = car("av", 0.0, 0.0, heading=heading, length=4.45, width=1.77)
    blocker = car("c1", 20.0 * ux, 20.0 * uy, heading=heading)
    pedestrian = ped(30.0 * ux, 30.0 * uy, heading=heading)
    assert visible_share(observer, pedestrian, [blocker], SensorConfig()) == 0.0
    assert visible_share(observer, pedestrian, [], SensorConfig()) == 1.0


# --------------------------------------------------------------------------------------------------
# Detection latency of PedestrianSensor


def _snapshot(k: int, hidden: bool = False) -> WorldSnapshot:
    vehicles = (OBSERVER, car("c1", 20.0, 0.0)) if hidden else (OBSERVER,)
    return WorldSnapshot(k * STEP_S, vehicles=vehicles, pedestrians=(ped(30.0, 0.5, vx=0.1, vy=1.2),))


def test_detection_needs_the_latency_of_continuous_visibility() -> None:
    sensor = PedestrianSensor("av", SensorConfig(detection_latency_s=0.1))
    results = [sensor.observe(_snapshot(k)) for k in range(8)]
    assert all(r == [] for r in results[:5]), results[:5]
    first = results[5]
    assert first is not None and len(first) == 1
    detection = first[0]
    assert detection.observer_id == "av"
    assert detection.object_id == "p0"
    assert detection.object_class == "pedestrian"
    assert (detection.x_m, detection.y_m) == (30.0, 0.5)
    assert (detection.vx_mps, detection.vy_mps) == (0.1, 1.2)
    assert detection.measurement_time_s == 5 * STEP_S
    assert detection.visible_share == 1.0
    # Stays detected on every later update, stamped with that update's time.
    for k in (6, 7):
        assert results[k] is not None and len(results[k]) == 1
        assert results[k][0].measurement_time_s == k * STEP_S


def test_zero_latency_detects_at_once() -> None:
    sensor = PedestrianSensor("av", SensorConfig(detection_latency_s=0.0))
    result = sensor.observe(_snapshot(0))
    assert result is not None and [d.object_id for d in result] == ["p0"]


def test_hiding_resets_the_confirmation() -> None:
    sensor = PedestrianSensor("av", SensorConfig(detection_latency_s=0.1))
    for k in range(6):
        last = sensor.observe(_snapshot(k))
    assert last is not None and len(last) == 1
    hidden = sensor.observe(_snapshot(6, hidden=True))
    assert hidden == []
    assert sensor.last_shares["p0"] == 0.0
    # Visible again from k=7: needs another 0.1 s (5 updates), so the first detection is at k=12.
    again = {k: sensor.observe(_snapshot(k)) for k in range(7, 14)}
    for k in range(7, 12):
        assert again[k] == [], k
    assert again[12] is not None and len(again[12]) == 1
    assert again[12][0].measurement_time_s == 12 * STEP_S


def test_sensor_only_updates_on_its_period() -> None:
    sensor = PedestrianSensor("av", SensorConfig(detection_latency_s=0.0, update_period_s=0.1))
    assert sensor.observe(_snapshot(0)) is not None
    assert sensor.observe(WorldSnapshot(0.05, (OBSERVER,), (ped(30.0, 0.0),))) is None
    assert sensor.observe(WorldSnapshot(0.1, (OBSERVER,), (ped(30.0, 0.0),))) is not None


def test_sensor_without_its_vehicle_returns_none() -> None:
    sensor = PedestrianSensor("gone", SensorConfig())
    assert sensor.observe(_snapshot(0)) is None


def test_share_below_threshold_is_not_detected() -> None:
    # 5/8 visible: enough at the default 0.5 threshold, not at 0.7.
    pedestrians = (ped(30.0, 0.0),)
    vehicles = (OBSERVER, car("c1", 20.0, 1.05))
    lenient = PedestrianSensor("av", SensorConfig(detection_latency_s=0.0))
    strict = PedestrianSensor("av", SensorConfig(detection_latency_s=0.0, visible_share=0.7))
    snapshot = WorldSnapshot(0.0, vehicles, pedestrians)
    assert len(lenient.observe(snapshot) or []) == 1
    assert strict.observe(snapshot) == []
    assert strict.last_shares["p0"] == pytest.approx(5 / 8)


# --------------------------------------------------------------------------------------------------
# Geometry

UNIT_BOX = (np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([1.0]), np.array([1.0]))


@pytest.mark.parametrize(
    ("start", "end", "expected"),
    [
        pytest.param((-5.0, 0.0), (5.0, 0.0), True, id="through-centre"),
        pytest.param((-5.0, 3.0), (5.0, 3.0), False, id="passes-above"),
        pytest.param((-5.0, 1.0), (5.0, 1.0), True, id="grazes-edge"),
        pytest.param((-5.0, 0.0), (-2.0, 0.0), False, id="stops-short"),
        pytest.param((-5.0, 0.0), (-1.0, 0.0), True, id="ends-on-edge"),
        pytest.param((0.5, 0.5), (5.0, 5.0), True, id="starts-inside"),
        pytest.param((-3.0, 0.0), (0.0, 3.0), False, id="diagonal-misses-corner"),
        pytest.param((-2.0, 0.0), (0.0, 2.0), True, id="diagonal-touches-corner"),
        pytest.param((0.0, -5.0), (0.0, 5.0), True, id="vertical-through"),
    ],
)
def test_segment_box_test(start, end, expected) -> None:
    assert segment_hits_box(*start, *end, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0) is expected


def test_segment_box_test_rotated_boxes() -> None:
    diagonal = math.sqrt(0.5)
    assert segment_hits_box(0.0, 0.0, 10.0, 0.0, 5.0, 0.0, 1.0, 0.0, 0.5, 0.5)
    assert segment_hits_box(0.0, 0.0, 0.0, 10.0, 0.0, 5.0, diagonal, diagonal, 0.5, 0.5)
    assert not segment_hits_box(0.0, 0.0, -10.0, 0.0, 0.0, 5.0, diagonal, diagonal, 0.5, 0.5)


def _square(cx: float, cy: float, half: float = 0.5, angle_deg: float = 0.0) -> np.ndarray:
    a = math.radians(angle_deg)
    return box_corners(np.array([cx, cy]), np.array([math.cos(a), math.sin(a)]), half, half)


@pytest.mark.parametrize(
    ("a", "b", "overlap", "clearance"),
    [
        pytest.param(_square(0, 0), _square(2, 0), False, 1.0, id="separated-1m"),
        pytest.param(_square(0, 0), _square(0, -3), False, 2.0, id="separated-2m-vertical"),
        pytest.param(_square(0, 0), _square(1, 0), True, 0.0, id="touching"),
        pytest.param(_square(0, 0), _square(0.5, 0.2), True, 0.0, id="overlapping"),
        pytest.param(_square(0, 0), _square(0, 0, half=0.1), True, 0.0, id="contained"),
        pytest.param(_square(0, 0), _square(2, 2), False, math.sqrt(2.0), id="diagonal-corner-to-corner"),
        pytest.param(_square(0, 0), _square(2, 0, angle_deg=45), False, 1.5 - math.sqrt(0.5), id="diamond"),
    ],
)
def test_boxes_overlap_and_clearance(a, b, overlap, clearance) -> None:
    assert boxes_overlap(a, b) is overlap
    assert boxes_overlap(b, a) is overlap
    assert box_clearance(a, b) == pytest.approx(clearance, abs=1e-12)
    assert box_clearance(b, a) == pytest.approx(clearance, abs=1e-12)


def test_box_corners_of_a_vehicle_footprint() -> None:
    # An eastbound 5 x 2 car with its front at (20, 0) covers x in [15, 20], y in [-1, 1].
    from v2v_controller.geometry import vehicle_box

    corners = box_corners(*vehicle_box(car("c1", 20.0, 0.0)))
    assert corners[:, 0].min() == pytest.approx(15.0)
    assert corners[:, 0].max() == pytest.approx(20.0)
    assert corners[:, 1].min() == pytest.approx(-1.0)
    assert corners[:, 1].max() == pytest.approx(1.0)
