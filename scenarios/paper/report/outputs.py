"""The files a paper sweep writes into its folder besides the report: its Table 2 and figures."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.aggregate import one_run_per_point
from analysis.io import read_series, read_summary, series_path, write_text_atomic
from analysis.plots import figure7, speed_pressure, sweep_overview
from analysis.report import (
    pick_speed,
)
from analysis.table2 import table2_markdown

PAPER_FIGURES = ("fig7.png", "speed_pressure.png", "sweep_overview.png")
"""The paper's figures build_paper_outputs writes into an output folder, in the report's order."""


def build_paper_outputs(out_dir: Path) -> list[Path]:
    """Write table2.md, fig7.png, speed_pressure.png and sweep_overview.png; return their paths.

    Figure 7 and the speed/pressure plot use 45 mph (the paper's), or the nearest speed run. The
    paper's tables need one outcome per speed and strategy (one run, or replications with
    identical results): for any other grid nothing is written.
    """
    summary = read_summary(out_dir)
    if "scenario" in summary.columns:
        return []  # rows of another family (a grid over run.scenario): no Table 2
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
