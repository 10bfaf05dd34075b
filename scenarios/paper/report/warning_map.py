"""The outcome over speed x the AV's own warning (the sensor's detection latency swept)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from analysis import plots
from analysis.paper_data import paper_table2
from analysis.report import (
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    num,
    value_text,
)
from v2v_controller.units import MPH_TO_MPS

WARNING_KEY = "sensor.detection_latency_s"
"""The swept key of the warning-time map: the sensor's confirmation latency moves the AV's own first
detection, and so its warning, without moving anything else."""


DEFAULT_LATENCY_S = 0.1  # sensor.detection_latency_s's default (v2v_controller.sensor.SensorConfig)


def full_braking_line(speeds: list[float], decel_mps2: float) -> pd.DataFrame:
    """The warning a stop from each speed at full braking needs, v/2a (s)."""
    return pd.DataFrame(
        {"speed_mph": speeds, "warning_s": [s * MPH_TO_MPS / (2.0 * decel_mps2) for s in speeds]}
    )


def paper_points() -> pd.DataFrame:
    """The paper's no-V2V PreScan runs at their first TTC (Table 2), as warning-map points."""
    table2 = paper_table2()
    return pd.DataFrame(
        {
            "speed_mph": table2["speed_mph"],
            "warning_s": table2["no_v2v_ttc_s"],
            "collision": table2["no_v2v_collision"],
        }
    )


def warning_rows(summary: pd.DataFrame) -> pd.DataFrame:
    """The no-V2V runs: speed, the AV's own warning (strike time - first valid TTC; NaN if it never
    had one), collision and impact speed (0 without a collision)."""
    own = finished_runs(summary)
    own = own[own["strategy"] == "no_v2v"]
    return pd.DataFrame(
        {
            "speed_mph": own["speed_mph"].astype(float),
            "warning_s": own["strike_time_s"].astype(float) - own["detected_time_s"].astype(float),
            "collision": own["collision"].astype(bool),
            "impact_speed_mps": own["impact_speed_mps"]
            .astype(float)
            .where(own["collision"].astype(bool), 0.0),
            "latency_s": own[WARNING_KEY].astype(float) if WARNING_KEY in own else math.nan,
        }
    ).reset_index(drop=True)


def warning_map_section(sweep: SweepData, figures: Path) -> Section:
    """The no-V2V outcome over speed x the AV's own warning time, with full braking's limit
    (a stop from v at braking.max_decel_mps2 needs v/2a of warning) and, per speed, the measured
    bracket: the longest warning that still ended in a collision and the shortest that did not."""
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    rows = warning_rows(sweep.summary)
    if rows.empty:
        section.blocks.append(Para("No finished no-V2V runs."))
        return section
    decel = sweep.full_decel_mps2
    speeds = sorted(rows["speed_mph"].unique())
    figure = plots.warning_map(
        rows, full_braking_line(speeds, decel), sweep.figure(figures, "warning_map"),
        title="Without V2V: outcome over speed x the AV's own warning time",
        marked=rows[(rows["latency_s"] - DEFAULT_LATENCY_S).abs() < 1e-9], paper=paper_points(),
    )  # fmt: skip
    brackets = []
    table = []
    for speed in speeds:
        part = rows[rows["speed_mph"] == speed]
        hit, clear = part[part["collision"]], part[~part["collision"]]
        limit = speed * MPH_TO_MPS / (2.0 * decel)
        longest_hit = float(hit["warning_s"].max()) if len(hit) else math.nan
        shortest_clear = float(clear["warning_s"].min()) if len(clear) else math.nan
        if hit.empty:
            told = f"no collision down to {shortest_clear:.2f} s"
        else:
            told = f"a collision up to {longest_hit:.2f} s" + (
                f", none from {shortest_clear:.2f} s" if len(clear) else ", at every tested warning"
            )
        brackets.append(f"{speed:g} mph {told} (full braking needs {limit:.2f} s)")
        table.append({"speed (mph)": value_text(speed), "runs": len(part), "collisions": len(hit),
                      "longest warning with a collision (s)": num(longest_hit),
                      "shortest warning without (s)": num(shortest_clear), "full braking needs (s)": num(limit)})  # fmt: skip
    section.headlines.append(
        f"{sweep.name}, `no_v2v`, paper scene, the AV's own warning time (strike time minus its first valid TTC)"
        f" against the outcome: {'; '.join(brackets)}."
    )
    section.blocks += [
        Image(figure, "Each no-V2V run: its speed and the AV's own warning (dot colour: impact speed; ring: no collision); dashed: the warning full braking needs, v/2a; circled: the default sensor (0.1 s confirmation); crosses: the paper's PreScan runs at their first TTC, a warning of practically zero; a run detected only after the strike time, or never, is drawn at 0."),
        Table(pd.DataFrame(table)),
    ]  # fmt: skip
    return section


def applies(sweep: SweepData) -> bool:
    """The AV's own warning swept alone, no_v2v among the strategies."""
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    return swept == [WARNING_KEY] and "no_v2v" in set(sweep.summary["strategy"])


def section(sweep: SweepData, figures: Path) -> Section:
    return warning_map_section(sweep, figures)
