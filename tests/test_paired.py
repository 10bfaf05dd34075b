"""Paired comparisons (analysis.paired) on planted data with known answers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.aggregate import wilson_ci
from analysis.paired import (
    Difference,
    mcnemar_exact,
    minimum_detectable_difference,
    newcombe_interval,
    pair_outcomes,
    paired_bootstrap_difference,
)


def test_mcnemar_exact_is_the_binomial_tail_of_the_discordant_pairs() -> None:
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(5, 0) == pytest.approx(2 * 0.5**5)  # 0.0625
    assert mcnemar_exact(1, 9) == pytest.approx(2 * (1 + 10) / 2**10)  # 0.0215
    assert mcnemar_exact(9, 1) == mcnemar_exact(1, 9)
    assert mcnemar_exact(10, 10) == 1.0


def test_units_pair_on_their_keys_and_a_missing_unit_had_no_event() -> None:
    a = pd.DataFrame(
        {"seed": [1, 1, 1, 2, 2], "av": ["x", "y", "z", "x", "y"], "ped": ["p", "p", "q", "p", "q"],
         "hit": [True, True, False, False, True]}
    )  # fmt: skip
    b = pd.DataFrame(
        {"seed": [1, 1, 2, 2, 2], "av": ["x", "y", "x", "y", "w"], "ped": ["p", "p", "p", "q", "q"],
         "hit": [True, False, False, False, True]}
    )  # fmt: skip
    pairs = pair_outcomes(a, b, ["seed", "av", "ped"], "hit")
    # Units: (1,x,p) both; (1,y,p) A only; (1,z,q) A-side only, no event: neither;
    # (2,x,p) neither; (2,y,q) A only; (2,w,q) B-side only, with the event: B only.
    assert pairs == (6, 2, 1, 1, 2)


def test_newcombes_worked_example() -> None:
    """Newcombe (1998), Statistics in Medicine 17:873, example (a): 56/70 against 48/80, method 10:
    0.2000 [0.0524, 0.3339]."""
    d = newcombe_interval(56, 70, 48, 80)
    assert d.difference == pytest.approx(0.2)
    assert d.low == pytest.approx(0.0524, abs=5e-5) and d.high == pytest.approx(0.3339, abs=5e-5)


def test_wilson_interval_solves_its_quadratic() -> None:
    """The Wilson bounds are the roots p of (p_hat - p)^2 = z^2 p (1 - p) / n."""
    events, trials, z = 7, 50, 1.959963984540054
    _, low, high = wilson_ci(events, trials)
    for p in (low, high):
        assert (events / trials - p) ** 2 == pytest.approx(z * z * p * (1 - p) / trials, rel=1e-9)


def test_a_constant_paired_shift_has_no_sampling_spread() -> None:
    """Every run: 10 trials each side, A one event more than B: the difference is 0.1 in every
    resample, so its interval is [0.1, 0.1]; two independent Wilson intervals of the same counts
    are wide."""
    rng = np.random.default_rng(1)
    events_b = np.array([0, 2, 1, 3, 0, 1, 2, 0])
    trials = np.full(8, 10)
    d = paired_bootstrap_difference(events_b + 1, trials, events_b, trials, rng)
    assert d == pytest.approx((0.1, 0.1, 0.1))
    independent = newcombe_interval(int(events_b.sum()) + 8, 80, int(events_b.sum()), 80)
    assert independent.high - independent.low > 0.15


def test_the_paired_interval_covers_a_planted_difference() -> None:
    """400 runs of 30 encounters; B collides with p = 0.05, A on the same encounters plus one more
    each with p = 0.02: the true difference is 0.02 x 0.95 = 0.019. The interval covers it, and is
    narrower than the independent one."""
    rng = np.random.default_rng(7)
    shared = rng.random((400, 30)) < 0.05
    extra = (rng.random((400, 30)) < 0.02) & ~shared
    events_b = shared.sum(axis=1)
    events_a = (shared | extra).sum(axis=1)
    trials = np.full(400, 30)
    paired = paired_bootstrap_difference(events_a, trials, events_b, trials, np.random.default_rng(3))
    assert paired.low < 0.019 < paired.high
    independent = newcombe_interval(int(events_a.sum()), 12000, int(events_b.sum()), 12000)
    assert paired.high - paired.low < 0.6 * (independent.high - independent.low)


def test_minimum_detectable_difference_from_the_standard_error() -> None:
    # A 95 % interval of half-width 1.96 x 0.01: SE 0.01, MDD (1.96 + 0.84) x 0.01.
    interval = Difference(0.0, -1.959963984540054 * 0.01, 1.959963984540054 * 0.01)
    assert minimum_detectable_difference(interval) == pytest.approx(0.028016, abs=1e-6)
    assert math.isnan(minimum_detectable_difference(Difference(0.0, math.nan, math.nan)))


def test_mismatched_runs_are_refused() -> None:
    with pytest.raises(ValueError, match="matched run"):
        paired_bootstrap_difference(np.ones(3), np.ones(3), np.ones(2), np.ones(2), np.random.default_rng(0))


def test_strata_keep_the_designs_mix() -> None:
    """Two speeds, four identical seeds each: 0/20 against 0/20 and 0/10 against 5/10. Resampled
    within speed, every resample gives the pooled -20/120 exactly; resampled across speeds the mix
    of speeds changes and the interval widens."""
    ea = np.array([0, 0, 0, 0, 0, 0, 0, 0])
    ta = np.array([20, 20, 20, 20, 10, 10, 10, 10])
    eb = np.array([0, 0, 0, 0, 5, 5, 5, 5])
    speeds = np.array([20, 20, 20, 20, 50, 50, 50, 50])
    within = paired_bootstrap_difference(ea, ta, eb, ta, np.random.default_rng(0), strata=speeds)
    assert within == pytest.approx((-20 / 120, -20 / 120, -20 / 120))
    across = paired_bootstrap_difference(ea, ta, eb, ta, np.random.default_rng(0))
    assert across.high - across.low > 0.2


def test_clopper_pearson_known_values() -> None:
    from analysis.paired import clopper_pearson

    assert clopper_pearson(0, 1) == pytest.approx((0.0, 0.975), abs=1e-9)
    assert clopper_pearson(1, 1) == pytest.approx((0.025, 1.0), abs=1e-9)
    assert clopper_pearson(5, 10) == pytest.approx((0.18709, 0.81291), abs=1e-5)
    assert clopper_pearson(0, 10) == pytest.approx((0.0, 1 - 0.025 ** (1 / 10)), abs=1e-9)


def test_one_discordant_pair_resolves_nothing() -> None:
    """1 against 0 discordant pairs in 1169: the exact interval of the difference is
    1/1169 x (2 x [0.025, 1] - 1) = [-0.081, +0.086] points: it contains 0."""
    from analysis.paired import mcnemar_detectable_difference, mcnemar_difference

    d = mcnemar_difference(1, 0, 1169)
    assert d.difference == pytest.approx(1 / 1169)
    assert d.low == pytest.approx(-0.95 / 1169) and d.high == pytest.approx(1 / 1169)
    assert d.low < 0 < d.high
    assert mcnemar_difference(0, 0, 100) == (0.0, 0.0, 0.0)
    # k = (1.95996 + 0.84162)^2 = 7.8489; one background discordant pair: Delta n solves
    # x^2 = k (1 + x), x = (k + sqrt(k^2 + 4k)) / 2 = 8.746, so Delta = 8.746 / 1169 = 0.75 points
    # (about 9 discordant pairs: an exact test needs 6 of 6 one way for p < 0.05).
    k = (1.959963984540054 + 0.8416212335729143) ** 2
    assert mcnemar_detectable_difference(1, 0, 1169) == pytest.approx(
        (k + math.sqrt(k * k + 4 * k)) / 2 / 1169
    )
    assert mcnemar_detectable_difference(1, 0, 1169) == pytest.approx(0.00748, abs=1e-5)
    # None observed: 3 background pairs (the rule of three).
    assert mcnemar_detectable_difference(0, 0, 300) == pytest.approx(
        (k + math.sqrt(k * k + 12 * k)) / 2 / 300
    )


def test_no_units_on_either_side_are_no_pairs() -> None:
    empty = pd.DataFrame({"k": pd.Series([], dtype="string[pyarrow]"), "hit": pd.Series([], dtype=bool)})
    assert pair_outcomes(empty, empty, ["k"], "hit") == (0, 0, 0, 0, 0)


def test_the_exact_test_holds_where_the_binomial_coefficient_overflows() -> None:
    """math.comb(3000, 1500) is ~1e901, past a float: the tail still comes out. The median of
    Binomial(3000, 1/2) has P(X <= 1499) = (1 - P(X = 1500)) / 2, P(X = 1500) = C(3000, 1500) /
    2^3000 ~ sqrt(2 / (pi 3000)) = 0.014567 (Stirling), so McNemar's p for 1,499 against 1,501 is
    twice that tail."""
    stirling = (1 - math.sqrt(2 / (math.pi * 3000))) / 2
    assert mcnemar_exact(1499, 1501) == pytest.approx(2 * stirling, rel=1e-4)
    assert mcnemar_exact(0, 10) == pytest.approx(2 * 0.5**10)


def test_valid_paired_bounds_known_values() -> None:
    """Bonferroni over two Clopper-Pearson intervals at 97.5 %: values from scipy.stats.beta's
    quantiles (Beta(x, n - x + 1) at 1.25 %, Beta(x + 1, n - x) at 98.75 %), computed apart; with no
    discordant pair the closed form 1 - 0.0125^(1/n)."""
    from analysis.paired import paired_difference_bounds

    for (b, c, n), (low, high) in {
        (1, 4, 18): (-0.5091325791156348, 0.25378484400738555),
        (0, 2, 18): (-0.3808803717442085, 0.20657060240561265),
        (1, 0, 1169): (-0.0037307485910467284, 0.0054459022322148835),
        (12, 3, 2000): (-0.002057223482268232, 0.010924220708166954),
    }.items():
        d = paired_difference_bounds(b, c, n)
        assert d.difference == pytest.approx((b - c) / n)
        assert (d.low, d.high) == pytest.approx((low, high), abs=1e-9)
    edge = 1 - 0.0125 ** (1 / 1000)
    assert paired_difference_bounds(0, 0, 1000) == pytest.approx((0.0, -edge, edge), abs=1e-12)
    assert all(math.isnan(x) for x in paired_difference_bounds(0, 0, 0))


def test_valid_paired_bounds_cover_a_planted_difference() -> None:
    """Coverage, planted: p_b = 0.4 %, p_c = 0.1 % (a true difference of +0.3 points) over 1,500
    pairs, 400 simulated sweeps: the bounds hold in at least 95 % of them (they are conservative);
    the conditional exact interval, given as a contrast, is not built to."""
    from analysis.paired import paired_difference_bounds

    rng = np.random.default_rng(15)
    draws = rng.multinomial(1500, [0.004, 0.001, 0.995], size=400)
    covered = [
        (d := paired_difference_bounds(int(b), int(c), 1500)).low <= 0.003 <= d.high for b, c, _ in draws
    ]
    assert np.mean(covered) >= 0.95


def test_pilot_sizing_to_a_width() -> None:
    """Jeffreys planning values (x + 1/2) / (n + 1); the fewest pairs from which on the bounds at the
    expected counts are at most the width: with no discordance at all, 1 - 0.0125^(1/n) <= 0.25
    points needs n >= ln 0.0125 / ln 0.9975 = 1750.7, so 1,751."""
    from analysis.paired import paired_difference_bounds, pairs_for_width, pilot_discordance

    assert pilot_discordance(1, 0, 1169) == pytest.approx((1.5 / 1170, 0.5 / 1170))
    with pytest.raises(ValueError):
        pilot_discordance(3, 0, 2)
    assert pairs_for_width(0.0, 0.0, 0.005) == 1751
    p_b, p_c = pilot_discordance(0, 0, 1169)
    n = pairs_for_width(p_b, p_c, 0.005)
    at = paired_difference_bounds(round(n * p_b), round(n * p_c), n)
    before = paired_difference_bounds(round((n - 1) * p_b), round((n - 1) * p_c), n - 1)
    assert at.high - at.low <= 0.005 < before.high - before.low
    with pytest.raises(ValueError):
        pairs_for_width(0.5, 0.6, 0.005)
    # 1 + the largest n whose width is over 0.5 points, by a brute-force scan of n = 16..20,000 with
    # scipy.stats.beta's quantiles (computed apart). The width is not monotone: at p = 0.5 / 2001 it
    # is within the bar at n = 1,751 (0 expected pairs) but not from 2,001 (1 pair) to 2,544.
    assert pairs_for_width(0.5 / 2001, 0.5 / 2001, 0.005) == 2545
    assert pairs_for_width(0.5 / 421, 0.5 / 421, 0.005) == 4929
    assert pairs_for_width(1.5 / 1170, 1.5 / 1170, 0.005) == 5270
    assert pairs_for_width(1.5 / 1170, 0.5 / 1170, 0.005) == 3870
    # A reviewer's finds: round() takes halves to even (10050 x 0.01 rounds to 100, so the count
    # steps at 10,051, not 10,050), and each share's steps are checked, not a shared 128.
    assert pairs_for_width(0.01, 0.0, 0.005) == 10057


def test_mcnemar_power_closed_form_and_simulation() -> None:
    """All discordance one way (p_b = 0): the exact test rejects iff D >= 6 (2 x 2^-D < 0.05), so
    the power is P(Binomial(n, p_c) >= 6), in closed form. Two-way (p_b = 0.1 %, p_c = 0.6 %,
    2,000 pairs): a simulation of 4,000 sweeps through mcnemar_exact agrees within 2.5 points."""
    from analysis.paired import mcnemar_exact, mcnemar_power, pairs_for_power

    n, p = 1000, 0.005
    closed = 1 - sum(math.comb(n, k) * p**k * (1 - p) ** (n - k) for k in range(6))
    assert mcnemar_power(0.0, p, n) == pytest.approx(closed, abs=1e-12)
    draws = np.random.default_rng(15).multinomial(2000, [0.001, 0.006, 0.993], size=4000)
    simulated = np.mean([mcnemar_exact(int(b), int(c)) < 0.05 for b, c, _ in draws])
    assert mcnemar_power(0.001, 0.006, 2000) == pytest.approx(simulated, abs=0.025)
    assert mcnemar_power(0.003, 0.003, 500) < 0.05  # no difference: at most the test's size
    # The fewest pairs for 80 %: one-way at 0.5 %, P(Binomial(n, 0.005) >= 6) first reaches 0.8 at
    # the n the bisection finds (the power rises with n here: no ripple without a second share).
    n80 = pairs_for_power(0.0, 0.005)
    assert mcnemar_power(0.0, 0.005, n80) >= 0.8 > mcnemar_power(0.0, 0.005, n80 - 1)
    tail = 1 - sum(math.comb(n80, k) * 0.005**k * 0.995 ** (n80 - k) for k in range(6))
    assert tail >= 0.8
    assert pairs_for_power(0.002, 0.002) == 10_000_000  # equal shares: nothing to resolve


def test_sign_flip_p_known_answers() -> None:
    """k runs each one discordant pair the same way: the sum is k, and of the 2^k sign patterns
    only the two all-alike reach |k|: p = 2 / 2^k (McNemar's exact p for k against 0). Sums of
    odd many +-1 are odd, so |sum| >= 1 always: p = 1. Past 16 non-zero runs, counts are still
    exact (by convolution): +-1 differences give McNemar's binomial tail, and mixed sizes what
    the test enumerates itself over all 2^18 sign patterns. Fractions past 16 are Monte Carlo."""
    from analysis.paired import mcnemar_exact, sign_flip_p

    rng = np.random.default_rng(0)
    assert sign_flip_p(np.array([1, 1, 1, 1, 1, 1, 0, 0]), rng) == pytest.approx(2 / 64)
    assert sign_flip_p(np.array([0, -1, -1, -1, -1, 1]), rng) == pytest.approx(12 / 32)  # = McNemar 1 vs 4
    assert sign_flip_p(np.array([1, 1, -1]), rng) == 1.0
    assert sign_flip_p(np.array([0, 0]), rng) == 1.0
    # A run with 3 one way counts 3: [3, -1] flips to +-3 +-1, |sum| >= 2 in all four patterns.
    assert sign_flip_p(np.array([3, -1]), rng) == 1.0
    many = np.array([1] * 16 + [-1] * 4)  # 20 runs, each one pair: the exact tail is McNemar's
    assert sign_flip_p(many, rng) == pytest.approx(mcnemar_exact(16, 4), rel=1e-12)
    sizes = np.array([3, -1, 2, 2, -4, 1, 1, 5, -2, 1, 3, 1, -1, 2, 1, 1, 2, -3])  # 18 runs, sum 14
    patterns = 1 - 2 * ((np.arange(2**18)[:, None] >> np.arange(18)[None, :]) & 1)
    enumerated = np.mean(np.abs(patterns @ np.abs(sizes)) >= abs(int(sizes.sum())))
    assert sign_flip_p(sizes, rng) == pytest.approx(enumerated, rel=1e-12)
    fractions = np.array([1.5] * 14 + [-0.5] * 4)  # 18 non-whole: Monte Carlo near the enumeration
    exact = np.mean(np.abs(patterns @ np.abs(fractions)) >= abs(float(fractions.sum())) - 1e-9)
    assert sign_flip_p(fractions, rng) == pytest.approx(exact, abs=0.004)
