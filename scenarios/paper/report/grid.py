"""The fallback section: a table per grid point."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.aggregate import identical
from analysis.report import (
    Section,
    SweepData,
    generic_section,
    strategies_in,
)
from scenarios.paper.report.sensitivity import outcome_text


def grid_table(sweep: SweepData, ok: pd.DataFrame, keys: list[str], section: Section) -> pd.DataFrame:
    """Per grid point its runs, their outcome and the smallest gap; per strategy a headline."""
    frame = pd.DataFrame(
        [
            {
                **dict(zip(keys, key if isinstance(key, tuple) else (key,), strict=True)),
                "runs": len(group),
                "outcome": outcome_text(
                    len(group), int(group["collision"].astype(bool).sum()), identical(group)
                ),
                "smallest gap (m)": float(group["min_gap_m"].min()),
            }
            for key, group in ok.groupby(keys, sort=True)
        ]
    )
    for strategy in strategies_in(ok):
        runs = ok[ok["strategy"] == strategy]
        section.headlines.append(
            f"{sweep.name}, `{strategy}`, paper scene: a collision in {int(runs['collision'].astype(bool).sum())}"
            f" of {len(runs)} runs (see its table for where)."
        )
    return frame


def section(sweep: SweepData, figures: Path) -> Section:
    """The fallback: a table per grid point."""
    return generic_section(sweep, grid_table)
