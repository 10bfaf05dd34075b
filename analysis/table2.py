"""Our Table 2 beside the paper's, as Markdown."""

from __future__ import annotations

import math

import pandas as pd

from analysis.paper_data import paper_table2


def _number(value: float, digits: int) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _yes_no(value: object) -> str:
    return "YES" if bool(value) else "NO"


TABLE2_INTRO = (
    "Detected time: the first step at which the AV holds pedestrian information giving a valid TTC "
    "(s from the start of the run; the paper's runs start at a different distance, so compare "
    "differences, not absolute times). TTC: that first TTC (s). Collision: our footprint contact "
    "with the AV moving. Each cell: ours / paper."
)


def table2_frame(summary: pd.DataFrame) -> pd.DataFrame:
    """Our Table 2 beside the paper's, one row per speed present in `summary`, as formatted text:
    per strategy the detected time, first TTC and collision, each with the paper's value after
    the slash, and the V2V lead (no-V2V detected time minus V2V detected time).
    """
    paper = paper_table2().set_index("speed_mph")
    rows = []
    for speed in sorted(summary["speed_mph"].unique()):
        here = summary[summary["speed_mph"] == speed].drop_duplicates("strategy").set_index("strategy")
        ref = paper.loc[int(speed)] if float(speed).is_integer() and int(speed) in paper.index else None
        cells: dict[str, str] = {"speed (mph)": f"{speed:g}"}
        ours_detected = {}
        for strategy, label in (("v2v", "V2V"), ("no_v2v", "no-V2V")):
            keys = (f"{label} detected (s)", f"{label} first TTC (s)", f"{label} collision")
            if strategy not in here.index:
                cells.update(dict.fromkeys(keys, "-"))
                continue
            row = here.loc[strategy]
            error = row.get("error")
            if isinstance(error, str) and error:
                cells.update(dict.fromkeys(keys, "failed"))
                continue
            ours_detected[strategy] = float(row["detected_time_s"])
            paper_det = f" / {ref[f'{strategy}_detected_time_s']:.2f}" if ref is not None else ""
            paper_ttc = f" / {ref[f'{strategy}_ttc_s']:.3f}" if ref is not None else ""
            paper_col = f" / {_yes_no(ref[f'{strategy}_collision'])}" if ref is not None else ""
            cells[keys[0]] = _number(float(row["detected_time_s"]), 2) + paper_det
            cells[keys[1]] = _number(float(row["first_ttc_s"]), 3) + paper_ttc
            cells[keys[2]] = _yes_no(row["collision"]) + paper_col
        lead = ours_detected.get("no_v2v", math.nan) - ours_detected.get("v2v", math.nan)
        paper_lead = (
            f" / {ref['no_v2v_detected_time_s'] - ref['v2v_detected_time_s']:.2f}" if ref is not None else ""
        )
        cells["V2V lead (s)"] = _number(lead, 2) + paper_lead
        rows.append(cells)
    return pd.DataFrame(rows)


def table2_markdown(summary: pd.DataFrame) -> str:
    """Markdown: `table2_frame` with its heading and explanation."""
    frame = table2_frame(summary)
    lines = ["# Table 2: ours / paper", "", TABLE2_INTRO, ""]
    lines.append("| " + " | ".join(frame.columns) + " |")
    lines.append("|" + "---|" * len(frame.columns))
    lines += ["| " + " | ".join(row) + " |" for row in frame.itertuples(index=False)]
    lines.append("")
    return "\n".join(lines)
