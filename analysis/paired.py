"""Paired comparisons of two strategies run on the same seeds (issue 15): the same traffic and the
same planned pedestrians meet both, so outcomes pair up, and the difference between strategies
is estimated far more tightly than two independent rates allow.

- `pair_outcomes`: per matched unit (e.g. a planned pedestrian and the AV that met it, in the
  runs of one seed), whether each strategy had the event; a unit only one strategy saw counts as
  no event for the other.
- `mcnemar_exact`: the exact two-sided McNemar test on the discordant pairs (a binomial test of b
  against c at one half).
- `paired_bootstrap_difference`: the difference of two pooled rates (events / trials) with a 95 %
  percentile interval from resampling matched runs (seeds), both strategies together.
- `paired_difference_bounds`: the same difference with an interval valid unconditionally
  (Bonferroni over the two discordant shares' exact intervals), which says whether the difference
  is bounded; `pilot_discordance` and `pairs_for_width` size a sweep from a pilot to a width.
- `sign_flip_p`: a run-level test of the same difference that allows for units within a run
  being alike.
- `newcombe_interval`: the interval of the same difference if the two were independent (Newcombe's
  hybrid score method from Wilson intervals), for comparison.
- `minimum_detectable_difference`: the smallest true difference a test at this size detects with
  80 % power, from the paired standard error.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pandas as pd

from analysis.aggregate import Z_95

Z_80 = 0.8416212335729143
"""The standard normal's 80 % quantile (80 % power)."""


class Pairs(NamedTuple):
    """Matched units: n in all; b with the event under A only, c under B only; both; neither."""

    n: int
    b: int
    c: int
    both: int
    neither: int


def paired_units(a: pd.DataFrame, b: pd.DataFrame, keys: list[str], event: str) -> pd.DataFrame:
    """The units of two strategies' tables on `keys`, one row each (an outer join: a unit missing
    from one side had no event there): the keys and booleans "a" and "b", whether each side had
    the event (`event`, a boolean column; a unit's rows on one side count if any has it)."""
    left = a[[*keys, event]].groupby(keys, as_index=False)[event].any()
    right = b[[*keys, event]].groupby(keys, as_index=False)[event].any()
    both = left.merge(right, on=keys, how="outer", suffixes=("_a", "_b"))
    return pd.DataFrame({
        **{key: both[key] for key in keys},
        "a": both[f"{event}_a"].fillna(False).astype(bool),
        "b": both[f"{event}_b"].fillna(False).astype(bool),
    })  # fmt: skip


def count_pairs(units: pd.DataFrame) -> Pairs:
    """The counts of `paired_units`' rows."""
    ea, eb = units["a"].to_numpy(dtype=bool), units["b"].to_numpy(dtype=bool)
    return Pairs(
        n=len(units),
        b=int((ea & ~eb).sum()),
        c=int((~ea & eb).sum()),
        both=int((ea & eb).sum()),
        neither=int((~ea & ~eb).sum()),
    )


def pair_outcomes(a: pd.DataFrame, b: pd.DataFrame, keys: list[str], event: str) -> Pairs:
    """Pair the units of two strategies' tables on `keys` (`paired_units`) and count them."""
    if a.empty and b.empty:
        return Pairs(0, 0, 0, 0, 0)
    return count_pairs(paired_units(a, b, keys, event))


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value (statsmodels): twice the smaller binomial tail of b (or c) in
    b + c trials at one half, at most 1 (1 when there are no discordant pairs)."""
    if b + c == 0:
        return 1.0
    from statsmodels.stats.contingency_tables import mcnemar

    return float(mcnemar([[0, b], [c, 0]], exact=True).pvalue)


class Difference(NamedTuple):
    """A difference of rates A - B with its 95 % interval [low, high]."""

    difference: float
    low: float
    high: float


def pooled_rate(events: np.ndarray, trials: np.ndarray) -> float:
    """Sum of events over sum of trials (NaN without trials)."""
    total = float(np.sum(trials))
    return float(np.sum(events)) / total if total > 0 else math.nan


def paired_bootstrap_difference(
    events_a: np.ndarray,
    trials_a: np.ndarray,
    events_b: np.ndarray,
    trials_b: np.ndarray,
    rng: np.random.Generator,
    *,
    resamples: int = 4000,
    strata: np.ndarray | None = None,
) -> Difference:
    """The pooled rate of A minus B over matched runs (row i of each array is one seed), with the
    95 % percentile interval of that difference over `resamples` resamplings of the runs (the same
    runs drawn for both strategies: the pairing is kept). With `strata` (one label per run, e.g.
    its speed), runs are resampled within their stratum, so every resample keeps the design's mix."""
    arrays = [np.asarray(x, dtype=float) for x in (events_a, trials_a, events_b, trials_b)]
    runs = len(arrays[0])
    if runs == 0 or any(len(x) != runs for x in arrays):
        raise ValueError("paired_bootstrap_difference: one row per matched run on every side")
    labels = np.zeros(runs) if strata is None else np.asarray(strata)
    if len(labels) != runs:
        raise ValueError("paired_bootstrap_difference: one stratum label per matched run")
    point = pooled_rate(arrays[0], arrays[1]) - pooled_rate(arrays[2], arrays[3])
    sums = [np.zeros(resamples) for _ in arrays]
    for label in sorted(set(labels.tolist())):
        rows = np.flatnonzero(labels == label)
        draws = rows[rng.integers(0, len(rows), size=(resamples, len(rows)))]
        for total, x in zip(sums, arrays, strict=True):
            total += x[draws].sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        diffs = sums[0] / sums[1] - sums[2] / sums[3]
    diffs = diffs[np.isfinite(diffs)]
    if not len(diffs):
        return Difference(point, math.nan, math.nan)
    low, high = np.percentile(diffs, [2.5, 97.5])
    return Difference(point, float(low), float(high))


def newcombe_interval(events_a: int, trials_a: int, events_b: int, trials_b: int) -> Difference:
    """The 95 % interval of p_A - p_B if the two samples were independent (Newcombe 1998, method 10:
    the hybrid score interval from the two Wilson intervals; statsmodels)."""
    from statsmodels.stats.proportion import confint_proportions_2indep

    low, high = confint_proportions_2indep(events_a, trials_a, events_b, trials_b, method="newcomb")
    return Difference(events_a / trials_a - events_b / trials_b, float(low), float(high))


def minimum_detectable_difference(interval: Difference) -> float:
    """The smallest true difference a two-sided 5 % test detects with 80 % power at this size:
    (z_97.5 + z_80) x the standard error, the standard error read from the 95 % interval's width."""
    if not (math.isfinite(interval.low) and math.isfinite(interval.high)):
        return math.nan
    standard_error = (interval.high - interval.low) / (2.0 * Z_95)
    return (Z_95 + Z_80) * standard_error


def clopper_pearson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a binomial proportion at `confidence` (95 %: 2.5 %
    each side; statsmodels' beta method)."""
    if trials == 0:
        return math.nan, math.nan
    from statsmodels.stats.proportion import proportion_confint

    low, high = proportion_confint(successes, trials, alpha=1.0 - confidence, method="beta")
    return float(low), float(high)


def paired_difference_bounds(b: int, c: int, n: int) -> Difference:
    """The difference of paired proportions (b - c) / n with a 95 % interval that holds whatever
    the discordance (unlike `mcnemar_difference`, which conditions on it): the two discordant
    shares p_b and p_c each get a Clopper-Pearson interval at 97.5 %, and by Bonferroni both hold
    together with at least 95 %, so p_b - p_c lies in [low_b - high_c, high_b - low_c]. With no
    discordant pair it is [-(1 - 0.0125^(1/n)), +(1 - 0.0125^(1/n))]: how far apart strategies
    that never disagreed in n pairs can still be. Conservative by construction (coverage >= 95 %)."""
    if n == 0:
        return Difference(math.nan, math.nan, math.nan)
    low_b, high_b = clopper_pearson(b, n, 0.975)
    low_c, high_c = clopper_pearson(c, n, 0.975)
    return Difference((b - c) / n, low_b - high_c, high_b - low_c)


@functools.lru_cache(maxsize=65536)
def _mcnemar_critical(d: int, alpha: float) -> int:
    """The largest k with mcnemar_exact(k, d - k) < alpha (-1 if none): with d discordant pairs the
    exact test rejects for b <= k or b >= d - k (it is symmetric; its p-value rises with k up to
    d / 2)."""
    from scipy import stats

    p = 2.0 * stats.binom.cdf(np.arange(d // 2 + 1), d, 0.5)
    return int(np.searchsorted(p, alpha, side="left")) - 1


def mcnemar_power(p_b: float, p_c: float, n: int, alpha: float = 0.05) -> float:
    """The probability that the exact two-sided McNemar test (`mcnemar_exact`) rejects at `alpha`
    over n pairs whose two discordant shares are p_b and p_c: the discordant count D is
    Binomial(n, p_b + p_c) and, given D, b is Binomial(D, p_b / (p_b + p_c)); summed exactly over
    D up to its mean + 12 standard deviations."""
    share = p_b + p_c
    if n <= 0 or share <= 0.0 or share > 1.0:
        return 0.0
    theta = p_b / share
    from scipy import stats

    # D beyond its mean + 12 standard deviations (+ 12) carries under 1e-15 of the probability.
    last = min(n, math.ceil(n * share + 12.0 * math.sqrt(n * share * (1.0 - share)) + 12.0))
    d = np.arange(last + 1)
    weights = stats.binom.pmf(d, n, share)
    k = np.array([_mcnemar_critical(int(x), alpha) for x in d])
    rejects = k >= 0
    d, k, weights = d[rejects], k[rejects], weights[rejects]
    # b <= k, or b >= d - k
    tails = stats.binom.cdf(k, d, theta) + stats.binom.sf(d - k - 1, d, theta)
    return min(1.0, float(np.sum(weights * tails)))


def _first_after(low: int, ok: Callable[[int], bool], max_pairs: int) -> int:
    """The first n > `low` with ok(n), `low` known not ok (or 0), ok taken to hold from some n on:
    doubling from max(2 low, 16), then bisection; `max_pairs` if not even there."""
    high = max(2 * low, 16)
    while not ok(high):
        if high >= max_pairs:
            return max_pairs
        low, high = high, min(2 * high, max_pairs)
    while high - low > 1:
        mid = (low + high) // 2
        if ok(mid):
            high = mid
        else:
            low = mid
    return high


def pairs_for_power(p_b: float, p_c: float, power: float = 0.8, *, max_pairs: int = 10_000_000) -> int:
    """The fewest pairs at which the exact McNemar test rejects with probability `power` (the
    difference would be resolved), found by doubling then bisection (the power rises with n, save
    small ripples from the test's discreteness); `max_pairs` if never (equal shares: no difference
    to find)."""
    if p_b == p_c or not (0.0 < power < 1.0):
        return max_pairs
    return _first_after(8, lambda n: mcnemar_power(p_b, p_c, n) >= power, max_pairs)


def sign_flip_p(differences: np.ndarray, rng: np.random.Generator, *, resamples: int = 100_000) -> float:
    """Two-sided p-value of the sum of per-cluster differences (e.g. per matched run, its units
    discordant one way minus the other) under random sign flips: if the two strategies are
    exchangeable within every cluster, each cluster's difference is as likely negated. Units in a
    cluster may be alike (the same traffic), which McNemar's test, counting units as independent,
    does not allow for. Exact for whole-number differences (counts: the sum's distribution by
    convolution, one cluster at a time) and for k <= 16 non-zero ones (all 2^k sign patterns);
    otherwise `resamples` random patterns ((hits + 1) / (resamples + 1)). 1 with no non-zero one."""
    values = np.asarray(differences, dtype=float)
    values = values[values != 0.0]
    k = len(values)
    if k == 0:
        return 1.0
    if np.all(values == np.round(values)):
        return _sign_flip_p_counts(values.astype(np.int64))
    observed = abs(float(values.sum())) - 1e-9  # ties count as at least as extreme
    if k <= 16:
        signs = 1.0 - 2.0 * ((np.arange(2**k)[:, None] >> np.arange(k)[None, :]) & 1)
        return float(np.mean(np.abs(signs @ values) >= observed))
    flips = rng.choice(np.array([-1.0, 1.0]), size=(resamples, k))
    hits = int(np.sum(np.abs(flips @ values) >= observed))
    return (hits + 1) / (resamples + 1)


def _sign_flip_p_counts(differences: np.ndarray) -> float:
    """sign_flip_p of non-zero whole-number differences: the distribution of the sum of +-|d|,
    each sign with probability 1/2, built by convolution over the sum's range, then the share of
    sign patterns whose |sum| is at least the observed one."""
    sizes = np.abs(differences).tolist()
    total = int(sum(sizes))
    probability = np.zeros(2 * total + 1)
    probability[total] = 1.0  # index total + s holds P(sum = s)
    for size in sizes:
        shifted = np.zeros_like(probability)
        shifted[size:] += 0.5 * probability[:-size]
        shifted[:-size] += 0.5 * probability[size:]
        probability = shifted
    observed = abs(int(differences.sum()))
    extreme = np.abs(np.arange(-total, total + 1)) >= observed
    return float(min(1.0, probability[extreme].sum()))


def pilot_discordance(b: int, c: int, n: int) -> tuple[float, float]:
    """Planning values of the two discordant shares from a pilot's b and c of n pairs: (x + 1/2) /
    (n + 1), the Jeffreys prior's posterior mean, so a pilot that saw no discordant pair still plans
    for some."""
    if n < 0 or b < 0 or c < 0 or b + c > n:
        raise ValueError(f"pilot_discordance: need 0 <= b + c <= n, got b={b}, c={c}, n={n}")
    return (b + 0.5) / (n + 1.0), (c + 0.5) / (n + 1.0)


def pairs_for_width(p_b: float, p_c: float, width: float, *, max_pairs: int = 10_000_000) -> int:
    """The fewest pairs n from which on `paired_difference_bounds` at the expected counts (n p_b,
    n p_c, rounded) is at most `width` wide for every larger n too. The width falls with n but
    jumps up where a rounded count steps up (e.g. 0 -> 1 discordant pair), so after a bisection
    the count steps above the candidate are checked, and the search resumes past any that is too
    wide. `max_pairs` if even that many do not suffice."""
    if not (0.0 <= p_b <= 1.0 and 0.0 <= p_c <= 1.0 and p_b + p_c <= 1.0) or not width > 0.0:
        raise ValueError(f"pairs_for_width: need shares in [0, 1] and width > 0, got {p_b}, {p_c}, {width}")

    def wide(n: int) -> bool:
        d = paired_difference_bounds(round(n * p_b), round(n * p_c), n)
        return d.high - d.low > width

    def first_narrow_after(low: int) -> int:
        return _first_after(low, lambda n: not wide(n), max_pairs)

    def steps_above(n: int, limit: int) -> list[int]:
        """Where a rounded count steps up in (n, limit], at most 64 steps of each share (the jumps
        that matter are at small counts; past them a step changes the width by little). A step is
        found with the same `round` as `wide` (halves round to even; a product may land just
        under a half)."""
        found: set[int] = set()
        for share in (p_b, p_c):
            if share <= 0.0:
                continue
            k = round(n * share)
            for _ in range(64):
                step = max(n + 1, math.ceil((k + 0.5) / share))
                while round(step * share) <= k:
                    step += 1
                while step - 1 > n and round((step - 1) * share) > k:
                    step -= 1
                if step > limit:
                    break
                found.add(step)
                k = round(step * share)
        return sorted(found)

    n = 16 if not wide(16) else first_narrow_after(16)
    while n < max_pairs:
        too_wide = [m for m in steps_above(n, 2 * n) if wide(m)]
        if not too_wide:
            return n
        n = first_narrow_after(too_wide[-1])
    return max_pairs


def mcnemar_difference(b: int, c: int, n: int) -> Difference:
    """The difference of paired proportions (b - c) / n with its exact 95 % interval, conditional
    on the b + c discordant pairs: b / (b + c) has a Clopper-Pearson interval [t_lo, t_hi], and the
    difference is (b + c) / n x (2 t - 1). No discordant pair: [0, 0] observed, a point, not an
    interval (the detectable difference says what such a sweep could have seen)."""
    if n == 0:
        return Difference(math.nan, math.nan, math.nan)
    discordant = b + c
    if discordant == 0:
        return Difference(0.0, 0.0, 0.0)
    t_lo, t_hi = clopper_pearson(b, discordant)
    scale = discordant / n
    return Difference((b - c) / n, scale * (2.0 * t_lo - 1.0), scale * (2.0 * t_hi - 1.0))


def mcnemar_detectable_difference(b: int, c: int, n: int) -> float:
    """The smallest difference of paired proportions a 5 % two-sided McNemar test detects with
    80 % power over n pairs. Connor's (1987) approximation, Delta = (z_97.5 + z_80) sqrt(psi / n)
    for a share psi of discordant pairs, with psi taken under the alternative: the background
    discordance (the observed (b + c) / n, or with none observed its 95 % upper bound 3 / n, the
    rule of three) plus Delta itself, since every event one strategy avoids is one more discordant
    pair. Solving Delta^2 n = k (psi_0 + Delta), k = (z_97.5 + z_80)^2, for Delta."""
    if n == 0:
        return math.nan
    background = float(b + c) if b + c > 0 else 3.0  # discordant pairs, psi_0 x n
    k = (Z_95 + Z_80) ** 2
    return (k + math.sqrt(k * k + 4.0 * k * background)) / (2.0 * n)
