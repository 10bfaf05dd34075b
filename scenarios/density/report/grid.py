"""The fallback section: a table per grid point, and per strategy one pooled headline."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.metrics import aggregate
from analysis.report import (
    Section,
    SweepData,
    generic_section,
    rate_text,
    row_rate,
    strategies_in,
)
from scenarios.density.measures import declared
from scenarios.density.report.text import pooled_rate


def grid_table(sweep: SweepData, ok: pd.DataFrame, keys: list[str], section: Section) -> pd.DataFrame:
    """Per grid point its runs and rates; per strategy a headline pooled over the grid."""
    table = aggregate(ok, keys, declared())
    frame = table[[*keys, "runs"]].assign(
        collisions_per_encounter=[row_rate(r, "collision_rate") for _, r in table.iterrows()],
        rear_end_conflicts_per_episode=[row_rate(r, "rear_end_conflict_rate") for _, r in table.iterrows()],
    )
    for strategy in strategies_in(ok):
        pooled = pooled_rate(ok[ok["strategy"] == strategy], "collisions", "encounters")
        section.headlines.append(
            f"{sweep.name}, `{strategy}`, all grid points pooled: collisions per encounter {rate_text(*pooled)}"
            " (see its table for each point)."
        )
    return frame


def section(sweep: SweepData, figures: Path) -> Section:
    """The fallback: a table per grid point."""
    return generic_section(sweep, grid_table)
