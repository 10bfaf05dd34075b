"""The report of the sensitivity sweeps: reads sweep folders, aggregates over seeds, draws the
figures and states each finding with its numbers, as Markdown and as self-contained HTML.

`write_findings(root)` takes a folder that is itself a sweep's output (summary.csv, manifest.json)
or holds several of them (e.g. one per shipped sweep), and writes root/report.md, root/report.html
(figures embedded) and root/figures/*.png. What each sweep yields depends on its grid:
- paper scene x latency or loss: collision rate against it per speed, the tolerance (the largest
  value up to which V2V avoids every collision at that speed), a speed x value heatmap;
- density x strategy (x speed): pedestrian collisions, conflicts, rear-end conflicts, braking
  peaks and follower measures by strategy, with the answer to "does proportional braking lower the
  risk behind?";
- density x any other swept key (penetration, flow, latency, loss, parked cars): collision rate
  against it, per speed (heatmap) or per strategy;
- anything else: the aggregated table.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis import plots
from analysis.aggregate import aggregate, clustered_rate_ci, mean_ci, wilson_ci
from analysis.io import MANIFEST_FILE, SUMMARY_FILE, read_summary, write_text_atomic

COLUMN_OF: dict[str, str] = {
    "scene.av_speed_mph": "speed_mph",
    "run.strategy": "strategy",
    "v2v.latency_s": "latency_s",
    "v2v.loss_probability": "loss_probability",
    "v2v.latency_distribution": "latency_distribution",
    "density.equipped_share": "equipped_share",
    "density.flow_veh_per_h_per_lane": "flow_veh_per_h_per_lane",
    "density.av_share": "av_share",
    "density.ped_rate_per_h": "ped_rate_per_h",
    "density.parked_per_side": "parked_per_side",
}
"""Grid keys the report understands, and the summary column that holds each."""

NAMES: dict[str, str] = {
    "speed_mph": "speed (mph)",
    "latency_s": "V2V latency (s)",
    "loss_probability": "V2V loss probability",
    "equipped_share": "V2V penetration (share of non-AV vehicles equipped)",
    "flow_veh_per_h_per_lane": "flow (veh/h/lane)",
    "av_share": "AV share",
    "ped_rate_per_h": "pedestrians per hour and crossing",
    "parked_per_side": "parked cars per kerb side",
}

STRATEGY_ORDER = ("no_v2v", "v2v", "v2v_full_brake")


# Document blocks, rendered to Markdown and HTML alike ---------------------------------------------


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Para:
    text: str


@dataclass(frozen=True)
class Bullets:
    items: tuple[str, ...]


@dataclass(frozen=True)
class Table:
    frame: pd.DataFrame


@dataclass(frozen=True)
class Image:
    path: Path
    caption: str


Block = Heading | Para | Bullets | Table | Image


@dataclass
class Section:
    """A sweep's part of the report: its blocks and its headline findings (for the summary)."""

    title: str
    blocks: list[Block] = field(default_factory=list)
    headlines: list[str] = field(default_factory=list)


def to_markdown(blocks: Sequence[Block], base: Path) -> str:
    """Markdown (GitHub flavour); figures are linked relative to `base`."""
    out: list[str] = []
    for block in blocks:
        if isinstance(block, Heading):
            out.append("#" * block.level + " " + block.text)
        elif isinstance(block, Para):
            out.append(block.text)
        elif isinstance(block, Bullets):
            out.append("\n".join(f"- {item}" for item in block.items))
        elif isinstance(block, Table):
            frame = block.frame
            lines = ["| " + " | ".join(map(str, frame.columns)) + " |", "|" + "---|" * len(frame.columns)]
            lines += ["| " + " | ".join(map(str, row)) + " |" for row in frame.itertuples(index=False)]
            out.append("\n".join(lines))
        else:
            out.append(f"![{block.caption}]({block.path.relative_to(base).as_posix()})\n\n*{block.caption}*")
    return "\n\n".join(out) + "\n"


def to_html(blocks: Sequence[Block], title: str) -> str:
    """One self-contained HTML page: the figures are embedded as PNG data."""
    body: list[str] = []
    for block in blocks:
        if isinstance(block, Heading):
            body.append(f"<h{block.level}>{html.escape(block.text)}</h{block.level}>")
        elif isinstance(block, Para):
            body.append(f"<p>{_inline(block.text)}</p>")
        elif isinstance(block, Bullets):
            body.append("<ul>" + "".join(f"<li>{_inline(item)}</li>" for item in block.items) + "</ul>")
        elif isinstance(block, Table):
            head = "".join(f"<th>{html.escape(str(c))}</th>" for c in block.frame.columns)
            rows = "".join(
                "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row) + "</tr>"
                for row in block.frame.itertuples(index=False)
            )
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        else:
            data = base64.b64encode(block.path.read_bytes()).decode()
            body.append(
                f'<figure><img alt="{html.escape(block.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(block.caption)}</figcaption></figure>"
            )
    style = (
        "body{font-family:sans-serif;max-width:1000px;margin:2em auto;line-height:1.45;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0;font-size:0.9em}"
        "td,th{border:1px solid #bbb;padding:3px 7px;text-align:right}th{background:#eee}"
        "img{max-width:100%}figcaption{font-style:italic;font-size:0.9em}code{background:#f3f3f3}"
    )
    return (
        f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


def _inline(text: str) -> str:
    """Escape, then render `code` spans and **bold** (the only inline Markdown the report uses)."""
    escaped = html.escape(text)
    parts = escaped.split("`")
    for k in range(1, len(parts), 2):
        parts[k] = f"<code>{parts[k]}</code>"
    escaped = "".join(parts)
    bold = escaped.split("**")
    for k in range(1, len(bold), 2):
        bold[k] = f"<b>{bold[k]}</b>"
    return "".join(bold)


# Reading sweeps -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepData:
    """One sweep's output folder: its name, description, grid (summary columns -> values) and rows."""

    name: str
    folder: Path
    description: str
    grid: dict[str, list[Any]]
    unknown_keys: tuple[str, ...]
    replications: int
    summary: pd.DataFrame

    @property
    def title(self) -> str:
        return f"{self.name}: {self.description}" if self.description else self.name

    @property
    def scenario(self) -> str:
        return "density" if "scenario" in self.summary.columns else "paper"


def find_sweeps(root: Path) -> list[SweepData]:
    """The sweep folders at `root` (itself, or its direct subfolders), in name order."""
    folders = [root] if (root / SUMMARY_FILE).is_file() else []
    folders += sorted(p for p in root.iterdir() if p.is_dir() and (p / SUMMARY_FILE).is_file())
    sweeps = []
    for folder in folders:
        manifest: dict[str, Any] = {}
        if (folder / MANIFEST_FILE).is_file():
            manifest = json.loads((folder / MANIFEST_FILE).read_text())
        grid_keys = manifest.get("grid", {})
        grid = {COLUMN_OF[k]: list(v) for k, v in grid_keys.items() if k in COLUMN_OF}
        unknown = tuple(k for k in grid_keys if k not in COLUMN_OF)
        sweeps.append(
            SweepData(
                name=str(manifest.get("sweep", folder.name)),
                folder=folder,
                description=str(manifest.get("description", "")),
                grid=grid,
                unknown_keys=unknown,
                replications=int(manifest.get("replications", 1)),
                summary=read_summary(folder),
            )
        )
    return sweeps


# Formatting -----------------------------------------------------------------------------------------


def _pct(rate: float) -> str:
    return "n/a" if not math.isfinite(rate) else f"{100.0 * rate:.1f} %"


def _rate_text(rate: float, low: float, high: float, events: int, trials: int) -> str:
    if trials == 0:
        return "no trials"
    return f"{_pct(rate)} [{_pct(low)}, {_pct(high)}] ({events}/{trials})"


def _row_rate(row: pd.Series, name: str) -> str:
    """A pooled rate of an aggregated row (analysis.aggregate) as text."""
    return _rate_text(
        row[name],
        row[f"{name}_low"],
        row[f"{name}_high"],
        int(row[f"{name}_events"]),
        int(row[f"{name}_trials"]),
    )


def _num(value: float, digits: int = 2) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"


def _mean_text(row: pd.Series, name: str, digits: int = 2) -> str:
    mean, low, high = row.get(f"{name}_mean"), row.get(f"{name}_low"), row.get(f"{name}_high")
    if mean is None or not math.isfinite(mean):
        return "n/a"
    if not (math.isfinite(low) and math.isfinite(high)):
        return _num(mean, digits)
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _value(v: Any) -> str:
    return f"{v:g}" if isinstance(v, int | float) else str(v)


def _ok(summary: pd.DataFrame) -> pd.DataFrame:
    return summary[summary["error"].fillna("").astype(str) == ""]


def _failed_note(sweep: SweepData) -> list[Block]:
    failed = len(sweep.summary) - len(_ok(sweep.summary))
    if not failed:
        return []
    return [
        Para(
            f"**{failed} of {len(sweep.summary)} runs failed** and are left out; see `{sweep.folder}/store`."
        )
    ]


# Paper scene x latency / loss ---------------------------------------------------------------------


def paper_rates(summary: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """Collision rate per group of the paper scene's runs (one AV, one pedestrian: a run is a trial)."""
    rows = []
    for key, group in _ok(summary).groupby(list(by), sort=True):
        key = key if isinstance(key, tuple) else (key,)
        events = int(group["collision"].astype(float).fillna(0).sum())
        rate, low, high = wilson_ci(events, len(group))
        impact = group.loc[group["collision"].astype(bool), "impact_speed_mps"]
        rows.append(
            {
                **dict(zip(by, key, strict=True)),
                "collision_rate": rate, "collision_rate_low": low, "collision_rate_high": high,
                "collisions": events, "runs": len(group),
                "impact_speed_max_mps": float(impact.max()) if len(impact) else math.nan,
                "min_gap_m": float(group["min_gap_m"].min()),
            }
        )  # fmt: skip
    return pd.DataFrame(rows)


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


def _quantity(param: str, value: float) -> str:
    """A swept value in a sentence: '0.75 s of latency', 'loss 0.3', ..."""
    text = {
        "latency_s": "{:g} s of latency",
        "loss_probability": "a loss probability of {:g}",
        "equipped_share": "a penetration of {:.0%}",
        "flow_veh_per_h_per_lane": "{:g} veh/h/lane",
        "av_share": "an AV share of {:.0%}",
        "parked_per_side": "{:g} parked cars per side",
    }.get(param, param + " {:g}")
    return text.format(value)


def paper_sensitivity_section(sweep: SweepData, param: str, figures: Path) -> Section:
    """Collision against latency or loss in the paper scene, per speed, with the tolerance."""
    table = paper_rates(sweep.summary, ["speed_mph", param])
    label = NAMES[param]
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    if table.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    tol = tolerance(table, param)
    largest = max(sweep.grid.get(param, table[param].tolist()))
    lines = plots.rate_lines(
        table, param, "collision_rate", "speed_mph", figures / f"{sweep.name}_lines.png",
        x_label=label, y_label="share of runs with a collision",
        title=f"Paper scene: collision against {label} (triangles: tolerance)",
        markers={s: v for s, v in tol.items() if v < largest}, series_label="{:g} mph",
        bands=sweep.replications > 1,
    )  # fmt: skip
    heat = plots.rate_heatmap(
        table, param, "speed_mph", "collision_rate", figures / f"{sweep.name}_heatmap.png",
        x_label=label, y_label="speed (mph)", title=f"Paper scene: collision rate, speed x {label}",
    )  # fmt: skip
    rows = []
    for speed in sorted(tol):
        part = table[table["speed_mph"] == speed]
        colliding = part[part["collision_rate"] > 0]
        value = tol[speed]
        rows.append(
            {
                "speed (mph)": f"{speed:g}",
                f"tolerance ({label})": "none" if math.isnan(value) else (
                    f">= {value:g} (all tested)" if value >= largest else f"{value:g}"
                ),
                "first colliding value": _value(colliding[param].min()) if len(colliding) else "-",
                "largest impact speed (m/s)": _num(float(part["impact_speed_max_mps"].max())),
            }
        )  # fmt: skip
    finite = {s: v for s, v in tol.items() if math.isfinite(v)}
    never = [s for s, v in tol.items() if math.isnan(v)]
    limited = {s: v for s, v in finite.items() if v < largest}
    text = []
    if limited:
        worst = min(limited.values())
        worst_speeds = ", ".join(f"{s:g}" for s, v in sorted(limited.items()) if v == worst)
        safe = [s for s, v in sorted(finite.items()) if v >= largest]
        text.append(
            f"{sweep.name}: in the paper scene V2V avoids every collision with up to {_quantity(param, worst)}"
            f" at every tested speed{' that has a tolerance' if never else ''}; the tolerance is"
            f" smallest at {worst_speeds} mph"
            + (f", and no tested value causes a collision at {_speeds(safe)} mph." if safe else ".")
        )
        text.append(
            "Tolerance by speed: "
            + ", ".join(f"{s:g} mph: {_quantity(param, v)}" for s, v in sorted(finite.items()) if v < largest)
            + "."
        )
    elif finite:
        text.append(
            f"{sweep.name}: V2V avoids every collision at every tested speed with up to {_quantity(param, largest)}."
        )
    if never:
        text.append(
            f"Already at the smallest value V2V does not avoid the collision at {', '.join(f'{s:g}' for s in never)} mph."
        )
    reps = sweep.replications
    section.headlines += text[:1]
    reference = _reference_speed(table)
    ok = _ok(sweep.summary)
    at_ref = ok[ok["speed_mph"] == reference].groupby(param)
    detail = pd.DataFrame(
        {
            label: [_value(v) for v in at_ref.groups],
            "first V2V arrival (s)": [_num(v) for v in at_ref["v2v_first_arrival_s"].mean()],
            "first valid TTC (s)": [_num(v) for v in at_ref["detected_time_s"].mean()],
            "source": list(at_ref["detected_source"].agg(lambda v: ", ".join(sorted(set(v))))),
            "closest gap (m)": [_num(v) for v in at_ref["min_gap_m"].mean()],
            "collisions": [
                f"{int(c)}/{n}" for c, n in zip(at_ref["collision"].sum(), at_ref.size(), strict=True)
            ],
        }
    )
    text.append(
        f"Why, at {reference:g} mph (means over seeds): the first V2V message arrives at"
        f" {detail.iloc[0, 1]} s with {_quantity(param, float(detail.iloc[0, 0]))} and at {detail.iloc[-1, 1]} s with"
        f" {_quantity(param, float(detail.iloc[-1, 0]))}; the AV has a valid TTC at {detail.iloc[0, 2]} s and"
        f" {detail.iloc[-1, 2]} s; its closest gap to the pedestrian is {detail.iloc[0, 4]} m and {detail.iloc[-1, 4]} m."
    )
    section.blocks += [
        Para(f"{len(_ok(sweep.summary))} runs ({reps} seed{'s' if reps > 1 else ''} per point, strategy `v2v`)."),
        Bullets(tuple(text)),
        Image(lines, f"Share of runs with an AV-pedestrian collision against {label}, per speed; bands are 95 % Wilson intervals over the seeds."),
        Image(heat, f"Collision rate over speed x {label}."),
        Table(pd.DataFrame(rows)),
        Para(f"At {reference:g} mph, by {label} (means over seeds; source: where the first valid TTC came from):"),
        Table(detail),
    ]  # fmt: skip
    return section


def _speeds(speeds: Sequence[float]) -> str:
    """Speeds as text: runs of the 5 mph grid as ranges (10-55), others listed."""
    values = sorted(speeds)
    groups: list[list[float]] = []
    for v in values:
        if groups and abs(v - groups[-1][-1] - 5.0) < 1e-9:
            groups[-1].append(v)
        else:
            groups.append([v])
    return ", ".join(f"{g[0]:g}-{g[-1]:g}" if len(g) > 2 else ", ".join(f"{x:g}" for x in g) for g in groups)


def _reference_speed(table: pd.DataFrame) -> float:
    """45 mph (the paper's Figure 7 speed) if it was run, else the fastest speed run."""
    speeds = sorted(table["speed_mph"].unique())
    return 45.0 if 45.0 in speeds else float(speeds[-1])


# Density x strategy ---------------------------------------------------------------------------------


def _pooled(runs: pd.DataFrame, events: str, trials: str) -> tuple[float, float, float, int, int]:
    e = runs[events].fillna(0).to_numpy(dtype=float)
    t = runs[trials].fillna(0).to_numpy(dtype=float)
    rate, low, high, _ = clustered_rate_ci(e, t)
    return rate, low, high, int(e.sum()), int(t.sum())


def _compare(a: tuple[float, float, float, int, int], b: tuple[float, float, float, int, int]) -> str:
    """'lower', 'higher' or 'not distinguishable' for rate a against b (95 % intervals disjoint)."""
    if a[4] == 0 or b[4] == 0:
        return "not comparable"
    if a[2] < b[1]:
        return "lower"
    if a[1] > b[2]:
        return "higher"
    return "not distinguishable (the 95 % intervals overlap)"


def strategy_section(sweep: SweepData, figures: Path) -> Section:
    """The three strategies on the same random scenes: pedestrian and rear-end risk, braking."""
    ok = _ok(sweep.summary)
    table = aggregate(ok, ["speed_mph", "strategy"])
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    if table.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    panels = plots.strategy_panels(
        table, figures / f"{sweep.name}_panels.png", title=f"{sweep.name}: by strategy"
    )
    overall = aggregate(ok.assign(all="all"), ["all", "strategy"])
    bars = plots.grouped_bars(
        table, "speed_mph", "rear_end_conflict_rate", figures / f"{sweep.name}_rear_end.png",
        x_label="speed (mph)", y_label="rear-end conflicts per braking episode",
        title="Rear-end conflict rate by strategy (95 % Wilson intervals)",
    )  # fmt: skip
    by = {s: ok[ok["strategy"] == s] for s in STRATEGY_ORDER if s in set(ok["strategy"])}
    events = _event_tables(sweep)
    ped = {s: _pooled(r, "collisions", "encounters") for s, r in by.items()}
    rear = {s: _pooled(r, "rear_end_conflicts", "followed_episodes") for s, r in by.items()}
    bullets = []
    for s in by:
        row = overall[overall["strategy"] == s].iloc[0]
        runs = by[s]
        impacts = runs["impact_speed_max_mps"].dropna()
        anatomy = _collision_anatomy(sweep, events, s)
        bullets.append(
            f"`{s}`: pedestrian collisions per encounter {_rate_text(*ped[s])}"
            + (f" ({anatomy})" if anatomy else "")
            + (f", impact speeds up to {impacts.max():.1f} m/s" if len(impacts) else "")
            + f"; conflicts (sphere TTC <= 1.5 s) per encounter {_row_rate(row, 'conflict_rate')};"
            f" rear-end conflicts per braking episode {_rate_text(*rear[s])}, follower contacts"
            f" {int(runs['follower_contacts'].sum())}, SUMO rear-end collisions"
            f" {int(runs['rear_end_collisions'].sum())} (an AV hit: {int(runs['av_rear_end_collisions'].sum())});"
            f" braking AVs: peak deceleration {_mean_text(row, 'peak_decel_mps2')} m/s^2, peak jerk"
            f" {_mean_text(row, 'peak_jerk_mps3', 0)} m/s^3, {_mean_text(row, 'hard_braking_mean_s')} s above 4 m/s^2;"
            f" smallest follower gap {_mean_text(row, 'follower_min_gap_m')} m; V2V per run: sent"
            f" {_mean_text(row, 'messages_sent', 0)}, delivered {_mean_text(row, 'messages_delivered', 0)}, lost"
            f" {_mean_text(row, 'messages_lost', 0)}; age of the V2V information behind brake decisions"
            f" {_mean_text(row, 'v2v_age_mean_s')} s; pedestrians hit by human drivers"
            f" {int(runs['human_ped_contacts'].sum())}."
        )
    headlines = []
    if "v2v" in by and "no_v2v" in by:
        lower = []
        for speed in sorted(ok["speed_mph"].unique()):
            at = {k: _pooled(r[r["speed_mph"] == speed], "collisions", "encounters") for k, r in by.items()}
            if _compare(at["v2v"], at["no_v2v"]) == "lower":
                lower.append(float(speed))
        verdict = _compare(ped["v2v"], ped["no_v2v"])
        verdict += (
            f"; speed by speed, lower with V2V at {_speeds(lower)} mph"
            if lower
            else "; speed by speed, at no speed are the two intervals apart"
        )
        headlines.append(
            f"Random traffic ({len(ok)} runs): with V2V the AVs hit {_rate_text(*ped['v2v'])} of the pedestrians they"
            f" met, without V2V {_rate_text(*ped['no_v2v'])}: {verdict}."
        )  # fmt: skip
    if "v2v" in by and "v2v_full_brake" in by:
        verdict = _compare(rear["v2v"], rear["v2v_full_brake"])
        decel_p = overall[overall["strategy"] == "v2v"].iloc[0]
        decel_f = overall[overall["strategy"] == "v2v_full_brake"].iloc[0]
        drac_p, drac_f = (
            mean_ci(by[s]["follower_max_drac_mps2"].to_numpy(dtype=float)) for s in ("v2v", "v2v_full_brake")
        )
        headlines.append(
            f"Does proportional braking lower the risk behind? Rear-end conflicts per braking episode:"
            f" proportional {_rate_text(*rear['v2v'])} against full braking {_rate_text(*rear['v2v_full_brake'])}:"
            f" {verdict}. A braking AV's peak deceleration, mean per run:"
            f" {_mean_text(decel_p, 'mean_peak_decel_mps2')} against {_mean_text(decel_f, 'mean_peak_decel_mps2')} m/s^2"
            + _hard_share(sweep, events, ("v2v", "v2v_full_brake"))
            + f"; the follower's largest DRAC {drac_p[0]:.2f}"
            f" against {drac_f[0]:.2f} m/s^2 (mean over runs); pedestrian collisions per encounter"
            f" {_rate_text(*ped['v2v'])} against {_rate_text(*ped['v2v_full_brake'])}."
        )  # fmt: skip
    section.headlines += headlines
    rows = []
    for _, row in table.iterrows():
        rows.append(
            {
                "speed (mph)": _value(row["speed_mph"]),
                "strategy": row["strategy"],
                "runs": int(row["runs"]),
                "collisions / encounters": _row_rate(row, "collision_rate"),
                "conflicts (TTC <= 1.5 s)": _pct(row["conflict_rate"]),
                "rear-end conflicts / episodes": _row_rate(row, "rear_end_conflict_rate"),
                "braking AV peak decel (m/s^2)": _mean_text(row, "mean_peak_decel_mps2"),
                "peak jerk (m/s^3)": _mean_text(row, "peak_jerk_mps3", 0),
                "follower min TTC (s)": _mean_text(row, "follower_min_ttc_s"),
                "follower max DRAC (m/s^2)": _mean_text(row, "follower_max_drac_mps2"),
                "lead time (s)": _mean_text(row, "lead_time_mean_s"),
            }
        )  # fmt: skip
    section.blocks += [
        Bullets(tuple(headlines + bullets)),
        Image(panels, "By strategy against speed: pedestrian collisions per encounter and rear-end conflicts per braking episode (95 % Wilson bands, pooled over seeds); a braking AV's peak deceleration (mean per run, then over seeds) and the smallest follower TTC (95 % t bands over seeds)."),
        Image(bars, "Rear-end conflicts (follower TTC <= 1.5 s or DRAC > 3.35 m/s^2) per braking episode, by strategy and speed."),
        Table(pd.DataFrame(rows)),
    ]  # fmt: skip
    return section


def _event_tables(sweep: SweepData) -> dict[str, pd.DataFrame] | None:
    """Every finished run's event table (runs/<run_id>.parquet), read once; None if one is missing."""
    tables = {}
    for run_id in _ok(sweep.summary)["run_id"]:
        path = sweep.folder / "runs" / f"{run_id}.parquet"
        if not path.is_file():
            return None
        tables[run_id] = pd.read_parquet(path)
    return tables


def _hard_share(sweep: SweepData, events: dict[str, pd.DataFrame] | None, strategies: Sequence[str]) -> str:
    """From the runs' event tables: the share of braking AVs whose peak deceleration exceeds
    8.5 m/s^2 (near full braking), per strategy; '' when the tables are not there.
    """
    if events is None:
        return ""
    ok = _ok(sweep.summary)
    shares = []
    for strategy in strategies:
        peaks = []
        for run_id in ok.loc[ok["strategy"] == strategy, "run_id"]:
            table = events[run_id]
            peaks += table.loc[table["kind"] == "av", "peak_decel_mps2"].tolist()
        if not peaks:
            return ""
        near = sum(p > 8.5 for p in peaks)
        shares.append(f"{100.0 * near / len(peaks):.0f} % ({near}/{len(peaks)})")
    return f"; braking AVs peaking above 8.5 m/s^2 (near full braking): {' against '.join(shares)}"


def _collision_anatomy(
    sweep: SweepData, events: dict[str, pd.DataFrame] | None, strategy: str, max_decel_mps2: float = 9.0
) -> str:
    """From the event tables: how the strategy's collisions came about. The warning is the time from
    the first information the strategy can use (its own detection; with V2V, also the first
    message) to the collision; under v / max_decel (the scene's speed) not even full braking from
    that instant stops the AV in time.
    """
    if events is None:
        return ""
    ok = _ok(sweep.summary)
    short, long_speeds, total = 0, [], 0
    for _, run in ok[ok["strategy"] == strategy].iterrows():
        table = events[run["run_id"]]
        hits = table[(table["kind"] == "encounter") & table["collision_s"].notna()]
        for _, hit in hits.iterrows():
            total += 1
            first = hit["own_detection_s"]
            if strategy != "no_v2v" and (math.isnan(first) or hit["v2v_first_s"] < first):
                first = hit["v2v_first_s"]
            warning = hit["collision_s"] - first if math.isfinite(first) else 0.0
            stop_s = float(run["speed_mph"]) * 0.44704 / max_decel_mps2
            if warning < stop_s:
                short += 1
            else:
                long_speeds.append(float(hit["impact_speed_mps"]))
    if total == 0:
        return ""
    text = f"{short} of its {total} collisions came with less warning than full braking needs to stop (v / 9 m/s^2)"
    if long_speeds:
        text += (
            f"; the other {len(long_speeds)}, after a longer warning, at impact speeds of"
            f" {min(long_speeds):.1f}-{max(long_speeds):.1f} m/s (median {float(np.median(long_speeds)):.1f})"
        )
    return text


# Density x another parameter ------------------------------------------------------------------------


def density_param_section(sweep: SweepData, param: str, figures: Path) -> Section:
    """Collision rate (and its company) against `param`, one series per combination of the speeds
    and strategies the sweep varies (or per strategy when both are fixed).
    """
    ok = _ok(sweep.summary)
    label = NAMES.get(param, param)
    keys = [k for k in ("speed_mph", "strategy", param) if k in ok.columns]
    table = aggregate(ok, keys)
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    if table.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    varied = [k for k in ("speed_mph", "strategy") if table[k].nunique() > 1] or ["strategy"]

    def name(row: pd.Series) -> str:
        return ", ".join(f"{row[k]:g} mph" if k == "speed_mph" else str(row[k]) for k in varied)

    table = table.assign(series=table.apply(name, axis=1))
    strategies = sorted(table["strategy"].unique())
    fixed = f" (strategy `{strategies[0]}`)" if len(strategies) == 1 else ""
    blocks: list[Block] = []
    lines = plots.rate_lines(
        table, param, "collision_rate", "series", figures / f"{sweep.name}_lines.png",
        x_label=label, y_label="AV-pedestrian collisions per encounter",
        title=f"Random traffic: collisions per encounter against {label}{fixed.replace('`', '')}",
    )  # fmt: skip
    blocks.append(
        Image(
            lines,
            f"Collisions per AV-pedestrian encounter against {label}{fixed}, per {' and '.join(NAMES.get(k, k) for k in varied)}"
            " (pooled over seeds, 95 % intervals with the runs' design effect).",
        )
    )
    if varied == ["speed_mph"] and table[param].nunique() > 1:
        heat = plots.rate_heatmap(
            table, param, "speed_mph", "collision_rate", figures / f"{sweep.name}_heatmap.png",
            x_label=label, y_label="speed (mph)",
            title=f"Random traffic: collisions per encounter, speed x {label}{fixed.replace('`', '')}",
        )  # fmt: skip
        blocks.append(Image(heat, f"Collisions per encounter over speed x {label}{fixed}."))
    rows = []
    for _, row in table.iterrows():
        rows.append(
            {
                **{NAMES.get(k, k): _value(row[k]) for k in keys},
                "runs": int(row["runs"]),
                "collisions / encounters": _row_rate(row, "collision_rate"),
                "conflicts": _pct(row["conflict_rate"]),
                "encounters per run": _mean_text(row, "encounters", 1),
                "V2V first": _mean_text(row, "v2v_first_share"),
                "lead time (s)": _mean_text(row, "lead_time_mean_s"),
                "rear-end conflicts / episodes": _pct(row.get("rear_end_conflict_rate", math.nan)),
                "V2V delivered per run": _mean_text(row, "messages_delivered", 0),
            }
        )  # fmt: skip
    headlines = []
    for series, part in table.groupby("series", sort=False):
        ordered = part.sort_values(param)
        first, last = ordered.iloc[0], ordered.iloc[-1]
        headlines.append(
            f"{series}: collisions per encounter {_row_rate(first, 'collision_rate')} with"
            f" {_quantity(param, float(first[param]))}, {_row_rate(last, 'collision_rate')} with"
            f" {_quantity(param, float(last[param]))}."
        )
    section.headlines.append(f"{sweep.name}{fixed}: " + " ".join(headlines))
    section.blocks += [Bullets(tuple(headlines)), *blocks, Table(pd.DataFrame(rows))]
    return section


def generic_section(sweep: SweepData) -> Section:
    """Any other sweep: its aggregated table."""
    keys = [k for k in sweep.grid if k in sweep.summary.columns] or ["speed_mph", "strategy"]
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    if sweep.unknown_keys:
        section.blocks.append(
            Para(
                "Grid keys the report does not break down: "
                + ", ".join(f"`{k}`" for k in sweep.unknown_keys)
                + "."
            )
        )
    if sweep.scenario == "paper":
        table = paper_rates(sweep.summary, keys)
        frame = table.assign(collision_rate=table["collision_rate"].map(_pct))
    else:
        table = aggregate(_ok(sweep.summary), keys)
        frame = table[[*keys, "runs", "collision_rate", "rear_end_conflict_rate"]].assign(
            collision_rate=lambda t: t["collision_rate"].map(_pct),
            rear_end_conflict_rate=lambda t: t["rear_end_conflict_rate"].map(_pct),
        )
    section.blocks.append(Table(frame))
    return section


def section_for(sweep: SweepData, figures: Path) -> Section:
    """Pick the analysis that fits the sweep's scenario and grid."""
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    if sweep.scenario == "paper":
        params = [k for k in swept if k in ("latency_s", "loss_probability")]
        if len(params) == 1 and len(swept) == 1:
            return paper_sensitivity_section(sweep, params[0], figures)
        return generic_section(sweep)
    if not swept and "strategy" in sweep.grid:
        return strategy_section(sweep, figures)
    if len(swept) == 1 and not sweep.unknown_keys:
        return density_param_section(sweep, swept[0], figures)
    return generic_section(sweep)


def write_findings(root: Path, progress: Callable[[str], None] | None = None) -> list[Path]:
    """Write root/report.md, root/report.html and their figures; return the paths written.
    Raises FileNotFoundError when `root` holds no sweep output.
    """
    sweeps = find_sweeps(root)
    if not sweeps:
        raise FileNotFoundError(f"{root} holds no summary.csv, neither itself nor in a subfolder")
    figures = root / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    sections = []
    for sweep in sweeps:
        if progress is not None:
            progress(f"report: {sweep.name} ({len(sweep.summary)} runs)")
        sections.append(section_for(sweep, figures))
    runs = sum(len(s.summary) for s in sweeps)
    blocks: list[Block] = [
        Heading("V2V collision avoidance: sensitivity and traffic experiments", 1),
        Para(
            f"{len(sweeps)} sweep{'s' if len(sweeps) > 1 else ''}, {runs} runs, read from `{root}`."
            " Rates are pooled over seeds with 95 % Wilson intervals [low, high] (on the trials divided"
            " by the runs' design effect where a run holds many) and their counts;"
            ' means over seeds carry 95 % Student-t intervals. Definitions: README, "Density metrics".'
        ),
        Heading("Findings"),
        Bullets(tuple(h for s in sections for h in s.headlines) or ("No findings: no finished runs.",)),
    ]
    for section in sections:
        blocks.append(Heading(section.title))
        blocks += section.blocks
    markdown = root / "report.md"
    page = root / "report.html"
    write_text_atomic(markdown, to_markdown(blocks, root))
    write_text_atomic(page, to_html(blocks, "V2V collision avoidance: report"))
    return [markdown, page, *sorted(figures.glob("*.png"))]
