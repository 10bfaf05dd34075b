"""The sumocfg family's report section: a table per grid point of the declared measures, and per
strategy one headline pooled over the grid (collisions and conflicts per encounter, phantom
braking, V2V first)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.metrics import aggregate
from analysis.report import Section, SweepData, generic_section, metrics_table, pct, row_rate, strategies_in
from scenarios.sumocfg.measures import declared


def headlines(ok: pd.DataFrame, name: str) -> list[str]:
    """One sentence per strategy, every run of it pooled: rates with their 95 % Wilson intervals
    and counts (analysis.metrics' pooled rates), V2V first as a count of encounters."""
    lines = []
    pooled = aggregate(ok.assign(all_points="all"), ["all_points", "strategy"], declared())
    for strategy in strategies_in(ok):
        row = pooled[pooled["strategy"] == strategy].iloc[0]
        runs = ok[ok["strategy"] == strategy]
        encounters = int(runs["encounters"].sum())
        first = int(runs["v2v_first_encounters"].sum())
        brake = int(runs["brake_steps"].sum())
        phantom = int(runs["phantom_brake_steps"].sum())
        lines.append(
            f"{name}, `{strategy}`, all grid points pooled: collisions per encounter"
            f" {row_rate(row, 'collision_rate')}, conflicts per encounter {row_rate(row, 'conflict_rate')};"
            f" V2V informed the AV first in {first} of {encounters} encounters; phantom braking"
            f" {pct(phantom / brake) if brake else 'n/a'} of {brake} brake-decision steps."
        )
    return lines


def section_for(sweep: SweepData, figures: Path) -> Section:
    """The table per grid point, with the pooled headlines."""
    table = metrics_table(declared())

    def with_headlines(sweep: SweepData, ok: pd.DataFrame, keys: list[str], section: Section) -> pd.DataFrame:
        section.headlines += headlines(ok, sweep.name)
        return table(sweep, ok, keys, section)

    return generic_section(sweep, with_headlines)
