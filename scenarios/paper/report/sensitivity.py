"""Collisions against one swept V2V latency or loss: how much each strategy tolerates."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from analysis import plots
from analysis.aggregate import identical, wilson_ci
from analysis.report import (
    NAMES,
    Block,
    Heading,
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    num,
    pct,
    quantity_text,
    reference_speed,
    speeds_text,
    strategies_in,
    value_text,
)
from v2v_controller.strategy import uses_v2v


def paper_cells(summary: pd.DataFrame, param: str) -> pd.DataFrame:
    """One row per (strategy, speed, value) of the paper scene's finished runs: runs, collisions,
    whether the replications were identical, the collision rate with its Wilson interval (NaN
    bounds for one run or identical runs: no sampling to bound), the largest impact speed and the
    smallest footprint gap.
    """
    rows = []
    for (strategy, speed, value), group in finished_runs(summary).groupby(
        ["strategy", "speed_mph", param], sort=True
    ):
        events = int(group["collision"].astype(float).fillna(0).sum())
        same = identical(group)
        rate, low, high = wilson_ci(events, len(group))
        if same or len(group) == 1:
            low = high = math.nan
        impact = group.loc[group["collision"].astype(bool), "impact_speed_mps"]
        rows.append(
            {
                "strategy": strategy, "speed_mph": float(speed), param: float(value), "runs": len(group),
                "collisions": events, "identical": same, "collision_rate": rate,
                "collision_rate_low": low, "collision_rate_high": high,
                "impact_speed_max_mps": float(impact.max()) if len(impact) else math.nan,
                "min_gap_m": float(group["min_gap_m"].min()),
            }
        )  # fmt: skip
    return pd.DataFrame(rows)


def outcome_text(runs: int, collisions: int, same: bool) -> str:
    """A grid point's outcome: one run, identical runs (one deterministic outcome), or a count of
    independent runs.
    """
    if runs == 1:
        return "1 run, collided" if collisions else "1 run, no collision"
    if same:
        return (
            f"{runs} identical runs, all collided: one deterministic outcome"
            if collisions
            else f"{runs} identical runs, no collision"
        )
    return f"{collisions} of {runs} runs collided"


def tolerance(table: pd.DataFrame, param: str, rate: str = "collision_rate") -> dict[float, float]:
    """Per speed: the largest `param` value up to which (every smaller grid value included) no run
    collided; NaN if the smallest value already collides.
    """
    found: dict[float, float] = {}
    for speed, part in table.groupby("speed_mph"):
        best = math.nan
        for _, row in part.sort_values(param).iterrows():
            if row[rate] > 0.0:
                break
            best = float(row[param])
        found[float(speed)] = best
    return found


def tolerance_sentence(strategy: str, param: str, cells: pd.DataFrame) -> str:
    """What one strategy tolerates, speed by speed, from its cells (paper_cells): which speeds see
    no collision at any tested value, up to which value each other speed stays free of collisions
    and where its first collision is, and which tolerate none of the tested values.
    """
    values = sorted(cells[param].unique())
    label = NAMES.get(param, param)
    clear: list[float] = []
    parts: list[str] = []
    every: list[float] = []
    for speed, part in cells.groupby("speed_mph", sort=True):
        part = part.sort_values(param)
        hits = part[part["collisions"] > 0]
        if hits.empty:
            clear.append(float(speed))
            continue
        first = hits.iloc[0]
        outcome = outcome_text(int(first["runs"]), int(first["collisions"]), bool(first["identical"]))
        if len(hits) == len(part):
            every.append(float(speed))
        elif first[param] == part[param].iloc[0]:
            parts.append(
                f"at {speed:g} mph a collision already at the smallest tested value, {quantity_text(param, float(first[param]))}"
                f" ({outcome}): it tolerates none of the tested values"
            )
        else:
            safe = float(part.loc[part[param] < first[param], param].max())
            parts.append(
                f"at {speed:g} mph no collision up to {quantity_text(param, safe)}, the first at"
                f" {quantity_text(param, float(first[param]))} ({outcome})"
            )
    if every:
        parts.append(
            f"at {speeds_text(every)} mph a collision at every tested value: it tolerates none of them"
        )
    if clear:
        parts.insert(0, f"no collision at any tested value at {speeds_text(clear)} mph")
    span = f"{values[0]:g}-{values[-1]:g}" if len(values) > 1 else f"{values[0]:g}"
    return f"`{strategy}`, paper scene, {label} {span}: " + "; ".join(parts) + "."


def paper_sensitivity_section(sweep: SweepData, param: str, figures: Path) -> Section:
    """Collisions against latency or loss in the paper scene, per strategy and speed, with the
    tolerance of each.
    """
    cells = paper_cells(sweep.summary, param)
    label = NAMES[param]
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    if cells.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    ok = finished_runs(sweep.summary)
    blocks: list[Block] = []
    for strategy in strategies_in(cells):
        part = cells[cells["strategy"] == strategy]
        headline = tolerance_sentence(strategy, param, part)
        section.headlines.append(headline)
        sampled = not part["identical"].all() and (part["runs"] > 1).any()
        tol = tolerance(part, param)
        largest = float(part[param].max())
        lines = plots.rate_lines(
            part, param, "collision_rate", "speed_mph", sweep.figure(figures, f"{strategy}_lines"),
            x_label=label, y_label="share of runs with a collision",
            title=f"Paper scene, {strategy}: collision against {label} (triangles: tolerance)",
            markers={s: v for s, v in tol.items() if v < largest}, series_label="{:g} mph", bands=sampled,
        )  # fmt: skip
        heat = plots.rate_heatmap(
            part, param, "speed_mph", "collision_rate", sweep.figure(figures, f"{strategy}_heatmap"),
            x_label=label, y_label="speed (mph)", title=f"Paper scene, {strategy}: collision rate, speed x {label}",
        )  # fmt: skip
        table = pd.DataFrame(
            {
                "strategy": part["strategy"],
                "speed (mph)": part["speed_mph"].map(value_text),
                label: part[param].map(value_text),
                "outcome": [
                    outcome_text(int(r.runs), int(r.collisions), bool(r.identical)) for r in part.itertuples()
                ],
                "95 % interval": [
                    "-"
                    if not math.isfinite(r.collision_rate_low)
                    else f"[{pct(r.collision_rate_low)}, {pct(r.collision_rate_high)}]"
                    for r in part.itertuples()
                ],
                "largest impact speed (m/s)": part["impact_speed_max_mps"].map(lambda v: num(v)),
                "closest gap (m)": part["min_gap_m"].map(lambda v: num(v)),
            }
        )
        blocks += [
            Heading(f"Strategy `{strategy}`", 3),
            Image(lines, f"`{strategy}`: share of runs with an AV-pedestrian collision against {label}, per speed"
                  + ("; bands are 95 % Wilson intervals over the seeds." if sampled else " (one outcome per point: no interval).")),
            Image(heat, f"`{strategy}`: collision rate over speed x {label}."),
            Table(table),
        ]  # fmt: skip
        if uses_v2v(strategy) and "v2v_first_arrival_s" in ok.columns:
            blocks += _why(ok[ok["strategy"] == strategy], param, label)
    reps = sweep.replications
    section.blocks += [
        Para(f"{len(ok)} finished runs ({reps} seed{'s' if reps > 1 else ''} per point)."),
        *blocks,
    ]
    return section


def _why(ok: pd.DataFrame, param: str, label: str) -> list[Block]:
    """At the reference speed: when the first message arrives, when the AV has a valid TTC, and
    its closest gap, at each value (means over seeds).
    """
    if ok.empty:
        return []
    reference = reference_speed(ok["speed_mph"].astype(float).unique().tolist())
    at_ref = ok[ok["speed_mph"] == reference].groupby(param)
    detail = pd.DataFrame(
        {
            label: [value_text(v) for v in at_ref.groups],
            "first V2V arrival (s)": [num(v) for v in at_ref["v2v_first_arrival_s"].mean()],
            "first valid TTC (s)": [num(v) for v in at_ref["detected_time_s"].mean()],
            "source": list(at_ref["detected_source"].agg(lambda v: ", ".join(sorted(set(map(str, v)))))),
            "closest gap (m)": [num(v) for v in at_ref["min_gap_m"].mean()],
            "collisions": [
                f"{int(c)}/{n}" for c, n in zip(at_ref["collision"].sum(), at_ref.size(), strict=True)
            ],
        }
    )
    return [
        Para(
            f"At {reference:g} mph, by {label} (means over seeds; source: where the first valid TTC came from):"
        ),
        Table(detail),
    ]


def _param(sweep: SweepData) -> str | None:
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    params = [k for k in swept if k in ("latency_s", "loss_probability")]
    return params[0] if len(params) == 1 and len(swept) == 1 else None


def applies(sweep: SweepData) -> bool:
    """A grid that varies one V2V latency or loss (besides speed and strategy)."""
    return _param(sweep) is not None


def section(sweep: SweepData, figures: Path) -> Section:
    param = _param(sweep)
    assert param is not None  # applies() said so
    return paper_sensitivity_section(sweep, param, figures)
