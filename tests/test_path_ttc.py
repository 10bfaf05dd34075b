"""The TTC along the AV's path (a turning AV on a real network), against the paper's sphere TTC
where the path is straight and against an independent dense solution on a circular turn."""

from __future__ import annotations

import math

import numpy as np
import pytest

from v2v_controller.ttc import (
    NO_TTC_S,
    path_is_straight,
    time_to_collision,
    time_to_collision_on_path,
)

R_AV, R_PED = 2.225, 1.524


@pytest.mark.parametrize("seed", range(20))
def test_on_a_straight_path_it_is_the_spheres_ttc(seed) -> None:
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0, 2 * math.pi)
    unit = np.array([math.sin(heading), math.cos(heading)])
    speed = rng.uniform(2, 20)
    start = rng.uniform(-50, 50, 2)
    path = start + np.outer(np.linspace(0, 400, 5), unit)
    # A pedestrian ahead, off to one side, walking across.
    ped = start + unit * rng.uniform(20, 80) + np.array([unit[1], -unit[0]]) * rng.uniform(-6, 6)
    v_ped = rng.uniform(-1.5, 1.5, 2)
    sphere = time_to_collision(start, unit * speed, ped, v_ped, R_AV, R_PED)
    on_path = time_to_collision_on_path(path, speed, ped, v_ped, R_AV, R_PED)
    assert path_is_straight(path, unit)
    if sphere == NO_TTC_S:
        assert on_path == NO_TTC_S
    else:
        assert on_path == pytest.approx(sphere, abs=2e-6)


def _circle(radius: float, angle: np.ndarray) -> np.ndarray:
    """A left turn: from (0, 0) heading north around the centre (-radius, 0)."""
    return np.stack([-radius + radius * np.cos(angle), radius * np.sin(angle)], axis=1)


def test_on_a_turn_it_finds_the_conflict_the_straight_line_misses() -> None:
    radius, speed = 12.0, 8.0
    path = _circle(radius, np.linspace(0.0, math.pi, 2001))
    ped = _circle(radius, np.array([math.pi / 2]))[0] + np.array([0.0, 3.0])  # beside the turn's apex
    standing = (0.0, 0.0)
    turned = time_to_collision_on_path(path, speed, ped, standing, R_AV, R_PED)
    straight = time_to_collision((0.0, 0.0), (0.0, speed), ped, standing, R_AV, R_PED)
    # Independently: the AV's centre at angle w t on the circle (w = v / r), sampled every 10 us.
    t = np.arange(0.0, 10.0, 1e-5)
    centre = _circle(radius, speed / radius * t)
    first = t[np.argmax(np.hypot(*(centre - ped).T) <= R_AV + R_PED)]
    assert turned == pytest.approx(first, abs=2e-4)
    assert straight == NO_TTC_S  # straight ahead it passes 12 m wide of the pedestrian
    assert not path_is_straight(path, (0.0, 1.0))


def test_a_pedestrian_walking_away_from_the_path_has_no_ttc() -> None:
    path = _circle(12.0, np.linspace(0.0, math.pi, 200))
    assert (
        time_to_collision_on_path(path, 8.0, (30.0, 0.0), (2.0, 0.0), R_AV, R_PED, horizon_s=10.0) == NO_TTC_S
    )
