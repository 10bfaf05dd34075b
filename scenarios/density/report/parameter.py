"""Collisions (and their company) against one swept numeric traffic or V2V key."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from analysis import plots
from analysis.metrics import aggregate
from analysis.report import (
    NAMES,
    Block,
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    mean_text,
    numeric,
    pct,
    quantity_text,
    row_rate,
    strategies_in,
    value_text,
)
from scenarios.density.measures import declared
from scenarios.density.report.pairing import paired_comparisons
from scenarios.density.report.text import agg_rate, compare


def density_param_section(sweep: SweepData, param: str, figures: Path) -> Section:
    """Collision rate (and its company) against `param`, one series per combination of the speeds
    and strategies the sweep varies (or per strategy when both are fixed).
    """
    ok = finished_runs(sweep.summary)
    label = NAMES.get(param, param)
    keys = [k for k in ("speed_mph", "strategy", param) if k in ok.columns]
    table = aggregate(ok, keys, declared())
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    if table.empty:
        section.blocks.append(Para("No finished runs."))
        return section

    def name(row: pd.Series) -> str:
        return f"{row['speed_mph']:g} mph, `{row['strategy']}`"

    table = table.assign(series=table.apply(name, axis=1))
    blocks: list[Block] = []
    lines = plots.rate_lines(
        table, param, "collision_rate", "series", sweep.figure(figures, "lines"),
        x_label=label, y_label="AV-pedestrian collisions per encounter",
        title=f"Random traffic: collisions per encounter against {label}",
    )  # fmt: skip
    blocks.append(
        Image(
            lines,
            f"Collisions per AV-pedestrian encounter against {label}, per speed and strategy"
            " (pooled over seeds, 95 % intervals with the runs' design effect).",
        )
    )
    for strategy in strategies_in(table):
        part = table[table["strategy"] == strategy]
        if part["speed_mph"].nunique() > 1 and part[param].nunique() > 1:
            heat = plots.rate_heatmap(
                part, param, "speed_mph", "collision_rate", sweep.figure(figures, f"{strategy}_heatmap"),
                x_label=label, y_label="speed (mph)",
                title=f"Random traffic, {strategy}: collisions per encounter, speed x {label}",
            )  # fmt: skip
            blocks.append(Image(heat, f"`{strategy}`: collisions per encounter over speed x {label}."))
    rows = []
    for _, row in table.iterrows():
        rows.append(
            {
                **{NAMES.get(k, k): value_text(row[k]) for k in keys},
                "runs": int(row["runs"]),
                "collisions / encounters": row_rate(row, "collision_rate"),
                "conflicts": pct(row["conflict_rate"]),
                "encounters per run": mean_text(row, "encounters", 1),
                "V2V first": row_rate(row, "v2v_first_rate") if "v2v_first_rate" in row else "n/a",
                "lead time (s)": mean_text(row, "lead_time_mean_s"),
                "rear-end conflicts / followed episodes": pct(row.get("rear_end_conflict_rate", math.nan)),
                "V2V delivered per run": mean_text(row, "messages_delivered", 0),
            }
        )  # fmt: skip
    headlines = []
    for series, part in table.groupby("series", sort=False):
        ordered = part.sort_values(param)
        first, last = ordered.iloc[0], ordered.iloc[-1]
        headlines.append(
            f"{sweep.name}, {series}: collisions per encounter {row_rate(first, 'collision_rate')} with"
            f" {quantity_text(param, float(first[param]))}, {row_rate(last, 'collision_rate')} with"
            f" {quantity_text(param, float(last[param]))}"
            + (
                f" ({'the 95 % intervals overlap' if compare(agg_rate(first), agg_rate(last)).startswith('not') else 'the 95 % intervals are apart'})"
                if len(ordered) > 1
                else ""
            )
            + "."
        )
    by = {s: ok[ok["strategy"] == s] for s in strategies_in(ok)}
    varying = [k for k in ("speed_mph", param) if k in ok and ok[k].nunique() > 1]
    paired, paired_blocks = paired_comparisons(sweep, ok, by, groups=varying)
    headlines += [f"{sweep.name}: {text}" for text in paired]
    section.headlines += headlines
    section.blocks += [*blocks, Table(pd.DataFrame(rows)), *paired_blocks]
    return section


def swept_parameter(sweep: SweepData) -> str | None:
    """The one numeric key the grid varies besides speed and strategy, if there is one."""
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    if len(swept) == 1 and not sweep.unknown_keys and numeric(sweep.grid[swept[0]]):
        return swept[0]
    return None


def applies(sweep: SweepData) -> bool:
    return swept_parameter(sweep) is not None


def section(sweep: SweepData, figures: Path) -> Section:
    param = swept_parameter(sweep)
    assert param is not None  # applies() said so
    return density_param_section(sweep, param, figures)
