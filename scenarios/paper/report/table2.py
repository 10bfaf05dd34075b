"""Table 2 beside the paper's, for a sweep of speed x strategy."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis.aggregate import one_run_per_point
from analysis.report import (
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    reference_speed,
    span_text,
    speeds_text,
    strategies_in,
)
from analysis.table2 import TABLE2_INTRO, table2_frame
from scenarios.paper.report.outputs import PAPER_FIGURES, build_paper_outputs


def table2_headlines(runs: pd.DataFrame, name: str) -> list[str]:
    """Per strategy, from one run per speed of sweep `name`: where it collides (with impact speeds)
    and where not, and its peak brake pressures; then how much earlier V2V informs the AV."""
    lines = []
    by = {s: runs[runs["strategy"] == s].sort_values("speed_mph") for s in strategies_in(runs)}
    for strategy, rows in by.items():
        speeds = rows["speed_mph"].astype(float).tolist()
        hit = rows[rows["collision"].astype(bool)]
        clear = [s for s in speeds if s not in set(hit["speed_mph"].astype(float))]
        pressure = rows["max_pressure_bar"].astype(float)
        text = f"{name}, `{strategy}`, paper scene: "
        if hit.empty:
            text += f"no collision at any of the {len(speeds)} tested speeds ({speeds_text(speeds)} mph)"
        else:
            impacts = ", ".join(f"{v:.1f}" for v in hit["impact_speed_mps"].astype(float))
            text += f"a collision at {speeds_text(hit['speed_mph'].astype(float).tolist())} mph (impact speeds {impacts} m/s)"
            text += f", none at {speeds_text(clear)} mph" if clear else ", at every tested speed"
        text += f"; peak brake pressure {span_text(pressure.min(), pressure.max(), 0, ' bar')}."
        lines.append(text)
    if "v2v" in by and "no_v2v" in by:
        both = by["v2v"].merge(by["no_v2v"], on="speed_mph", suffixes=("_v2v", "_no"))
        if not both.empty:
            lead = (both["detected_time_s_no"] - both["detected_time_s_v2v"]).to_numpy(dtype=float)
            earlier = both.loc[lead > 0, "speed_mph"].astype(float).tolist()
            later = both.loc[~(lead > 0), "speed_mph"].astype(float).tolist()
            where = (
                "at every tested speed"
                if not later
                else f"at {speeds_text(earlier) or 'no'} mph (not at {speeds_text(later)} mph)"
            )
            shown = lead[lead > 0] if earlier else lead
            v2v_ttc, own_ttc = both["first_ttc_s_v2v"], both["first_ttc_s_no"]
            lines.append(
                f"{name}: V2V gives the AV a valid TTC {span_text(np.nanmin(shown), np.nanmax(shown))} before its own"
                f" sensor does {where}; the first valid TTC is {span_text(v2v_ttc.min(), v2v_ttc.max())} with V2V"
                f" and {span_text(own_ttc.min(), own_ttc.max())} without."
            )
    return lines


def paper_table2_section(sweep: SweepData, runs: pd.DataFrame, figures: Path) -> Section:
    """The paper's grid: our Table 2 beside the paper's, its headlines and figures."""
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    ok = finished_runs(sweep.summary)
    replicated = len(ok) > len(runs)
    section.headlines += table2_headlines(runs, sweep.name)
    if replicated:
        section.blocks.append(
            Para(
                f"Each point's {len(ok) // max(1, len(runs))} replications gave identical results: one deterministic outcome each."
            )
        )
    section.blocks += [Para(TABLE2_INTRO), Table(table2_frame(runs))]
    expected = [sweep.folder / name for name in PAPER_FIGURES]
    if not all(path.is_file() for path in expected):
        build_paper_outputs(sweep.folder)
    speed = reference_speed(runs["speed_mph"].astype(float).tolist())
    captions = (
        f"TTC over time at {speed:g} mph (the paper's Figure 7), whole run and after each strategy's first valid TTC.",
        f"AV speed, brake pressure and deceleration at {speed:g} mph.",
        "Per speed: first valid TTC, warning time before the unbraked strike, peak pressure and impact speed (0: no collision).",
    )
    section.blocks += [
        Image(path, caption) for path, caption in zip(expected, captions, strict=True) if path.is_file()
    ]
    return section


def _runs(sweep: SweepData) -> pd.DataFrame | None:
    ok = finished_runs(sweep.summary)
    return one_run_per_point(ok, ["speed_mph", "strategy"]) if not ok.empty else None


def applies(sweep: SweepData) -> bool:
    """Speed x strategy alone, one run per point."""
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    return not swept and not sweep.unknown_keys and _runs(sweep) is not None


def section(sweep: SweepData, figures: Path) -> Section:
    runs = _runs(sweep)
    assert runs is not None  # applies() said so
    return paper_table2_section(sweep, runs, figures)
