"""Time-to-collision between two spheres (the paper's eqs. 1-15): worked examples and properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from v2v_controller.ttc import (
    AV_RADIUS_M,
    NO_TTC_S,
    PEDESTRIAN_RADIUS_M,
    time_to_collision,
    time_to_collision_many,
)

# --------------------------------------------------------------------------------------------------
# Constants


def test_no_ttc_is_the_papers_10000_s() -> None:
    assert NO_TTC_S == 10000.0


def test_av_radius_is_7_3_ft() -> None:
    assert pytest.approx(7.3 * 0.3048, rel=0, abs=1e-12) == AV_RADIUS_M
    assert pytest.approx(2.22504, abs=1e-9) == AV_RADIUS_M


def test_pedestrian_radius_is_5_ft() -> None:
    assert pytest.approx(5 * 0.3048, rel=0, abs=1e-12) == PEDESTRIAN_RADIUS_M
    assert pytest.approx(1.524, abs=1e-9) == PEDESTRIAN_RADIUS_M


# --------------------------------------------------------------------------------------------------
# Worked examples. AV radius 2, pedestrian radius 1 (R_r = 3) unless stated.

# (id, x_av, v_av, x_ped, v_ped, expected "tau_plus", expected "zero")
WORKED = [
    # Head-on along x: X=(50,0), v=(-10,0): a=100, b=-500, c=2491, D=900 -> tau = (500 -+ 30)/100.
    pytest.param((0, 0), (10, 0), (50, 0), (0, 0), 4.7, 4.7, id="head-on-both-roots-positive"),
    # Perpendicular crossing, centres would meet at (50, 0) at t=5: X=(50,-5), v=(-10,1):
    # a=101, b=-505, c=2516, D=909 -> tau- = (505 - sqrt(909)) / 101 (contact before the centres meet).
    pytest.param(
        (0, 0),
        (10, 0),
        (50, -5),
        (0, 1),
        (505 - math.sqrt(909)) / 101,
        (505 - math.sqrt(909)) / 101,
        id="perpendicular-crossing",
    ),
    # Miss: closest approach 10 m > R_r = 3: a=100, b=-500, c=2591, D=-9100 < 0 (eq. 11).
    pytest.param((0, 0), (10, 0), (50, 10), (0, 0), NO_TTC_S, NO_TTC_S, id="miss-negative-discriminant"),
    # Moving apart: X=(-50,0), v=(-10,0): b=+500, roots -5.3 and -4.7 (eq. 12).
    pytest.param(
        (0, 0), (10, 0), (-50, 0), (0, 0), NO_TTC_S, NO_TTC_S, id="moving-apart-both-roots-negative"
    ),
    # Exactly touching (|X| = R_r, c = 0) and approaching: roots 0 and 0.6 (eq. 13).
    pytest.param((0, 0), (10, 0), (3, 0), (0, 0), 0.0, 0.0, id="touching-approaching"),
    # Exactly touching and separating: roots -0.6 and 0 -> still a root at 0 (eq. 13).
    pytest.param((0, 0), (-10, 0), (3, 0), (0, 0), 0.0, 0.0, id="touching-separating"),
    # Overlapping now: X=(1,0), v=(-10,0): a=100, b=-10, c=-8, D=900 -> roots -0.2, 0.4 (eq. 14).
    pytest.param((0, 0), (10, 0), (1, 0), (0, 0), 0.4, 0.0, id="overlapping"),
    # Equal velocities: a = 0 (eq. 11).
    pytest.param((0, 0), (10, 0), (50, 0), (10, 0), NO_TTC_S, NO_TTC_S, id="equal-velocities"),
    # Equal velocities while overlapping: a = 0 still wins.
    pytest.param((0, 0), (3, 4), (1, 0), (3, 4), NO_TTC_S, NO_TTC_S, id="equal-velocities-overlapping"),
    # Both static.
    pytest.param((0, 0), (0, 0), (50, 0), (0, 0), NO_TTC_S, NO_TTC_S, id="both-static"),
    # Pedestrian walking into a stopped AV: X=(0,10), v=(0,-2): a=4, b=-20, c=91, D=36 -> (20-6)/4.
    pytest.param((0, 0), (0, 0), (0, 10), (0, -2), 3.5, 3.5, id="pedestrian-walks-into-stopped-av"),
    # Same geometry translated far away and with both moving: only relative quantities matter.
    pytest.param((1000, -300), (5, 5), (1050, -300), (-5, 5), 4.7, 4.7, id="relative-motion-only"),
]


@pytest.mark.parametrize(("x_av", "v_av", "x_ped", "v_ped", "expected", "_zero"), WORKED)
def test_worked_examples_tau_plus(x_av, v_av, x_ped, v_ped, expected, _zero) -> None:
    got = time_to_collision(x_av, v_av, x_ped, v_ped, 2.0, 1.0)
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(("x_av", "v_av", "x_ped", "v_ped", "_tau_plus", "expected"), WORKED)
def test_worked_examples_overlap_zero(x_av, v_av, x_ped, v_ped, _tau_plus, expected) -> None:
    got = time_to_collision(x_av, v_av, x_ped, v_ped, 2.0, 1.0, overlap="zero")
    assert got == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_worked_examples_vectorised() -> None:
    rows = [p.values for p in WORKED]
    x_av = np.array([r[0] for r in rows], dtype=float)
    v_av = np.array([r[1] for r in rows], dtype=float)
    x_ped = np.array([r[2] for r in rows], dtype=float)
    v_ped = np.array([r[3] for r in rows], dtype=float)
    for overlap, column in (("tau_plus", 4), ("zero", 5)):
        got = time_to_collision_many(x_av, v_av, x_ped, v_ped, 2.0, 1.0, overlap=overlap)
        assert got.shape == (len(rows),)
        np.testing.assert_allclose(got, [r[column] for r in rows], rtol=1e-12, atol=1e-12)


def test_default_radii_are_the_papers() -> None:
    # Head-on, 50 m apart, 10 m/s closing: contact when the gap equals the sum of the radii.
    expected = (50.0 - AV_RADIUS_M - PEDESTRIAN_RADIUS_M) / 10.0
    assert time_to_collision((0, 0), (10, 0), (50, 0), (0, 0)) == pytest.approx(expected, rel=1e-12)


def test_head_on_ttc_is_gap_over_closing_speed() -> None:
    # 4.7 s = (50 - 3) / 10: the classical 1-D TTC.
    assert time_to_collision((0, 0), (10, 0), (50, 0), (0, 0), 2.0, 1.0) == pytest.approx((50 - 3) / 10)


def test_grazing_contact_counts() -> None:
    # Closest approach exactly R_r = 3: D = 0, the double root is the TTC.
    # X=(50,3), v=(-10,0): a=100, b=-500, c=2500, D=0 -> tau = 5.
    assert time_to_collision((0, 0), (10, 0), (50, 3), (0, 0), 2.0, 1.0) == pytest.approx(5.0)


def test_vectorised_broadcasts_one_av_against_many_pedestrians() -> None:
    peds = np.array([[50.0, 0.0], [50.0, 10.0], [-50.0, 0.0], [1.0, 0.0]])
    got = time_to_collision_many(
        (0.0, 0.0), (10.0, 0.0), peds, (0.0, 0.0), 2.0, np.array([1.0, 1.0, 1.0, 1.0])
    )
    np.testing.assert_allclose(got, [4.7, NO_TTC_S, NO_TTC_S, 0.4], rtol=1e-12)


def test_vectorised_per_pair_radii() -> None:
    peds = np.array([[50.0, 0.0], [50.0, 0.0]])
    got = time_to_collision_many(
        np.zeros((2, 2)), [[10.0, 0.0]] * 2, peds, np.zeros((2, 2)), [2.0, 4.0], [1.0, 1.0]
    )
    np.testing.assert_allclose(got, [4.7, 4.5], rtol=1e-12)


# --------------------------------------------------------------------------------------------------
# Properties

coord = st.floats(-200.0, 200.0, allow_nan=False, allow_infinity=False)
speed = st.floats(-40.0, 40.0, allow_nan=False, allow_infinity=False)
radius = st.floats(0.1, 5.0, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord)
velocity = st.tuples(speed, speed)
overlaps = st.sampled_from(["tau_plus", "zero"])


@st.composite
def collision_scenes(draw):
    """A scene on a collision course: relative velocity v, and the spheres touch at time T > 0."""
    x_av = draw(point)
    v_av = draw(velocity)
    r_av, r_ped = draw(radius), draw(radius)
    v = draw(velocity)
    assume(v[0] * v[0] + v[1] * v[1] > 1e-2)
    t_contact = draw(st.floats(0.05, 20.0))
    phi = draw(st.floats(-math.pi, math.pi))
    r_r = r_av + r_ped
    rel_x = (r_r * math.cos(phi) - v[0] * t_contact, r_r * math.sin(phi) - v[1] * t_contact)
    x_ped = (x_av[0] + rel_x[0], x_av[1] + rel_x[1])
    v_ped = (v_av[0] + v[0], v_av[1] + v[1])
    return x_av, v_av, x_ped, v_ped, r_av, r_ped


random_scenes = st.tuples(point, velocity, point, velocity, radius, radius)
scenes = st.one_of(random_scenes, collision_scenes())


def _quadratic(x_av, v_av, x_ped, v_ped, r_av, r_ped):
    rx, ry = x_ped[0] - x_av[0], x_ped[1] - x_av[1]
    vx, vy = v_ped[0] - v_av[0], v_ped[1] - v_av[1]
    r_r = r_av + r_ped
    a = vx * vx + vy * vy
    b = rx * vx + ry * vy
    c = rx * rx + ry * ry - r_r * r_r
    return a, b, c, b * b - a * c


def _well_conditioned(x_av, v_av, x_ped, v_ped, r_av, r_ped) -> bool:
    """Away from the case boundaries (a ~ 0, D ~ 0, a root ~ 0), where rounding may flip the case."""
    a, b, c, d = _quadratic(x_av, v_av, x_ped, v_ped, r_av, r_ped)
    if a < 1e-2:
        return False
    if abs(d) <= 1e-6 * (b * b + abs(a * c)) + 1e-9:
        return False
    if abs(c) <= 1e-6 * ((r_av + r_ped) ** 2 + abs(b)) + 1e-9:
        return False
    if d > 0:
        root = math.sqrt(d)
        for tau in ((-b - root) / a, (-b + root) / a):
            if abs(tau) < 1e-6:
                return False
    return True


def _rotate(p, angle):
    c, s = math.cos(angle), math.sin(angle)
    return (c * p[0] - s * p[1], s * p[0] + c * p[1])


def _same_ttc(t1: float, t2: float) -> bool:
    if t1 == NO_TTC_S or t2 == NO_TTC_S:
        return t1 == t2
    return math.isclose(t1, t2, rel_tol=1e-6, abs_tol=1e-7)


@settings(max_examples=300, deadline=None)
@given(scenes, overlaps)
def test_result_is_no_ttc_or_non_negative(scene, overlap) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = scene
    ttc = time_to_collision(x_av, v_av, x_ped, v_ped, r_av, r_ped, overlap)
    assert math.isfinite(ttc)
    assert ttc == NO_TTC_S or ttc >= 0.0


@settings(max_examples=200, deadline=None)
@given(scenes, point, st.floats(-math.pi, math.pi), overlaps)
def test_invariant_under_translation_and_rotation(scene, shift, angle, overlap) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = scene
    assume(_well_conditioned(x_av, v_av, x_ped, v_ped, r_av, r_ped))
    base = time_to_collision(x_av, v_av, x_ped, v_ped, r_av, r_ped, overlap)

    def move(p):
        q = _rotate(p, angle)
        return (q[0] + shift[0], q[1] + shift[1])

    moved = time_to_collision(
        move(x_av), _rotate(v_av, angle), move(x_ped), _rotate(v_ped, angle), r_av, r_ped, overlap
    )
    assert _same_ttc(base, moved), (base, moved)


@settings(max_examples=200, deadline=None)
@given(collision_scenes(), st.floats(0.1, 10.0), overlaps)
def test_scaling_velocities_divides_ttc(scene, k, overlap) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = scene
    assume(_well_conditioned(x_av, v_av, x_ped, v_ped, r_av, r_ped))
    base = time_to_collision(x_av, v_av, x_ped, v_ped, r_av, r_ped, overlap)
    assume(base * max(1.0, 1.0 / k) < NO_TTC_S / 2)  # a finite TTC, and still below the stand-in
    scaled = time_to_collision(
        x_av, (k * v_av[0], k * v_av[1]), x_ped, (k * v_ped[0], k * v_ped[1]), r_av, r_ped, overlap
    )
    assert scaled == pytest.approx(base / k, rel=1e-6, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(collision_scenes())
def test_spheres_touch_at_the_ttc(scene) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = scene
    c = _quadratic(x_av, v_av, x_ped, v_ped, r_av, r_ped)[2]
    assume(c > 1e-6)  # apart now
    ttc = time_to_collision(x_av, v_av, x_ped, v_ped, r_av, r_ped)
    assume(0.0 < ttc < NO_TTC_S)
    rx, ry = x_ped[0] - x_av[0], x_ped[1] - x_av[1]
    vx, vy = v_ped[0] - v_av[0], v_ped[1] - v_av[1]
    gap = math.hypot(rx + vx * ttc, ry + vy * ttc)
    assert gap == pytest.approx(r_av + r_ped, rel=1e-6)
    # ... and that is the first contact: the spheres are apart just before it.
    before = 0.999 * ttc
    assert math.hypot(rx + vx * before, ry + vy * before) >= (r_av + r_ped) * (1 - 1e-9)


@settings(max_examples=200, deadline=None)
@given(random_scenes)
def test_no_ttc_means_the_spheres_never_touch_in_future(scene) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = scene
    assume(_well_conditioned(x_av, v_av, x_ped, v_ped, r_av, r_ped))
    ttc = time_to_collision(x_av, v_av, x_ped, v_ped, r_av, r_ped)
    assume(ttc == NO_TTC_S)
    rx, ry = x_ped[0] - x_av[0], x_ped[1] - x_av[1]
    vx, vy = v_ped[0] - v_av[0], v_ped[1] - v_av[1]
    # Closest approach over t >= 0 stays outside R_r.
    a = vx * vx + vy * vy
    t_star = max(0.0, -(rx * vx + ry * vy) / a)
    closest = math.hypot(rx + vx * t_star, ry + vy * t_star)
    assert closest > (r_av + r_ped) * (1 - 1e-9)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(scenes, min_size=1, max_size=20),
    overlaps,
)
def test_vectorised_agrees_with_scalar(rows, overlap) -> None:
    x_av = np.array([r[0] for r in rows])
    v_av = np.array([r[1] for r in rows])
    x_ped = np.array([r[2] for r in rows])
    v_ped = np.array([r[3] for r in rows])
    r_av = np.array([r[4] for r in rows])
    r_ped = np.array([r[5] for r in rows])
    many = time_to_collision_many(x_av, v_av, x_ped, v_ped, r_av, r_ped, overlap)
    one = [time_to_collision(*r, overlap) for r in rows]
    assert many.shape == (len(rows),)
    np.testing.assert_allclose(many, one, rtol=1e-9, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(collision_scenes(), overlaps)
def test_collision_course_has_a_finite_ttc(scene, overlap) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = scene
    a, b, c, d = _quadratic(*scene)
    assume(c > 1e-6 and d > 1e-6 * (b * b + abs(a * c)))
    ttc = time_to_collision(x_av, v_av, x_ped, v_ped, r_av, r_ped, overlap)
    assert 0.0 < ttc < NO_TTC_S
    assert ttc == pytest.approx((-b - math.sqrt(d)) / a, rel=1e-9)  # eq. 15: the earlier root


def test_av_radius_rule_takes_half_the_av_length() -> None:
    from v2v_controller.controller import TTCConfig

    assert TTCConfig().av_radius_for(8.5) == pytest.approx(7.3 * 0.3048)  # the paper's fixed RX8 sphere
    assert TTCConfig(av_radius_rule="half_length").av_radius_for(8.5) == 4.25
    assert TTCConfig(av_radius_rule="half_length").av_radius_for(4.45) == pytest.approx(2.225)
    # A pedestrian walking into a slow truck's path: off the RX8 sphere's course, on the truck's.
    from v2v_controller.ttc import time_to_collision

    centre, v_av = (813.36, 5.49), (-1.32, 0.0)
    ped, v_ped = (800.0, -1.58), (0.0, 1.2192)
    assert time_to_collision(centre, v_av, ped, v_ped, 2.225) == 10000.0
    assert time_to_collision(centre, v_av, ped, v_ped, 4.25) < 10.0
