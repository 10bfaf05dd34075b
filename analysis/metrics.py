"""Declared measures: a summary column's name, unit, meaning and how it aggregates over seeds.

A family declares its measures once (scenarios.density.measures.MEASURES, for example); its
summary columns, the aggregated table (aggregate) and the documentation of the
measures follow from the declarations, so no second list is kept in step by hand. How a measure
aggregates is itself a registry (AGGREGATIONS): a mean with a Student-t interval, a count with a
quasi-Poisson interval, a pooled rate with a (design-effect corrected) Wilson interval.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pandas as pd

from analysis.aggregate import clustered_rate_ci, count_ci, mean_ci
from v2v_controller.strategy import ordered


class Aggregation(Protocol):
    """How one measure's per-run values become one grid point's numbers."""

    def __call__(self, runs: pd.DataFrame, metric: Metric) -> dict[str, Any]: ...


def _interval(
    values: np.ndarray, metric: Metric, ci: Callable[[np.ndarray], tuple[float, float, float, int]]
) -> dict[str, Any]:
    mean, low, high, n = ci(values)
    if not metric.signed and math.isfinite(low):
        low = max(0.0, low)  # the interval of a quantity that cannot be negative stops at 0
    name = metric.name
    return {f"{name}_mean": mean, f"{name}_low": low, f"{name}_high": high, f"{name}_n": n}


def mean_over_seeds(runs: pd.DataFrame, metric: Metric) -> dict[str, Any]:
    """`<name>_mean`, `_low`, `_high`, `_n`: the mean over runs with its 95 % t interval."""
    return _interval(runs[metric.name].to_numpy(dtype=float), metric, mean_ci)


def count_over_seeds(runs: pd.DataFrame, metric: Metric) -> dict[str, Any]:
    """As mean_over_seeds, with a quasi-Poisson interval (never negative)."""
    return _interval(runs[metric.name].to_numpy(dtype=float), metric, count_ci)


def pooled_rate(runs: pd.DataFrame, metric: Metric) -> dict[str, Any]:
    """`<name>`, `_low`, `_high`, `_deff`, `_events`, `_trials`: events / trials pooled over runs,
    with a Wilson interval on the trials divided by the runs' design effect."""
    events = runs[metric.events].fillna(0).to_numpy(dtype=float)
    trials = runs[metric.trials].fillna(0).to_numpy(dtype=float)
    rate, low, high, deff = clustered_rate_ci(events, trials)
    name = metric.name
    return {
        name: rate, f"{name}_low": low, f"{name}_high": high, f"{name}_deff": deff,
        f"{name}_events": int(events.sum()), f"{name}_trials": int(trials.sum()),
    }  # fmt: skip


AGGREGATIONS: dict[str, Aggregation] = {
    "mean": mean_over_seeds,
    "count": count_over_seeds,
    "rate": pooled_rate,
    "none": lambda runs, metric: {},
}
"""How a measure aggregates over the runs of a grid point; a new way is one function and one line."""


@dataclass(frozen=True)
class Metric:
    """One measure of a run.

    - name: its summary column (for a pooled rate that is no column of its own, the aggregated
      table's name; then `column` is False).
    - unit: SI unit, or "1" for a count, a share or a flag.
    - aggregation: a key of AGGREGATIONS.
    - description: one sentence for the documentation.
    - events, trials: the columns a pooled rate divides.
    - signed: the quantity can be negative (its interval is not cut off at 0).
    - compute: for a measure added from outside the family's own code (a plug-in's, a test's), the
      function that computes it from the family's per-run source (the paper: its series; density:
      its scenarios.density.metrics.DensityMetrics).
    """

    name: str
    unit: str
    aggregation: str
    description: str
    events: str = ""
    trials: str = ""
    signed: bool = False
    column: bool = True
    compute: Callable[[Any], Any] | None = None

    def __post_init__(self) -> None:
        if self.aggregation not in AGGREGATIONS:
            raise ValueError(
                f"metric {self.name}: aggregation {self.aggregation!r} is not one of {list(AGGREGATIONS)}"
            )
        if self.aggregation == "rate" and not (self.events and self.trials):
            raise ValueError(f"metric {self.name}: a rate names its events and trials columns")

    def aggregate(self, runs: pd.DataFrame) -> dict[str, Any]:
        """This measure's numbers for one grid point ({} when the runs lack its columns)."""
        needed = (self.events, self.trials) if self.aggregation == "rate" else (self.name,)
        if any(column not in runs for column in needed):
            return {}
        return AGGREGATIONS[self.aggregation](runs, self)


@dataclass
class MeasureSet:
    """A family's measures: the identity columns its rows start with, the measures its own code
    computes (in the row's order), and those added from outside (each with its `compute`, after
    them, before "error"). The row's columns follow from it."""

    identity: tuple[str, ...]
    built_in: tuple[Metric, ...]
    extra: list[Metric] = field(default_factory=list)

    def declared(self) -> tuple[Metric, ...]:
        """Every declared measure, in column order."""
        return (*self.built_in, *self.extra)

    def columns(self) -> tuple[str, ...]:
        """The summary row's columns: identity, the measures, "error"."""
        return (*self.identity, *columns(self.declared()), "error")

    def register(self, metric: Metric) -> Metric:
        """Add a measure computed from the family's per-run source (a plug-in's, or a test's)."""
        if metric.compute is None or metric.name in self.columns():
            raise ValueError(f"measure {metric.name!r}: needs a compute and a name no column has")
        self.extra.append(metric)
        return metric

    def computed(self, source: Any) -> dict[str, Any]:
        """The added measures' values for one run, from its source."""
        return computed(self.extra, source)


def columns(metrics: Sequence[Metric]) -> tuple[str, ...]:
    """The summary columns of `metrics`, in declaration order."""
    return tuple(m.name for m in metrics if m.column)


def computed(metrics: Sequence[Metric], source: Any) -> dict[str, Any]:
    """The values of the measures that carry their own `compute`, from the run's `source`."""
    return {m.name: m.compute(source) for m in metrics if m.compute is not None}


_HOW = {
    "rate": "pooled rate {events} / {trials}, Wilson interval",
    "mean": "mean, t interval",
    "count": "mean count, quasi-Poisson interval",
    "none": "per run only",
}


def docs_table(metrics: Sequence[Metric]) -> str:
    """A Markdown table of `metrics` (name, unit, aggregation, meaning) for the documentation."""
    lines = ["| measure | unit | over seeds | meaning |", "|---|---|---|---|"]
    for m in metrics:
        how = _HOW.get(m.aggregation, m.aggregation).format(events=m.events, trials=m.trials)
        lines.append(f"| `{m.name}` | {m.unit} | {how} | {m.description} |")
    return "\n".join(lines) + "\n"


def doc_markers(family: str) -> tuple[str, str]:
    """The comments a document puts around a family's generated measures table."""
    return (
        f"<!-- measures of {family}: generated by python -m scenarios.docgen.measures -->",
        f"<!-- end of the measures of {family} -->",
    )


def with_table(text: str, family: str, metrics: Sequence[Metric]) -> str:
    """`text` with the family's measures table (docs_table) rewritten between its markers;
    ValueError if the markers are missing."""
    begin, end = doc_markers(family)
    if begin not in text or end not in text:
        raise ValueError(f"the document has no {begin!r} ... {end!r}")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{docs_table(metrics)}{end}{tail}"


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
