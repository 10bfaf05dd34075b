"""The paper family's outputs and report sections: its Table 2 and figures written into a sweep's
folder (build_paper_outputs), and the report's sections for a paper sweep (section_for): Table 2
beside the paper's, or the collisions against one swept V2V parameter, or a table per grid point.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import plots
from analysis.aggregate import identical, one_run_per_point, wilson_ci
from analysis.io import read_series, read_summary, series_path, write_text_atomic
from analysis.paper_data import paper_table2
from analysis.plots import figure7, speed_pressure, sweep_overview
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
    generic_section,
    num,
    numeric,
    pct,
    pick_speed,
    quantity_text,
    reference_speed,
    span_text,
    speeds_text,
    strategies_in,
    value_text,
    with_added_measures,
)
from analysis.table2 import TABLE2_INTRO, table2_frame, table2_markdown
from scenarios.paper.measures import MEASURE_SET
from v2v_controller.strategy import uses_v2v
from v2v_controller.units import MPH_TO_MPS, PED_WIDTH_M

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


# Paper scene x latency / loss ---------------------------------------------------------------------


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


# Density x strategy ---------------------------------------------------------------------------------


WARNING_KEY = "sensor.detection_latency_s"
"""The swept key of the warning-time map: the sensor's confirmation latency moves the AV's own first
detection, and so its warning, without moving anything else."""
DEFAULT_LATENCY_S = 0.1  # sensor.detection_latency_s's default (v2v_controller.sensor.SensorConfig)


BRAKING_KEY = "braking.enabled"
"""A sweep that runs each placement with the AV's braking off too is a worst-case search: the
braking-off run checks that an unbraked AV strikes the pedestrian there with its front."""
FRONT_STRIKE_SLACK_S = 0.02
"""A front strike: the braking-off run's first contact no later than the strike time plus the time
the front bumper takes to pass the pedestrian's half body along the road (its width: it walks
across) and one step. Later, the pedestrian walked into the AV's side or rear: no strike by the
unbraked AV's front, and no valid placement."""


def worst_rows(sweep: SweepData) -> tuple[pd.DataFrame, list[str]]:
    """Per speed and placement (every swept key but speed, strategy and braking): whether the
    unbraked AV struck, the AV's own warning without V2V, and both strategies' outcomes."""
    ok = finished_runs(sweep.summary)
    keys = [k for k in sweep.grid if k not in ("speed_mph", "strategy", BRAKING_KEY)]
    point = ["speed_mph", *keys]
    braking = ok[BRAKING_KEY].astype(bool)
    unbraked = ok[~braking]
    front_by_s = (
        unbraked["strike_time_s"]
        + PED_WIDTH_M / 2.0 / (unbraked["speed_mph"].astype(float) * MPH_TO_MPS)
        + FRONT_STRIKE_SLACK_S
    )
    unbraked = unbraked.assign(
        struck=unbraked["collision"].astype(bool) & (unbraked["collision_time_s"] <= front_by_s + 1e-9)
    )[[*point, "struck"]]
    own = ok[braking & (ok["strategy"] == "no_v2v")]
    v2v = ok[braking & (ok["strategy"] == "v2v")]
    own = own.assign(warning_s=own["strike_time_s"] - own["detected_time_s"])[
        [*point, "warning_s", "collision", "impact_speed_mps", "detected_time_s"]
    ]
    both = own.merge(unbraked, on=point).merge(
        v2v[[*point, "collision", "first_ttc_s", "detected_time_s", "max_pressure_bar"]], on=point,
        how="left", suffixes=("", "_v2v"),
    )  # fmt: skip
    both["lead_s"] = both["detected_time_s"] - both["detected_time_s_v2v"]
    return both.sort_values(point, kind="mergesort").reset_index(drop=True), keys


def _placement(row: pd.Series, keys: list[str]) -> str:
    return ", ".join(f"{k.split('.', 1)[1]} {value_text(row[k])}" for k in keys)


def worst_case_section(sweep: SweepData, figures: Path) -> Section:
    """The worst-case search: per speed, among the searched placements where an unbraked AV strikes
    the pedestrian, the one that leaves the AV's own sensor the least warning, and what each
    strategy does there; drawn on the warning-time map of every valid placement."""
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    rows, keys = worst_rows(sweep)
    if rows.empty:
        section.blocks.append(Para("No finished runs with all three of no_v2v, v2v and braking off."))
        return section
    valid = rows[rows["struck"].astype(bool)]
    picked = []
    for speed in sorted(rows["speed_mph"].unique()):
        part = valid[valid["speed_mph"] == speed]
        if part.empty:
            continue
        picked.append(part.loc[part["warning_s"].idxmin()])
    worst = pd.DataFrame(picked)
    figure = _worst_map(sweep, valid, worst, figures)
    searched = rows.groupby("speed_mph").size()
    struck = valid.groupby("speed_mph").size()
    own_hits = worst[worst["collision"].astype(bool)]
    v2v_hits = worst[worst["collision_v2v"].astype(bool)]
    section.headlines += [
        f"{sweep.name}, `no_v2v`, paper scene, worst case of {int(searched.max())} placements searched per speed"
        f" (those where an unbraked AV's front strikes: {int(struck.min())}-{int(struck.max())}): the least own warning is "
        + "; ".join(
            f"{r.speed_mph:g} mph {r.warning_s:.2f} s"
            + (f" (a collision at {r.impact_speed_mps:.1f} m/s)" if r.collision else " (no collision)")
            for r in worst.itertuples()
        )
        + f"; collisions at {speeds_text(own_hits['speed_mph'].tolist()) or 'no'} mph.",
        f"{sweep.name}, `v2v`, paper scene, in each speed's worst placement: "
        + (
            "no collision at any speed"
            if v2v_hits.empty
            else f"collisions at {speeds_text(v2v_hits['speed_mph'].tolist())} mph"
        )
        + f"; first valid TTC {span_text(worst['first_ttc_s'].min(), worst['first_ttc_s'].max())}, lead over the"
        f" AV's own sensor {span_text(worst['lead_s'].min(), worst['lead_s'].max())}.",
    ]
    table = pd.DataFrame(
        {
            "speed (mph)": worst["speed_mph"].map(value_text),
            "worst placement": [_placement(r, keys) for _, r in worst.iterrows()],
            "own warning (s)": worst["warning_s"].map(lambda v: num(v)),
            "no-V2V outcome": [
                f"collision, {r.impact_speed_mps:.1f} m/s" if r.collision else "no collision"
                for r in worst.itertuples()
            ],
            "V2V outcome": ["collision" if r.collision_v2v else "no collision" for r in worst.itertuples()],
            "V2V first TTC (s)": worst["first_ttc_s"].map(lambda v: num(v)),
            "V2V lead (s)": worst["lead_s"].map(lambda v: num(v)),
            "placements struck unbraked": [
                f"{int(struck[s])} of {int(searched[s])}" for s in worst["speed_mph"]
            ],
        }
    )
    bounds = []
    for key in keys:
        values = [v for v in sweep.grid[key] if isinstance(v, int | float)]
        if not values:
            continue
        at = sorted({value_text(v) for v in worst[key] if v in (min(values), max(values))})
        if at:
            bounds.append(
                f"`{key}` at {', '.join(at)} (searched {value_text(min(values))} to {value_text(max(values))})"
            )
    section.blocks += [
        Para(
            ("The worst placements sit at the edge of the searched space in " + "; ".join(bounds) + ": a wider"
             " space could leave less warning there; the search supports 'worst' only within these bounds.")
            if bounds else "Every worst placement lies inside the searched space."
        ),
        Image(figure, "Each valid placement's no-V2V run: its speed and the AV's own warning (dot colour: impact speed; ring: no collision); circled: the worst placement per speed; dashed: the warning full braking needs, v/2a; crosses: the paper's PreScan runs at their first TTC."),
        Para(
            "Searched: every combination of "
            + "; ".join(f"`{k}` {', '.join(value_text(v) for v in sweep.grid[k])}" for k in keys)
            + "; a placement counts only if, with the AV's braking off, its front struck the pedestrian"
            " (not the pedestrian walking into its side or rear). The worst value of a dimension is only as"
            " fine as its grid: between two grid values a placement may leave a little less."
        ),
        Table(table),
    ]  # fmt: skip
    return section


def _worst_map(sweep: SweepData, valid: pd.DataFrame, worst: pd.DataFrame, figures: Path) -> Path:
    """The warning-time map of the search's valid placements (no V2V), the worst circled."""

    def points(rows: pd.DataFrame) -> pd.DataFrame:
        collided = rows["collision"].astype(bool)
        return pd.DataFrame(
            {
                "speed_mph": rows["speed_mph"].astype(float),
                "warning_s": rows["warning_s"].astype(float),
                "collision": collided,
                "impact_speed_mps": rows["impact_speed_mps"].astype(float).where(collided, 0.0),
            }
        )

    return plots.warning_map(
        points(valid), _full_braking_line(sorted(valid["speed_mph"].unique()), sweep.full_decel_mps2),
        sweep.figure(figures, "worst_map"),
        title="Worst-case search without V2V: each valid placement's own warning and outcome",
        marked=points(worst), paper=_paper_points(), marked_label="the worst placement per speed",
    )  # fmt: skip


def _full_braking_line(speeds: list[float], decel_mps2: float) -> pd.DataFrame:
    """The warning a stop from each speed at full braking needs, v/2a (s)."""
    return pd.DataFrame(
        {"speed_mph": speeds, "warning_s": [s * MPH_TO_MPS / (2.0 * decel_mps2) for s in speeds]}
    )


def _paper_points() -> pd.DataFrame:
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
        rows, _full_braking_line(speeds, decel), sweep.figure(figures, "warning_map"),
        title="Without V2V: outcome over speed x the AV's own warning time",
        marked=rows[(rows["latency_s"] - DEFAULT_LATENCY_S).abs() < 1e-9], paper=_paper_points(),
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


def _grid_table(sweep: SweepData, ok: pd.DataFrame, keys: list[str], section: Section) -> pd.DataFrame:
    """Per grid point its runs, their outcome and the smallest gap; per strategy a headline."""
    frame = pd.DataFrame(
        [
            {
                **dict(zip(keys, key if isinstance(key, tuple) else (key,), strict=True)),
                "runs": len(group),
                "outcome": outcome_text(
                    len(group), int(group["collision"].astype(bool).sum()), identical(group)
                ),
                "smallest gap (m)": float(group["min_gap_m"].min()),
            }
            for key, group in ok.groupby(keys, sort=True)
        ]
    )
    for strategy in strategies_in(ok):
        runs = ok[ok["strategy"] == strategy]
        section.headlines.append(
            f"{sweep.name}, `{strategy}`, paper scene: a collision in {int(runs['collision'].astype(bool).sum())}"
            f" of {len(runs)} runs (see its table for where)."
        )
    return frame


def section_for(sweep: SweepData, figures: Path) -> Section:
    """Pick the analysis that fits the paper sweep's grid; measures added to the family follow as
    a table per grid point."""
    return with_added_measures(_analysis(sweep, figures), sweep, MEASURE_SET.extra, "paper")


def _analysis(sweep: SweepData, figures: Path) -> Section:
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    params = [k for k in swept if k in ("latency_s", "loss_probability")]
    if len(params) == 1 and len(swept) == 1:
        return paper_sensitivity_section(sweep, params[0], figures)
    if BRAKING_KEY in swept and {True, False} <= set(sweep.grid[BRAKING_KEY]):
        return worst_case_section(sweep, figures)
    if swept == [WARNING_KEY] and "no_v2v" in set(sweep.summary["strategy"]):
        return warning_map_section(sweep, figures)
    if (
        len(swept) == 1
        and swept[0].startswith("scene.")
        and numeric(sweep.grid[swept[0]])
        and {"v2v", "no_v2v"} <= set(sweep.summary["strategy"])
    ):
        return scene_param_section(sweep, swept[0], figures)
    if not swept and not sweep.unknown_keys:
        ok = finished_runs(sweep.summary)
        runs = one_run_per_point(ok, ["speed_mph", "strategy"]) if not ok.empty else None
        if runs is not None:
            return paper_table2_section(sweep, runs, figures)
    return generic_section(sweep, _grid_table)
