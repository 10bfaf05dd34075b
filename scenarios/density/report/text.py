"""How the density report writes its numbers: pooled rates and their comparison, percentage points,
p-values and intervals."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from analysis.aggregate import clustered_rate_ci
from analysis.paired import (
    Difference,
)
from analysis.report import (
    NAMES,
)


def pooled_rate(runs: pd.DataFrame, events: str, trials: str) -> tuple[float, float, float, int, int]:
    e = runs[events].fillna(0).to_numpy(dtype=float)
    t = runs[trials].fillna(0).to_numpy(dtype=float)
    rate, low, high, _ = clustered_rate_ci(e, t)
    return rate, low, high, int(e.sum()), int(t.sum())


def compare(a: tuple[float, float, float, int, int], b: tuple[float, float, float, int, int]) -> str:
    """'lower', 'higher' or 'not distinguishable' for rate a against b (95 % intervals disjoint)."""
    if a[4] == 0 or b[4] == 0:
        return "not comparable"
    if a[2] < b[1]:
        return "lower"
    if a[1] > b[2]:
        return "higher"
    return "not distinguishable (the 95 % intervals overlap)"


def p_text(p: float, equals: str = "") -> str:
    """A p-value to 3 decimals, "< 0.001" below that (`equals` goes before a stated value)."""
    return "< 0.001" if p < 0.0005 else f"{equals}{p:.3f}"


def pp(value: float, digits: int = 1) -> str:
    return f"{100.0 * value:+.{digits}f}" if math.isfinite(value) else "n/a"


def span(d: Difference | None, digits: int = 1) -> str:
    return f"[{pp(d.low, digits)}, {pp(d.high, digits)}]" if d is not None else "n/a"


def group_text(groups: Sequence[str]) -> str:
    """'speed', or the grouping quantities' names joined by ' x '."""
    names = ["speed" if g == "speed_mph" else NAMES.get(g, g) for g in groups]
    return " x ".join(names) or "sweep"


def agg_rate(row: pd.Series, name: str = "collision_rate") -> tuple[float, float, float, int, int]:
    return (
        float(row[name]),
        float(row[f"{name}_low"]),
        float(row[f"{name}_high"]),
        int(row[f"{name}_events"]),
        int(row[f"{name}_trials"]),
    )
