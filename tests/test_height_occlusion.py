"""Height-aware occlusion: a vehicle hides a pedestrian only where its height reaches the sight line
from the sensor's mount height to the pedestrian's head. The 2-D model (the paper's) hides both."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenes import batch_and_reference, every_pair

from v2v_controller.geometry import sight_line_blocked
from v2v_controller.sensing import visible_shares_batch
from v2v_controller.sensor import SensorConfig, visible_share
from v2v_controller.world import PedestrianState, VehicleState

# Observer's front bumper at x = 0 facing east; occluder 10-15 m ahead, pedestrian 25 m ahead.
OBSERVER = VehicleState("av", 0.0, 0.0, 90.0, 10.0, 0.0, 4.5, 1.8, 1.45)
SEDAN = VehicleState("sedan", 15.0, 0.0, 90.0, 0.0, 0.0, 4.8, 1.8, 1.45)
SUV = VehicleState("suv", 15.0, 0.0, 90.0, 0.0, 0.0, 4.9, 2.0, 1.80)
ROOF_M, BUMPER_M = 1.9, 0.5  # a roof-mounted lidar; a bumper radar


def _ped(height_m: float) -> PedestrianState:
    return PedestrianState("p", 25.0, 0.0, 0.0, 1.2, 0.0, 0.215, 0.478, height_m)


@pytest.mark.parametrize(
    ("occluder", "ped_height_m", "mount_height_m", "visible"),
    [
        pytest.param(SEDAN, 1.75, ROOF_M, True, id="adult-behind-sedan-roof-sensor-sees"),
        pytest.param(SEDAN, 1.75, BUMPER_M, False, id="adult-behind-sedan-bumper-sensor-blocked"),
        pytest.param(SUV, 1.10, ROOF_M, False, id="child-behind-suv-roof-sensor-blocked"),
        pytest.param(SEDAN, 1.10, ROOF_M, False, id="child-behind-sedan-roof-sensor-blocked"),
        pytest.param(SUV, 1.75, ROOF_M, True, id="adult-behind-suv-roof-sensor-sees"),
        pytest.param(SEDAN, 1.75, None, False, id="2d-model-sedan-always-blocks"),
        pytest.param(SUV, 1.10, None, False, id="2d-model-suv-always-blocks"),
    ],
)
def test_height_aware_occlusion_table(occluder, ped_height_m, mount_height_m, visible) -> None:
    config = SensorConfig(mount_height_m=mount_height_m)
    share = visible_share(OBSERVER, _ped(ped_height_m), [OBSERVER, occluder], config)
    assert (share == 1.0) if visible else (share == 0.0)


def test_unknown_heights_fall_back_to_the_2d_test() -> None:
    config = SensorConfig(mount_height_m=ROOF_M)
    tall_unknown = SEDAN._replace(height_m=math.nan)
    assert visible_share(OBSERVER, _ped(1.75), [tall_unknown], config) == 0.0
    assert visible_share(OBSERVER, _ped(math.nan), [SEDAN], config) == 0.0


def test_sight_line_over_a_box_is_checked_at_both_ends_of_its_span() -> None:
    # Falling line 2.0 -> 1.0 m: over a 1.5 m box between t = 0.4 and 0.6 it is at 1.6 and 1.4.
    assert sight_line_blocked((0.4, 0.6), 2.0, 1.0, 1.5)
    assert not sight_line_blocked((0.1, 0.3), 2.0, 1.0, 1.5)  # 1.9 and 1.7: above it
    assert sight_line_blocked((0.4, 0.6), 1.0, 2.0, 1.5)  # rising: 1.4 at entry


@pytest.mark.parametrize("seed", range(4))
def test_height_aware_batch_equals_the_per_pair_path(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cars = tuple(
        VehicleState(
            f"v{i:02d}", float(rng.uniform(0, 200)), float(-5.5 + 3.66 * rng.integers(0, 4)),
            float(rng.choice([90.0, 270.0])), 10.0, 0.0, float(rng.uniform(4, 12)),
            float(rng.uniform(1.6, 2.5)), float(rng.uniform(1.3, 3.5)),
        )
        for i in range(50)
    )  # fmt: skip
    peds = tuple(
        PedestrianState(f"p{k}", float(rng.uniform(40, 160)), float(rng.uniform(-7, 7)), 0.0, 1.2, 0.0,
                        0.215, 0.478, float(rng.choice([1.1, 1.75])))
        for k in range(4)
    )  # fmt: skip
    config = SensorConfig(mount_height_m=1.9, fov_deg=120.0)
    batch, reference = batch_and_reference(cars, peds, config)
    np.testing.assert_array_equal(batch, reference)
    flat = SensorConfig(fov_deg=120.0)
    obs, ped = every_pair(len(cars), len(peds))
    flat_batch = visible_shares_batch(cars, obs, ped, peds, flat)
    assert (batch >= flat_batch).all()  # heights can only reveal, never hide
