"""Aggregation over replications (seeds): means with t confidence intervals, counts with Poisson
intervals, pooled rates with Wilson score intervals. Pure pandas and numpy.

Three kinds of measure:
- a per-run quantity (peak deceleration, a follower's smallest TTC, the lead time): the mean over
  the runs that have it, with a two-sided 95 % Student-t interval (n - 1 degrees of freedom);
- a per-run count (encounters, messages, contacts): the mean count per run with the exact
  (Garwood) Poisson interval of the total, widened by the counts' dispersion over runs
  (quasi-Poisson: the total divided by max(1, variance / mean) is taken as Poisson, then scaled
  back), so it is never negative and is the plain Poisson interval when runs vary no more than
  Poisson counts do;
- a rate of events among trials (collisions per encounter, rear-end conflicts per followed braking
  episode, the encounters where V2V informed the AV first):
  pooled over the runs (sum of events / sum of trials, defined even where a run has no trials)
  with a 95 % Wilson score interval on the effective number of trials. Trials within one run share
  its traffic, so they are not independent: the design effect (Kish) of the runs as clusters, the
  ratio estimator's variance over runs against the binomial one, shrinks the trials to
  n / deff (deff >= 1). With one trial per run (the paper scene) it is the plain Wilson interval.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from v2v_controller.strategy import ordered

if TYPE_CHECKING:  # pragma: no cover - types only
    from analysis.metrics import Metric

Z_95 = 1.959963984540054
"""The standard normal's 97.5 % quantile."""

# Student-t 97.5 % quantiles for 1-30 degrees of freedom (beyond: interpolated in 1/df to Z_95).
_T_975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
    2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
    2.045, 2.042,
)  # fmt: skip


def t_975(df: int) -> float:
    """Student's t 97.5 % quantile for `df` >= 1 degrees of freedom (3 decimals; beyond 30, the
    1/df interpolation between t(30) and the normal, within 0.002 of the exact value).
    """
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, not {df}")
    if df <= len(_T_975):
        return _T_975[df - 1]
    weight = len(_T_975) / df
    return Z_95 + (_T_975[-1] - Z_95) * weight


def mean_ci(values: Sequence[float] | np.ndarray) -> tuple[float, float, float, int]:
    """(mean, low, high, n) over the finite values; the interval is NaN for fewer than 2."""
    data = np.asarray(values, dtype=float)
    data = data[np.isfinite(data)]
    n = int(data.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(data.mean())
    if n < 2:
        return mean, math.nan, math.nan, n
    half = t_975(n - 1) * float(data.std(ddof=1)) / math.sqrt(n)
    return mean, mean - half, mean + half, n


def _gamma_p(a: float, x: float) -> float:
    """The regularized lower incomplete gamma function P(a, x), a > 0, x >= 0: its power series
    below x = a + 1, its continued fraction (modified Lentz) above, each to 1e-14.
    """
    if x <= 0.0:
        return 0.0
    log_prefix = -x + a * math.log(x) - math.lgamma(a)
    if x < a + 1.0:
        term = total = 1.0 / a
        n = a
        for _ in range(10_000):
            n += 1.0
            term *= x / n
            total += term
            if abs(term) < abs(total) * 1e-14:
                break
        return min(1.0, total * math.exp(log_prefix))
    tiny = 1e-300
    b = x + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    for i in range(1, 10_000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-14:
            break
    return max(0.0, 1.0 - math.exp(log_prefix) * h)


def gamma_quantile(p: float, a: float) -> float:
    """x with P(a, x) = p: the p-quantile of a Gamma(a, 1) variable (bisection, relative 1e-12)."""
    high = 2.0 * a + 50.0
    while _gamma_p(a, high) < p:
        high *= 2.0
    low = 0.0
    for _ in range(200):
        middle = (low + high) / 2.0
        if _gamma_p(a, middle) < p:
            low = middle
        else:
            high = middle
        if high - low <= 1e-12 * max(1.0, high):
            break
    return (low + high) / 2.0


def poisson_ci(count: float) -> tuple[float, float]:
    """The exact (Garwood) 95 % interval of a Poisson mean from one observed `count` (which may be
    fractional, as a dispersion-scaled total is): [0, 3.689] for 0, [4.795, 18.39] for 10.
    """
    low = 0.0 if count <= 0.0 else gamma_quantile(0.025, count)
    return low, gamma_quantile(0.975, count + 1.0)


def count_ci(values: Sequence[float] | np.ndarray) -> tuple[float, float, float, int]:
    """(mean, low, high, n) of per-run counts over the finite values: the quasi-Poisson interval
    of the module's docstring; NaN without values.
    """
    data = np.asarray(values, dtype=float)
    data = data[np.isfinite(data)]
    n = int(data.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    total = float(data.sum())
    mean = total / n
    dispersion = 1.0
    if n >= 2 and mean > 0.0:
        dispersion = max(1.0, float(data.var(ddof=1)) / mean)
    low, high = poisson_ci(total / dispersion)
    return mean, low * dispersion / n, high * dispersion / n, n


def wilson_ci(events: float, trials: float) -> tuple[float, float, float]:
    """(rate, low, high) of `events` in `trials` with the 95 % Wilson score interval; NaN without trials."""
    if trials <= 0:
        return math.nan, math.nan, math.nan
    p = events / trials
    z2 = Z_95 * Z_95
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = Z_95 * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials)) / (1 + z2 / trials)
    return p, max(0.0, centre - half), min(1.0, centre + half)


def clustered_rate_ci(events: Sequence[float], trials: Sequence[float]) -> tuple[float, float, float, float]:
    """(rate, low, high, deff) of events over trials pooled across runs (clusters), with the
    Wilson interval on trials / deff; deff = 1 with fewer than 2 runs or no variance to compare.
    """
    e = np.asarray(events, dtype=float)
    t = np.asarray(trials, dtype=float)
    total_e, total_t = float(e.sum()), float(t.sum())
    if total_t <= 0:
        return math.nan, math.nan, math.nan, math.nan
    p = total_e / total_t
    deff = 1.0
    n = int(e.size)
    binomial = p * (1.0 - p) / total_t
    if n >= 2 and binomial > 0.0:
        residual = e - p * t
        clustered = n / (n - 1) * float(np.sum(residual * residual)) / (total_t * total_t)
        deff = max(1.0, clustered / binomial)
    effective = total_t / deff
    _, low, high = wilson_ci(p * effective, effective)
    return p, low, high, deff


_KIND_ORDER = {"rate": 0, "mean": 1, "count": 2}


def aggregate(summary: pd.DataFrame, by: Sequence[str], metrics: Sequence[Metric]) -> pd.DataFrame:
    """One row per group of `by` (e.g. speed, strategy, latency): the runs (ok and failed), then
    each declared measure's numbers (analysis.metrics: every pooled rate as `<rate>`, `_low`,
    `_high` with its events and trials, then every mean and count as `<measure>_mean`, `_low`,
    `_high`). Failed runs (a non-empty error) are left out of the numbers.
    """
    ok = summary[summary["error"].fillna("").astype(str) == ""]
    shown = sorted(
        (m for m in metrics if m.aggregation in _KIND_ORDER), key=lambda m: _KIND_ORDER[m.aggregation]
    )
    rows = []
    for key, group in summary.groupby(list(by), sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        runs = ok.loc[ok.index.intersection(group.index)]
        row: dict[str, Any] = dict(zip(by, key, strict=True))
        row["runs"] = len(group)
        row["failed"] = len(group) - len(runs)
        for metric in shown:
            row.update(metric.aggregate(runs))
        rows.append(row)
    table = pd.DataFrame(rows)
    if "strategy" in by and not table.empty:  # strategies in the registry's order, not alphabetical
        rank = {name: i for i, name in enumerate(ordered(set(table["strategy"].dropna())))}
        table = table.sort_values(
            list(by),
            key=lambda column: column.map(rank) if column.name == "strategy" else column,
            kind="mergesort",
        ).reset_index(drop=True)
    return table


IDENTITY_COLUMNS = ("run_id", "seed")
"""Columns that differ between replications of one grid point whatever the outcome."""


def identical(group: pd.DataFrame) -> bool:
    """Whether two or more runs of one grid point gave the same results in every column but their
    id and seed (a deterministic scene replicated): one outcome, not independent samples.
    """
    if len(group) < 2:
        return False
    outcome = group.drop(columns=[c for c in IDENTITY_COLUMNS if c in group.columns])
    return len(outcome.astype(str).drop_duplicates()) == 1


def one_run_per_point(runs: pd.DataFrame, keys: Sequence[str]) -> pd.DataFrame | None:
    """One run per grid point of `keys`, where every point holds one run or identical ones; None
    if some point's replications differ (then they are samples, not one outcome).
    """
    firsts = []
    for _, group in runs.groupby(list(keys), sort=True):
        if len(group) > 1 and not identical(group):
            return None
        firsts.append(group.iloc[0])
    return pd.DataFrame(firsts)
