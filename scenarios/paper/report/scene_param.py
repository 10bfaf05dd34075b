"""V2V's lead against one swept scene key (where the pedestrian stands, the transmitter's size)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import plots
from analysis.aggregate import one_run_per_point
from analysis.report import (
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    num,
    numeric,
    speeds_text,
    value_text,
)


def scene_rows(summary: pd.DataFrame, param: str) -> pd.DataFrame:
    """Per speed and value of `param` (one run each, or identical replications): V2V's first TTC
    and peak pressure, its lead (the no-V2V AV's detected time minus the V2V AV's), the no-V2V
    impact speed (0 without a collision) and whether each collided."""
    ok = finished_runs(summary)
    keys = ["speed_mph", param]
    v2v = one_run_per_point(ok[ok["strategy"] == "v2v"], keys)
    own = one_run_per_point(ok[ok["strategy"] == "no_v2v"], keys)
    if v2v is None or own is None or v2v.empty or own.empty:
        return pd.DataFrame()
    both = v2v.merge(own, on=keys, suffixes=("", "_own"))
    return (
        pd.DataFrame(
            {
                "speed_mph": both["speed_mph"].astype(float),
                param: both[param].astype(float),
                "first_ttc_s": both["first_ttc_s"].astype(float),
                "lead_s": both["detected_time_s_own"].astype(float) - both["detected_time_s"].astype(float),
                "max_pressure_bar": both["max_pressure_bar"].astype(float),
                "impact_speed_mps": both["impact_speed_mps_own"]
                .astype(float)
                .where(both["collision_own"].astype(bool), 0.0),
                "v2v_collision": both["collision"].astype(bool),
                "own_collision": both["collision_own"].astype(bool),
            }
        )
        .sort_values(keys, kind="mergesort")
        .reset_index(drop=True)
    )


def largest_step(rows: pd.DataFrame, param: str, column: str) -> tuple[float, float, float, float]:
    """Where `column` changes most between neighbouring values of `param` (one speed's rows): the
    two values and the column's values there."""
    part = rows.sort_values(param)
    steps = part[column].diff().abs().to_numpy()
    i = int(np.nanargmax(steps)) if len(part) > 1 else 0
    before, after = part.iloc[max(i - 1, 0)], part.iloc[i]
    return float(before[param]), float(after[param]), float(before[column]), float(after[column])


def scene_param_section(sweep: SweepData, param: str, figures: Path) -> Section:
    """The paper scene against one swept scene quantity (e.g. where the pedestrian waits): per speed
    V2V's first TTC, its lead, its peak pressure and the no-V2V outcome, with where the first TTC
    jumps (the sphere model's boundary makes it jump, not drift)."""
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    rows = scene_rows(sweep.summary, param)
    if rows.empty:
        section.blocks.append(Para("No finished runs with one outcome per point of both strategies."))
        return section
    name = param.removeprefix("scene.")
    figure = plots.scene_param_panels(
        rows, param, sweep.figure(figures, "scene_panels"), x_label=name,
        title=f"Paper scene against {name}: V2V's first TTC, lead and peak pressure; the no-V2V impact",
    )  # fmt: skip
    jumps = []
    for speed in sorted(rows["speed_mph"].unique()):
        a, b, ttc_a, ttc_b = largest_step(rows[rows["speed_mph"] == speed], param, "first_ttc_s")
        jumps.append(f"{speed:g} mph between {a:g} and {b:g} ({ttc_a:.2f} -> {ttc_b:.2f} s)")
    collided = rows[rows["own_collision"]]
    section.headlines += [
        f"{sweep.name}, `v2v`, paper scene against {name}: the first valid TTC changes most"
        f" at {'; '.join(jumps)}.",
        f"{sweep.name}, `no_v2v`, paper scene against {name}: "
        + (
            "no collision at any tested value."
            if collided.empty
            else "collisions at "
            + "; ".join(
                f"{speed:g} mph "
                + (
                    "at every tested value"
                    if len(part) == (rows["speed_mph"] == speed).sum()
                    else f"for {name} {speeds_text(part[param].tolist())}"
                )
                for speed, part in collided.groupby("speed_mph")
            )
            + "."
        )
        + f" With V2V: {int(rows['v2v_collision'].sum())} collisions in {len(rows)} points.",
    ]
    table = pd.DataFrame(
        {
            "speed (mph)": rows["speed_mph"].map(value_text),
            name: rows[param].map(value_text),
            "V2V first TTC (s)": rows["first_ttc_s"].map(lambda v: num(v)),
            "V2V lead (s)": rows["lead_s"].map(lambda v: num(v)),
            "V2V peak pressure (bar)": rows["max_pressure_bar"].map(lambda v: num(v, 0)),
            "no-V2V impact (m/s)": rows["impact_speed_mps"].map(lambda v: num(v, 1)),
        }
    )
    section.blocks += [
        Image(figure, f"Against {name}, one line per speed: V2V's first valid TTC, its lead over the AV's own sensor, the V2V AV's peak pressure, and the no-V2V AV's impact speed (0: no collision)."),
        Table(table),
    ]  # fmt: skip
    return section


def applies(sweep: SweepData) -> bool:
    """One numeric scene key swept, both v2v and no_v2v run."""
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    return (
        len(swept) == 1
        and swept[0].startswith("scene.")
        and numeric(sweep.grid[swept[0]])
        and {"v2v", "no_v2v"} <= set(sweep.summary["strategy"])
    )


def section(sweep: SweepData, figures: Path) -> Section:
    return scene_param_section(sweep, next(k for k in sweep.grid if k.startswith("scene.")), figures)
