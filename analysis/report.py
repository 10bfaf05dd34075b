"""Rebuild every table and figure of an output folder from its saved files."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from analysis.aggregate import one_run_per_point
from analysis.io import read_series, read_summary, series_path, write_text_atomic
from analysis.plots import figure7, speed_pressure, sweep_overview
from analysis.table2 import table2_markdown

FIGURE7_SPEED_MPH = 45.0
PAPER_FIGURES = ("fig7.png", "speed_pressure.png", "sweep_overview.png")
"""The paper's figures build_report writes into an output folder, in the report's order."""


def pick_speed(speeds: Sequence[float]) -> float:
    """45 mph (the paper's Figure 7 speed) if it was run, else the speed nearest to it (the lower
    of two as near).
    """
    return min(sorted(float(s) for s in speeds), key=lambda s: (abs(s - FIGURE7_SPEED_MPH), s))


def build_report(out_dir: Path) -> list[Path]:
    """Write table2.md, fig7.png, speed_pressure.png and sweep_overview.png; return their paths.

    Figure 7 and the speed/pressure plot use 45 mph (the paper's), or the nearest speed run. The
    paper's tables need one outcome per speed and strategy (one run, or replications with
    identical results): for any other grid nothing is written.
    """
    summary = read_summary(out_dir)
    if "scenario" in summary.columns:
        return []  # density runs: analysis.findings reports them
    ok = summary[summary["error"].fillna("") == ""]
    runs = one_run_per_point(ok, ["speed_mph", "strategy"]) if not ok.empty else ok
    if runs is None or (summary.duplicated(["speed_mph", "strategy"]).any() and ok.empty):
        return []  # a grid beyond speed x strategy (or samples, not one outcome per point)
    failed = summary[summary["error"].fillna("") != ""].drop_duplicates(["speed_mph", "strategy"])
    written = [out_dir / "table2.md"]
    write_text_atomic(written[0], table2_markdown(pd.concat([runs, failed]) if len(failed) else runs))
    if runs.empty:
        return written
    speed = pick_speed(runs["speed_mph"].dropna().unique())
    series = {}
    for _, row in runs[runs["speed_mph"] == speed].iterrows():
        if series_path(out_dir, row["run_id"]).is_file():
            series[row["strategy"]] = read_series(out_dir, row["run_id"])
    if series:
        written.append(figure7(series, speed, out_dir / PAPER_FIGURES[0]))
        written.append(speed_pressure(series, speed, out_dir / PAPER_FIGURES[1]))
    written.append(sweep_overview(runs, out_dir / PAPER_FIGURES[2]))
    return written
