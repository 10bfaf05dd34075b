"""Aggregation over replications (seeds): means with t confidence intervals, counts with Poisson
intervals, pooled rates with Wilson score intervals. The distributions are scipy's and
statsmodels'; what is ours is how runs are pooled (the design effect, the dispersion).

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

import numpy as np
import pandas as pd

Z_95 = 1.959963984540054
"""The standard normal's 97.5 % quantile (scipy.stats.norm.ppf(0.975); tests hold them equal).

scipy.stats and statsmodels are imported where they are used: they take about a second to load,
and every command line loads this module."""


def t_975(df: int) -> float:
    """Student's t 97.5 % quantile for `df` >= 1 degrees of freedom (scipy.stats.t)."""
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, not {df}")
    from scipy import stats

    return float(stats.t.ppf(0.975, df))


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


def poisson_ci(count: float) -> tuple[float, float]:
    """The exact (Garwood) 95 % interval of a Poisson mean from one observed `count` (which may be
    fractional, as a dispersion-scaled total is), from the gamma quantiles: [0, 3.689] for 0,
    [4.795, 18.39] for 10.
    """
    from scipy import stats

    low = 0.0 if count <= 0.0 else float(stats.gamma.ppf(0.025, count))
    return low, float(stats.gamma.ppf(0.975, count + 1.0))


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
    """(rate, low, high) of `events` in `trials` with the 95 % Wilson score interval (statsmodels'
    proportion_confint; fractional counts, as effective trials are, allowed); NaN without trials."""
    if trials <= 0:
        return math.nan, math.nan, math.nan
    from statsmodels.stats.proportion import proportion_confint

    low, high = proportion_confint(events, trials, alpha=0.05, method="wilson")
    return events / trials, max(0.0, float(low)), min(1.0, float(high))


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
