"""Follower (rear-end) measures on constructed cases with known answers: the pure formulas, a
braking episode integrated in closed form, and SUMO's follower gap checked against positions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenarios.density.metrics import DensityMetrics
from v2v_controller.collision import Contact
from v2v_controller.surrogate import FollowerWatch, drac_mps2, following_ttc_s


def test_following_ttc_and_drac_formulas() -> None:
    # 20 m behind, closing at 10 m/s: 2 s to contact; 10^2 / (2 * 20) = 2.5 m/s^2 to avoid it.
    assert following_ttc_s(20.0, 20.0, 10.0) == pytest.approx(2.0)
    assert drac_mps2(20.0, 20.0, 10.0) == pytest.approx(2.5)
    # Not closing in: no TTC, no deceleration needed.
    assert following_ttc_s(20.0, 10.0, 10.0) == math.inf
    assert drac_mps2(20.0, 9.0, 10.0) == 0.0
    # Touching: TTC 0, DRAC infinite.
    assert following_ttc_s(0.0, 5.0, 10.0) == 0.0
    assert drac_mps2(-0.1, 5.0, 10.0) == math.inf


def _episode(gap0_m: float, dt_s: float = 0.001) -> FollowerWatch:
    """Leader brakes from 20 m/s at 8 m/s^2 at t = 0; the follower, at 20 m/s and gap0_m behind,
    reacts after 1 s and brakes at 4.5 m/s^2 (both to rest)."""
    watch = FollowerWatch("leader", 0.0)
    for t in np.arange(0.0, 8.0, dt_s):
        v_l = max(0.0, 20.0 - 8.0 * t)
        x_l = 25.0 if t >= 2.5 else 20.0 * t - 4.0 * t * t
        tb = max(0.0, t - 1.0)
        v_f = max(0.0, 20.0 - 4.5 * tb) if t >= 1.0 else 20.0
        x_f = 20.0 * min(t, 1.0) + (20.0 * min(tb, 20 / 4.5) - 2.25 * min(tb, 20 / 4.5) ** 2)
        watch.observe("follower", gap0_m + x_l - x_f, v_f, v_l)
    return watch


def test_episode_with_known_minimum_gap_and_peak_drac() -> None:
    # Leader stops in 25 m; follower needs 20 m (reaction) + 20^2 / 9 = 44.44 m: the gap closes by
    # 39.44 m and is smallest when the follower stops (the leader is already at rest).
    watch = _episode(50.0)
    assert watch.min_gap_m == pytest.approx(50.0 + 25.0 - 20.0 - 400.0 / 9.0, abs=1e-3)
    # The largest DRAC: maximise (v_f - v_l)^2 / (2 g) over the closed-form trajectories.
    t = np.arange(0.0, 8.0, 0.001)
    v_l = np.maximum(0.0, 20.0 - 8.0 * t)
    x_l = np.where(t >= 2.5, 25.0, 20.0 * t - 4.0 * t * t)
    tb = np.clip(t - 1.0, 0.0, 20 / 4.5)
    v_f = np.where(t >= 1.0, np.maximum(0.0, 20.0 - 4.5 * tb), 20.0)
    x_f = 20.0 * np.minimum(t, 1.0) + 20.0 * tb - 2.25 * tb * tb
    gap = 50.0 + x_l - x_f
    closing = v_f - v_l
    with np.errstate(divide="ignore", invalid="ignore"):
        drac = np.where(closing > 0, closing**2 / (2 * gap), 0.0)
        ttc = np.where(closing > 0, gap / closing, np.inf)
    assert watch.max_drac_mps2 == pytest.approx(np.max(drac), rel=1e-9)
    assert watch.min_ttc_s == pytest.approx(np.min(ttc), rel=1e-9)
    assert watch.conflict(1.5, 3.35) == (watch.min_ttc_s <= 1.5 or watch.max_drac_mps2 > 3.35)


def test_an_episode_that_ends_in_a_crash() -> None:
    # 10 m is too short: the gap reaches 0 (a rear-end collision), TTC 0, DRAC infinite.
    watch = _episode(10.0)
    assert watch.min_gap_m < 0.0
    assert watch.min_ttc_s == 0.0
    assert watch.max_drac_mps2 == math.inf
    assert watch.conflict(1.5, 3.35)


def _metrics() -> DensityMetrics:
    return DensityMetrics(
        av_ids=frozenset({"av"}),
        ped_ids=frozenset({"p"}),
        step_s=0.02,
        ttc_max_s=10.0,
        conflict_ttc_s=1.5,
        av_radius_m=2.2,
        ped_radius_m=1.5,
        follow_window_s=1.0,
        rear_ttc_s=1.5,
        rear_drac_mps2=3.35,
    )


def test_episodes_window_and_rates() -> None:
    metrics = _metrics()
    metrics.brake_started("av", 10.0)
    assert metrics.watched_leaders(10.0) == ["av"]
    metrics.follower("av", "f", 20.0, 20.0, 10.0)  # TTC 2 s, DRAC 2.5: no conflict yet
    metrics.brake_released("av", 11.0)
    assert metrics.watched_leaders(12.0) == ["av"]  # 1 s window after the release
    metrics.follower("av", "f", 8.0, 18.0, 10.0)  # TTC 1 s: a conflict
    assert metrics.watched_leaders(12.02) == []
    row = metrics.row()
    assert row["brake_episodes"] == 1 and row["followed_episodes"] == 1
    assert row["follower_min_gap_m"] == 8.0
    assert row["follower_min_ttc_s"] == pytest.approx(1.0)
    assert row["follower_max_drac_mps2"] == pytest.approx(64.0 / 16.0)
    assert row["rear_end_conflicts"] == 1 and row["rear_end_conflict_rate"] == 1.0


def test_contacts_classified_and_counted_once() -> None:
    metrics = _metrics()
    metrics.roles.update(av="av", h1="plain", h2="plain", h3="equipped", h4="plain")
    # The pedestrian walks into the AV at rest; the same pair touching again later, moving, stays
    # the standstill contact it began as.
    metrics.footprint_contacts([Contact(5.00, "av", "p", 0.0)])
    metrics.footprint_contacts([Contact(7.00, "av", "p", 3.0)])
    # A human hits the pedestrian at speed; another touches it standing; a parked car (no role)
    # is not counted.
    metrics.footprint_contacts([Contact(6.00, "h3", "p", 8.0), Contact(6.0, "h4", "p", 0.0)])
    metrics.footprint_contacts([Contact(6.00, "parked0_s0", "p", 0.0)])
    # SUMO: two humans touch (reported twice: one rear-end collision), and it saw h3's contact
    # and one with h1 that our footprints did not find.
    metrics.sumo_contacts(6.00, [("h1", "h2"), ("h3", "p"), ("h1", "p")])
    metrics.sumo_contacts(6.02, [("h1", "h2")])
    pair = metrics.pairs[("av", "p")]
    assert pair.standstill_contact and math.isnan(pair.collision_s)
    row = metrics.row()
    assert row["collisions"] == 0 and row["standstill_contacts"] == 1
    assert row["rear_end_collisions"] == 1
    assert row["human_ped_contacts"] == 2 and row["human_ped_collisions"] == 1
    # Disagreements: (av, p) and (h4, p) ours only, (h1, p) SUMO's only.
    assert row["sumo_av_ped_contacts"] == 0 and row["sumo_disagreements"] == 3


def test_a_moving_av_contact_is_a_collision_with_its_impact_speed() -> None:
    metrics = _metrics()
    metrics.roles["av"] = "av"
    metrics.footprint_contacts([Contact(5.0, "av", "p", 6.5)])
    metrics.sumo_contacts(5.04, [("av", "p")])
    pair = metrics.pairs[("av", "p")]
    assert pair.collision_s == 5.0 and pair.impact_speed_mps == 6.5 and not pair.standstill_contact
    row = metrics.row()
    assert row["collisions"] == 1 and row["impact_speed_max_mps"] == 6.5
    assert row["sumo_av_ped_contacts"] == 1 and row["sumo_disagreements"] == 0
    encounter = [e for e in metrics.events() if e["kind"] == "encounter"]
    assert encounter[0]["sumo_collision"] is True
