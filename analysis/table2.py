"""Our Table 2 beside the paper's, as Markdown."""

from __future__ import annotations

import math

import pandas as pd

from analysis.paper_data import paper_table2


def _number(value: float, digits: int) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _yes_no(value: object) -> str:
    return "YES" if bool(value) else "NO"


def table2_markdown(summary: pd.DataFrame) -> str:
    """Markdown: per speed and strategy, our detected time, first TTC and collision, each with the
    paper's value after the slash. Only speeds present in `summary` are listed.
    """
    paper = paper_table2().set_index("speed_mph")
    lines = [
        "# Table 2: ours / paper",
        "",
        "Detected time: the first step at which the AV holds pedestrian information giving a valid TTC "
        "(s from the start of the run; the paper's runs start at a different distance, so compare "
        "differences, not absolute times). TTC: that first TTC (s). Each cell: ours / paper.",
        "",
        "| Speed (mph) | V2V detected (s) | V2V TTC (s) | V2V collision | no V2V detected (s) "
        "| no V2V TTC (s) | no V2V collision | V2V lead (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for speed in sorted(summary["speed_mph"].unique()):
        rows = summary[summary["speed_mph"] == speed].set_index("strategy")
        ref = paper.loc[int(speed)] if int(speed) in paper.index and float(speed).is_integer() else None
        cells = [f"{speed:g}"]
        ours_detected = {}
        for strategy in ("v2v", "no_v2v"):
            if strategy not in rows.index:
                cells += ["-", "-", "-"]
                continue
            row = rows.loc[strategy]
            ours_detected[strategy] = float(row["detected_time_s"])
            paper_det = f" / {ref[f'{strategy}_detected_time_s']:.2f}" if ref is not None else ""
            paper_ttc = f" / {ref[f'{strategy}_ttc_s']:.4f}" if ref is not None else ""
            paper_col = f" / {_yes_no(ref[f'{strategy}_collision'])}" if ref is not None else ""
            error = row.get("error")
            if isinstance(error, str) and error:
                cells += ["failed", "failed", "failed"]
                continue
            cells.append(_number(float(row["detected_time_s"]), 2) + paper_det)
            cells.append(_number(float(row["first_ttc_s"]), 4) + paper_ttc)
            cells.append(_yes_no(row["collision"]) + paper_col)
        lead = ours_detected.get("no_v2v", math.nan) - ours_detected.get("v2v", math.nan)
        paper_lead = (
            f" / {ref['no_v2v_detected_time_s'] - ref['v2v_detected_time_s']:.2f}" if ref is not None else ""
        )
        cells.append(_number(lead, 2) + paper_lead)
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    return "\n".join(lines)
