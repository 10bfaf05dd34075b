"""Rebuild every table and figure of an output folder from its saved files."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis.io import read_series, read_summary, series_path, write_text_atomic
from analysis.plots import figure7, speed_pressure, sweep_overview
from analysis.table2 import table2_markdown

FIGURE7_SPEED_MPH = 45.0


def _pick_speed(summary: pd.DataFrame) -> float:
    speeds = sorted(float(s) for s in summary["speed_mph"].dropna().unique())
    if FIGURE7_SPEED_MPH in speeds:
        return FIGURE7_SPEED_MPH
    return min(speeds, key=lambda s: abs(s - FIGURE7_SPEED_MPH))


def build_report(out_dir: Path) -> list[Path]:
    """Write table2.md, fig7.png, speed_pressure.png and sweep_overview.png; return their paths.

    Figure 7 and the speed/pressure plot use 45 mph (the paper's), or the nearest speed run. The
    paper's tables need one run per speed and strategy: for any other grid nothing is written.
    """
    summary = read_summary(out_dir)
    if "scenario" in summary.columns or summary.duplicated(["speed_mph", "strategy"]).any():
        return []  # density runs, or a grid beyond speed x strategy: analysis.findings reports it
    ok = summary[summary["error"].fillna("") == ""]
    written = [out_dir / "table2.md"]
    write_text_atomic(written[0], table2_markdown(summary))
    if ok.empty:
        return written
    speed = _pick_speed(ok)
    series = {}
    for _, row in ok[ok["speed_mph"] == speed].iterrows():
        if series_path(out_dir, row["run_id"]).is_file():
            series[row["strategy"]] = read_series(out_dir, row["run_id"])
    if series:
        written.append(figure7(series, speed, out_dir / "fig7.png"))
        written.append(speed_pressure(series, speed, out_dir / "speed_pressure.png"))
    written.append(sweep_overview(ok, out_dir / "sweep_overview.png"))
    return written
