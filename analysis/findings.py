"""The report of the sweeps: reads sweep folders, aggregates over seeds, draws the figures and
states each finding with its numbers, as Markdown and as self-contained HTML.

`write_findings(root)` takes a folder that is itself a sweep's output (summary.csv, manifest.json)
or holds several of them (e.g. one per shipped sweep), and writes root/report.md, root/report.html
(figures embedded) and root/figures/*.png, each figure named after its sweep's folder (a safe
slug), never after a name read from a file. What each sweep yields depends on its grid:
- paper scene x speed x strategy (the paper's Table 2): our Table 2 beside the paper's, its
  figures, and per strategy where it collides and how early V2V informs the AV;
- paper scene x latency or loss: per strategy and speed, the collisions at each value and the
  tolerance (the largest value up to which, every smaller one included, no run collided), with
  lines and a speed x value heatmap per strategy;
- density x strategy (x speed): pedestrian collisions, conflicts, rear-end conflicts, braking peaks
  and follower measures by strategy, each comparison speed by speed;
- density x any other swept key (penetration, flow, latency, loss, parked cars): collision rate
  against it, per speed and strategy;
- anything else: the aggregated table, numbers formatted.

Rules every sentence follows: a headline is computed per strategy (never pooled over strategies)
and per speed; replications that give identical results (a deterministic scene run with several
seeds) are one outcome, stated without an interval, and so is a single run; a count's interval is
never negative (analysis.aggregate.count_ci); "peak" is one AV's largest value over its run.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis import plots
from analysis.aggregate import aggregate, clustered_rate_ci, identical, mean_ci, one_run_per_point, wilson_ci
from analysis.io import (
    MANIFEST_FILE,
    SUMMARY_FILE,
    inside,
    read_manifest,
    read_summary,
    series_path,
    write_text_atomic,
)
from analysis.report import PAPER_FIGURES, build_report, pick_speed
from analysis.table2 import TABLE2_INTRO, table2_frame
from v2v_controller.units import MPH_TO_MPS
from v2v_controller.validation import InputFileError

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

NEAR_FULL_DECEL_MPS2 = 8.5
"""A braking AV whose peak deceleration exceeds this is counted as braking nearly fully."""
FULL_DECEL_MPS2 = 9.0
"""The deceleration at full pressure when the sweep's manifest does not say (braking.max_decel_mps2)."""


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
            body.append(f"<h{block.level}>{_inline(block.text)}</h{block.level}>")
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
                f'<figure><img alt="{_plain(block.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{_plain(block.caption)}</figcaption></figure>"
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


_MARKDOWN_CHARS = r"[\\`*_\[\]()<>#!|&~{}]"
"""The characters md_escape backslash-escapes: every one Markdown or HTML could act on."""
_MARKDOWN_SPECIAL = re.compile(f"({_MARKDOWN_CHARS})")
_MARKDOWN_ESCAPED = re.compile(f"\\\\({_MARKDOWN_CHARS})")


def md_unescape(text: str) -> str:
    """Text without md_escape's backslashes (for a figure's title, a progress line)."""
    return _MARKDOWN_ESCAPED.sub(r"\1", text)


def _plain(text: str) -> str:
    """Text without its backslash escapes, escaped for HTML (also inside an attribute)."""
    return html.escape(md_unescape(text), quote=True)


def _inline(text: str) -> str:
    """Escape, then render `code` spans and **bold** (the only inline Markdown the report uses).
    Backslash escapes (md_escape) become their characters, escaped for HTML, and never markup.
    """
    held: list[str] = []

    def hold(match: re.Match[str]) -> str:
        held.append(html.escape(match.group(1)))
        return f"\ue000{len(held) - 1}\ue001"

    text = _MARKDOWN_ESCAPED.sub(hold, text)
    escaped = html.escape(text)
    parts = escaped.split("`")
    for k in range(1, len(parts), 2):
        parts[k] = f"<code>{parts[k]}</code>"
    escaped = "".join(parts)
    bold = escaped.split("**")
    for k in range(1, len(bold), 2):
        bold[k] = f"<b>{bold[k]}</b>"
    return re.sub("\ue000(\\d+)\ue001", lambda m: held[int(m.group(1))], "".join(bold))


# Reading sweeps -------------------------------------------------------------------------------------


_MANIFEST_TYPES: dict[str, type | tuple[type, ...]] = {
    "sweep": str,
    "description": str,
    "grid": dict,
    "replications": int,
    "base_config": dict,
    "runs": dict,
}


def _check_manifest(path: Path, manifest: dict[str, Any]) -> None:
    """InputFileError unless the manifest's fields the report reads have their types."""
    for name, kind in _MANIFEST_TYPES.items():
        if name in manifest and (not isinstance(manifest[name], kind) or isinstance(manifest[name], bool)):
            raise InputFileError(path, f"its {name!r} is not a {getattr(kind, '__name__', kind)}")
    grid = manifest.get("grid", {})
    if not all(isinstance(v, list) for v in grid.values()):
        raise InputFileError(path, "its 'grid' does not map keys to lists")
    if manifest.get("replications", 1) < 1:
        raise InputFileError(path, "its 'replications' is below 1")
    braking = manifest.get("base_config", {}).get("braking", {})
    decel = braking.get("max_decel_mps2", FULL_DECEL_MPS2) if isinstance(braking, dict) else FULL_DECEL_MPS2
    if (
        isinstance(decel, bool)
        or not isinstance(decel, int | float)
        or not math.isfinite(decel)
        or decel <= 0
    ):
        raise InputFileError(path, "its base_config.braking.max_decel_mps2 is not a positive number")


def md_escape(text: str) -> str:
    """Text read from a file (a sweep's name or description) made inert for Markdown and HTML:
    one line (newlines would start headings), every character Markdown or HTML could act on
    backslash-escaped (to_html turns the escapes back into the plain characters, escaped for HTML).
    """
    return _MARKDOWN_SPECIAL.sub(r"\\\1", " ".join(text.split()))


def safe_slug(text: str) -> str:
    """A file-name-safe version of `text`: letters, digits, '.', '_' and '-' only, no leading dot,
    at most 80 characters; "sweep" if nothing is left.
    """
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._-")[:80]
    return slug or "sweep"


@dataclass(frozen=True)
class SweepData:
    """One sweep's output folder: its name and description (for the text only), grid (summary
    columns -> values), rows, and `slug`, the folder's safe name that its figure files carry.
    """

    name: str
    folder: Path
    description: str
    grid: dict[str, list[Any]]
    unknown_keys: tuple[str, ...]
    replications: int
    summary: pd.DataFrame
    slug: str = "sweep"
    full_decel_mps2: float = FULL_DECEL_MPS2

    @property
    def title(self) -> str:
        return f"{self.name}: {self.description}" if self.description else self.name

    @property
    def scenario(self) -> str:
        return "density" if "scenario" in self.summary.columns else "paper"

    def figure(self, figures: Path, kind: str) -> Path:
        """Where the sweep's figure `kind` goes: figures/<slug>_<kind>.png (checked to stay there)."""
        return inside(figures, figures / f"{self.slug}_{safe_slug(kind)}.png")


def find_sweeps(root: Path) -> list[SweepData]:
    """The sweep folders at `root` (itself, or its direct subfolders), in folder order."""
    folders = [root] if (root / SUMMARY_FILE).is_file() else []
    folders += sorted(p for p in root.iterdir() if p.is_dir() and (p / SUMMARY_FILE).is_file())
    sweeps = []
    slugs: set[str] = set()
    for folder in folders:
        manifest = read_manifest(folder)
        _check_manifest(folder / MANIFEST_FILE, manifest)
        grid_keys = manifest.get("grid", {})
        grid = {COLUMN_OF[k]: list(v) for k, v in grid_keys.items() if k in COLUMN_OF}
        unknown = tuple(k for k in grid_keys if k not in COLUMN_OF)
        slug = safe_slug(folder.resolve().name)
        while slug in slugs:
            slug += "_"
        slugs.add(slug)
        braking = manifest.get("base_config", {}).get("braking", {})
        decel = (
            braking.get("max_decel_mps2", FULL_DECEL_MPS2) if isinstance(braking, dict) else FULL_DECEL_MPS2
        )
        sweeps.append(
            SweepData(
                name=md_escape(str(manifest.get("sweep", folder.name))),
                folder=folder,
                description=md_escape(str(manifest.get("description", ""))),
                grid=grid,
                unknown_keys=unknown,
                replications=int(manifest.get("replications", 1)),
                summary=read_summary(folder),
                slug=slug,
                full_decel_mps2=float(decel),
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


def _cell(value: Any) -> str:
    """A table cell: numbers with at most 3 significant decimals, missing values as '-'."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "-" if not math.isfinite(value) else f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return "-" if value is None else str(value)


def _formatted(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.apply(lambda column: column.map(_cell))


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


def _strategies(frame: pd.DataFrame) -> list[str]:
    """The strategies present, in the report's order (registered ones first)."""
    present = set(frame["strategy"])
    return [s for s in STRATEGY_ORDER if s in present] + sorted(present - set(STRATEGY_ORDER))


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


# Paper scene x speed x strategy: Table 2 ----------------------------------------------------------


def _reference_speed(speeds: Sequence[float]) -> float:
    """45 mph (the paper's Figure 7 speed) if it was run, else the speed nearest to it."""
    return pick_speed(speeds)


def table2_headlines(runs: pd.DataFrame) -> list[str]:
    """Per strategy, from one run per speed: where it collides (with impact speeds) and where not,
    and its peak brake pressures; then how much earlier V2V informs the AV, speed by speed.
    """
    lines = []
    by = {s: runs[runs["strategy"] == s].sort_values("speed_mph") for s in _strategies(runs)}
    for strategy, rows in by.items():
        speeds = rows["speed_mph"].astype(float).tolist()
        hit = rows[rows["collision"].astype(bool)]
        clear = [s for s in speeds if s not in set(hit["speed_mph"].astype(float))]
        pressure = rows["max_pressure_bar"].astype(float)
        text = f"`{strategy}`, paper scene: "
        if hit.empty:
            text += f"no collision at any of the {len(speeds)} tested speeds ({_speeds(speeds)} mph)"
        else:
            impacts = ", ".join(f"{v:.1f}" for v in hit["impact_speed_mps"].astype(float))
            text += f"a collision at {_speeds(hit['speed_mph'].astype(float).tolist())} mph (impact speeds {impacts} m/s)"
            text += f", none at {_speeds(clear)} mph" if clear else ", at every tested speed"
        text += f"; peak brake pressure {pressure.min():.0f}-{pressure.max():.0f} bar."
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
                else f"at {_speeds(earlier) or 'no'} mph (not at {_speeds(later)} mph)"
            )
            shown = lead[lead > 0] if earlier else lead
            lines.append(
                f"V2V gives the AV a valid TTC {np.nanmin(shown):.2f}-{np.nanmax(shown):.2f} s before its own sensor"
                f" does {where}; the first valid TTC is {both['first_ttc_s_v2v'].min():.2f}-{both['first_ttc_s_v2v'].max():.2f} s"
                f" with V2V and {both['first_ttc_s_no'].min():.2f}-{both['first_ttc_s_no'].max():.2f} s without."
            )
    return lines


def paper_table2_section(sweep: SweepData, runs: pd.DataFrame, figures: Path) -> Section:
    """The paper's grid: our Table 2 beside the paper's, its headlines and figures."""
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    ok = _ok(sweep.summary)
    replicated = len(ok) > len(runs)
    section.headlines += table2_headlines(runs)
    section.blocks.append(Bullets(tuple(section.headlines)))
    if replicated:
        section.blocks.append(
            Para(
                f"Each point's {len(ok) // max(1, len(runs))} replications gave identical results: one deterministic outcome each."
            )
        )
    section.blocks += [Para(TABLE2_INTRO), Table(table2_frame(runs))]
    expected = [sweep.folder / name for name in PAPER_FIGURES]
    if not all(path.is_file() for path in expected):
        build_report(sweep.folder)
    speed = _reference_speed(runs["speed_mph"].astype(float).tolist())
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
    for (strategy, speed, value), group in _ok(summary).groupby(["strategy", "speed_mph", param], sort=True):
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


def _quantity(param: str, value: float) -> str:
    """A swept value in a sentence: '0.75 s of latency', 'a loss probability of 0.3', ..."""
    text = {
        "latency_s": "{:g} s of latency",
        "loss_probability": "a loss probability of {:g}",
        "equipped_share": "a penetration of {:.0%}",
        "flow_veh_per_h_per_lane": "{:g} veh/h/lane",
        "av_share": "an AV share of {:.0%}",
        "parked_per_side": "{:g} parked cars per side",
    }.get(param, param + " {:g}")
    return text.format(value)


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
                f"at {speed:g} mph a collision already at the smallest tested value, {_quantity(param, float(first[param]))}"
                f" ({outcome}): it tolerates none of the tested values"
            )
        else:
            safe = float(part.loc[part[param] < first[param], param].max())
            parts.append(
                f"at {speed:g} mph no collision up to {_quantity(param, safe)}, the first at"
                f" {_quantity(param, float(first[param]))} ({outcome})"
            )
    if every:
        parts.append(f"at {_speeds(every)} mph a collision at every tested value: it tolerates none of them")
    if clear:
        parts.insert(0, f"no collision at any tested value at {_speeds(clear)} mph")
    span = f"{values[0]:g}-{values[-1]:g}" if len(values) > 1 else f"{values[0]:g}"
    return f"`{strategy}`, paper scene, {label} {span}: " + "; ".join(parts) + "."


def paper_sensitivity_section(sweep: SweepData, param: str, figures: Path) -> Section:
    """Collisions against latency or loss in the paper scene, per strategy and speed, with the
    tolerance of each.
    """
    cells = paper_cells(sweep.summary, param)
    label = NAMES[param]
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    if cells.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    ok = _ok(sweep.summary)
    blocks: list[Block] = []
    for strategy in _strategies(cells):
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
                "speed (mph)": part["speed_mph"].map(_value),
                label: part[param].map(_value),
                "outcome": [
                    outcome_text(int(r.runs), int(r.collisions), bool(r.identical)) for r in part.itertuples()
                ],
                "95 % interval": [
                    "-"
                    if not math.isfinite(r.collision_rate_low)
                    else f"[{_pct(r.collision_rate_low)}, {_pct(r.collision_rate_high)}]"
                    for r in part.itertuples()
                ],
                "largest impact speed (m/s)": part["impact_speed_max_mps"].map(lambda v: _num(v)),
                "closest gap (m)": part["min_gap_m"].map(lambda v: _num(v)),
            }
        )
        blocks += [
            Heading(f"Strategy `{strategy}`", 3),
            Para(headline),
            Image(lines, f"`{strategy}`: share of runs with an AV-pedestrian collision against {label}, per speed"
                  + ("; bands are 95 % Wilson intervals over the seeds." if sampled else " (one outcome per point: no interval).")),
            Image(heat, f"`{strategy}`: collision rate over speed x {label}."),
            Table(table),
        ]  # fmt: skip
        if strategy != "no_v2v" and "v2v_first_arrival_s" in ok.columns:
            blocks += _why(ok[ok["strategy"] == strategy], param, label)
    reps = sweep.replications
    section.blocks += [
        Para(f"{len(ok)} finished runs ({reps} seed{'s' if reps > 1 else ''} per point)."),
        Bullets(tuple(section.headlines)),
        *blocks,
    ]
    return section


def _why(ok: pd.DataFrame, param: str, label: str) -> list[Block]:
    """At the reference speed: when the first message arrives, when the AV has a valid TTC, and
    its closest gap, at each value (means over seeds).
    """
    if ok.empty:
        return []
    reference = _reference_speed(ok["speed_mph"].astype(float).unique().tolist())
    at_ref = ok[ok["speed_mph"] == reference].groupby(param)
    detail = pd.DataFrame(
        {
            label: [_value(v) for v in at_ref.groups],
            "first V2V arrival (s)": [_num(v) for v in at_ref["v2v_first_arrival_s"].mean()],
            "first valid TTC (s)": [_num(v) for v in at_ref["detected_time_s"].mean()],
            "source": list(at_ref["detected_source"].agg(lambda v: ", ".join(sorted(set(map(str, v)))))),
            "closest gap (m)": [_num(v) for v in at_ref["min_gap_m"].mean()],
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


def compare_by_speed(ok: pd.DataFrame, a: str, b: str, events: str, trials: str, what: str) -> str:
    """One headline: strategy `a` against `b` on one pooled rate, speed by speed (each speed's rate
    pooled over its seeds), which speeds differ (disjoint 95 % intervals), and all speeds pooled.
    """
    parts, lower, higher = [], [], []
    for speed in sorted(ok["speed_mph"].astype(float).unique()):
        at = ok[ok["speed_mph"] == speed]
        ra = _pooled(at[at["strategy"] == a], events, trials)
        rb = _pooled(at[at["strategy"] == b], events, trials)
        parts.append(f"{speed:g} mph {_rate_text(*ra)} against {_rate_text(*rb)}")
        verdict = _compare(ra, rb)
        if verdict == "lower":
            lower.append(speed)
        elif verdict == "higher":
            higher.append(speed)
    if lower or higher:
        verdict = "; ".join(
            text for text in (
                f"lower with `{a}` at {_speeds(lower)} mph" if lower else "",
                f"higher with `{a}` at {_speeds(higher)} mph" if higher else "",
            ) if text
        ) + "; at the other speeds the 95 % intervals overlap"  # fmt: skip
    else:
        verdict = "at no speed are the two 95 % intervals apart"
    pooled_a = _pooled(ok[ok["strategy"] == a], events, trials)
    pooled_b = _pooled(ok[ok["strategy"] == b], events, trials)
    return (
        f"{what}, `{a}` against `{b}`, speed by speed: "
        + "; ".join(parts)
        + f". {verdict[0].upper()}{verdict[1:]}"
        f" (all speeds pooled: {_rate_text(*pooled_a)} against {_rate_text(*pooled_b)})."
    )


def strategy_section(sweep: SweepData, figures: Path) -> Section:
    """The strategies on the same random scenes: pedestrian and rear-end risk, braking."""
    ok = _ok(sweep.summary)
    table = aggregate(ok, ["speed_mph", "strategy"])
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    if table.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    panels = plots.strategy_panels(
        table, sweep.figure(figures, "panels"), title=f"{md_unescape(sweep.name)}: by strategy"
    )
    overall = aggregate(ok.assign(all="all"), ["all", "strategy"])
    bars = plots.grouped_bars(
        table, "speed_mph", "rear_end_conflict_rate", sweep.figure(figures, "rear_end"),
        x_label="speed (mph)", y_label="rear-end conflicts per followed braking episode",
        title="Rear-end conflict rate by strategy (95 % Wilson intervals)",
    )  # fmt: skip
    by = {s: ok[ok["strategy"] == s] for s in _strategies(ok)}
    events = _event_tables(sweep)
    bullets = []
    for s in by:
        row = overall[overall["strategy"] == s].iloc[0]
        runs = by[s]
        impacts = runs["impact_speed_max_mps"].dropna()
        anatomy = _collision_anatomy(sweep, events, s)
        bullets.append(
            f"`{s}`, all speeds pooled: pedestrian collisions per encounter {_row_rate(row, 'collision_rate')}"
            + (f" ({anatomy})" if anatomy else "")
            + (f", impact speeds up to {impacts.max():.1f} m/s" if len(impacts) else "")
            + f"; standstill contacts {int(runs['standstill_contacts'].sum())};"
            f" conflicts (sphere TTC <= 1.5 s) per encounter {_row_rate(row, 'conflict_rate')};"
            f" rear-end conflicts per followed braking episode {_row_rate(row, 'rear_end_conflict_rate')}, follower contacts"
            f" {int(runs['follower_contacts'].sum())}, SUMO rear-end collisions"
            f" {int(runs['rear_end_collisions'].sum())} (an AV hit: {int(runs['av_rear_end_collisions'].sum())});"
            f" a braking AV's peak deceleration {_mean_text(row, 'peak_decel_mean_mps2')} m/s^2 (mean over a run's"
            f" braking AVs, then over runs), the largest peak in a run {_mean_text(row, 'peak_decel_max_mps2')} m/s^2,"
            f" the largest peak jerk in a run {_mean_text(row, 'peak_jerk_max_mps3', 0)} m/s^3,"
            f" {_mean_text(row, 'hard_braking_mean_s')} s above 4 m/s^2;"
            f" smallest follower gap {_mean_text(row, 'follower_min_gap_m')} m; V2V per run: sent"
            f" {_mean_text(row, 'messages_sent', 0)}, delivered {_mean_text(row, 'messages_delivered', 0)}, lost"
            f" {_mean_text(row, 'messages_lost', 0)}; age of the V2V information behind brake decisions"
            f" {_mean_text(row, 'v2v_age_mean_s')} s; pedestrians hit by human drivers"
            f" {int(runs['human_ped_contacts'].sum())} ({int(runs['human_ped_collisions'].sum())} with the vehicle"
            f" moving); vehicle-pedestrian contacts SUMO's own check disagrees on {int(runs['sumo_disagreements'].sum())}."
        )
    headlines = []
    if "v2v" in by and "no_v2v" in by:
        headlines.append(
            compare_by_speed(
                ok,
                "v2v",
                "no_v2v",
                "collisions",
                "encounters",
                "Random traffic, AV-pedestrian collisions per encounter",
            )
        )
    if "v2v" in by and "v2v_full_brake" in by:
        headlines.append(
            compare_by_speed(
                ok, "v2v", "v2v_full_brake", "rear_end_conflicts", "followed_episodes",
                "Does proportional braking lower the risk behind? Rear-end conflicts per followed braking episode",
            )
        )  # fmt: skip
        decel = []
        for speed in sorted(ok["speed_mph"].astype(float).unique()):
            means = [
                mean_ci(by[s].loc[by[s]["speed_mph"] == speed, "peak_decel_mean_mps2"].to_numpy(dtype=float))[
                    0
                ]
                for s in ("v2v", "v2v_full_brake")
            ]
            decel.append(f"{speed:g} mph {_num(means[0])} against {_num(means[1])}")
        headlines.append(
            "A braking AV's peak deceleration (m/s^2, mean over a run's braking AVs, then over runs), `v2v`"
            " against `v2v_full_brake`, speed by speed: " + "; ".join(decel) + _hard_share(sweep, events, ("v2v", "v2v_full_brake")) + "."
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
                "rear-end conflicts / followed episodes": _row_rate(row, "rear_end_conflict_rate"),
                "braking AV peak decel (m/s^2)": _mean_text(row, "peak_decel_mean_mps2"),
                "largest peak jerk (m/s^3)": _mean_text(row, "peak_jerk_max_mps3", 0),
                "follower min TTC (s)": _mean_text(row, "follower_min_ttc_s"),
                "follower max DRAC (m/s^2)": _mean_text(row, "follower_max_drac_mps2"),
                "lead time (s)": _mean_text(row, "lead_time_mean_s"),
            }
        )  # fmt: skip
    section.blocks += [
        Bullets(tuple(headlines + bullets)),
        Image(panels, "By strategy against speed: pedestrian collisions per encounter and rear-end conflicts per followed braking episode (95 % Wilson bands, pooled over seeds); a braking AV's peak deceleration (mean over a run's braking AVs, then over seeds) and the smallest follower TTC (95 % t bands over seeds)."),
        Image(bars, "Rear-end conflicts (follower TTC <= 1.5 s or DRAC > 3.35 m/s^2) per followed braking episode (one with a vehicle behind), by strategy and speed."),
        Table(pd.DataFrame(rows)),
    ]  # fmt: skip
    return section


def _event_tables(sweep: SweepData) -> dict[str, pd.DataFrame] | None:
    """Every finished run's event table (runs/<run_id>.parquet), read once; None if one is missing."""
    tables = {}
    for run_id in _ok(sweep.summary)["run_id"]:
        path = series_path(sweep.folder, run_id)
        if not path.is_file():
            return None
        tables[run_id] = pd.read_parquet(path)
    return tables


def _hard_share(sweep: SweepData, events: dict[str, pd.DataFrame] | None, strategies: Sequence[str]) -> str:
    """From the runs' event tables: the share of braking AVs whose peak deceleration exceeds
    NEAR_FULL_DECEL_MPS2 (near full braking), per strategy; '' when the tables are not there.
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
        near = sum(p > NEAR_FULL_DECEL_MPS2 for p in peaks)
        shares.append(f"{100.0 * near / len(peaks):.0f} % ({near}/{len(peaks)})")
    return (
        f"; braking AVs peaking above {NEAR_FULL_DECEL_MPS2:g} m/s^2 (near full braking), all speeds pooled:"
        f" {' against '.join(shares)}"
    )


def _collision_anatomy(sweep: SweepData, events: dict[str, pd.DataFrame] | None, strategy: str) -> str:
    """From the event tables: how the strategy's collisions came about. The warning is the time from
    the first information the strategy can use (its own detection; with V2V, also the first
    message) to the collision; under v / full deceleration (the scene's speed) not even full
    braking from that instant stops the AV in time.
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
            stop_s = float(run["speed_mph"]) * MPH_TO_MPS / sweep.full_decel_mps2
            if warning < stop_s:
                short += 1
            else:
                long_speeds.append(float(hit["impact_speed_mps"]))
    if total == 0:
        return ""
    text = (
        f"{short} of its {total} collisions came with less warning than full braking needs to stop"
        f" (v / {sweep.full_decel_mps2:g} m/s^2)"
    )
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
    for strategy in _strategies(table):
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
                **{NAMES.get(k, k): _value(row[k]) for k in keys},
                "runs": int(row["runs"]),
                "collisions / encounters": _row_rate(row, "collision_rate"),
                "conflicts": _pct(row["conflict_rate"]),
                "encounters per run": _mean_text(row, "encounters", 1),
                "V2V first": _row_rate(row, "v2v_first_rate") if "v2v_first_rate" in row else "n/a",
                "lead time (s)": _mean_text(row, "lead_time_mean_s"),
                "rear-end conflicts / followed episodes": _pct(row.get("rear_end_conflict_rate", math.nan)),
                "V2V delivered per run": _mean_text(row, "messages_delivered", 0),
            }
        )  # fmt: skip
    headlines = []
    for series, part in table.groupby("series", sort=False):
        ordered = part.sort_values(param)
        first, last = ordered.iloc[0], ordered.iloc[-1]
        headlines.append(
            f"{sweep.name}, {series}: collisions per encounter {_row_rate(first, 'collision_rate')} with"
            f" {_quantity(param, float(first[param]))}, {_row_rate(last, 'collision_rate')} with"
            f" {_quantity(param, float(last[param]))}"
            + (
                f" ({'the 95 % intervals overlap' if _compare(_agg_rate(first), _agg_rate(last)).startswith('not') else 'the 95 % intervals are apart'})"
                if len(ordered) > 1
                else ""
            )
            + "."
        )
    section.headlines += headlines
    section.blocks += [Bullets(tuple(headlines)), *blocks, Table(pd.DataFrame(rows))]
    return section


def _agg_rate(row: pd.Series, name: str = "collision_rate") -> tuple[float, float, float, int, int]:
    return (
        float(row[name]),
        float(row[f"{name}_low"]),
        float(row[f"{name}_high"]),
        int(row[f"{name}_events"]),
        int(row[f"{name}_trials"]),
    )


def generic_section(sweep: SweepData) -> Section:
    """Any other sweep: its aggregated table, numbers formatted, and per strategy how many runs
    collided.
    """
    keys = [k for k in sweep.grid if k in sweep.summary.columns] or ["speed_mph", "strategy"]
    if "strategy" not in keys and "strategy" in sweep.summary.columns:
        keys.append("strategy")
    section = Section(sweep.title)
    section.blocks += _failed_note(sweep)
    ok = _ok(sweep.summary)
    if sweep.unknown_keys:
        section.blocks.append(
            Para(
                "Grid keys the report does not break down: "
                + ", ".join(f"`{k}`" for k in sweep.unknown_keys)
                + "."
            )
        )
    if ok.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    if sweep.scenario == "paper":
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
        for strategy in _strategies(ok):
            runs = ok[ok["strategy"] == strategy]
            section.headlines.append(
                f"{sweep.name}, `{strategy}`, paper scene: a collision in {int(runs['collision'].astype(bool).sum())}"
                f" of {len(runs)} runs (see its table for where)."
            )
    else:
        table = aggregate(ok, keys)
        frame = table[[*keys, "runs"]].assign(
            collisions_per_encounter=[_row_rate(r, "collision_rate") for _, r in table.iterrows()],
            rear_end_conflicts_per_episode=[
                _row_rate(r, "rear_end_conflict_rate") for _, r in table.iterrows()
            ],
        )
        for strategy in _strategies(ok):
            pooled = _pooled(ok[ok["strategy"] == strategy], "collisions", "encounters")
            section.headlines.append(
                f"{sweep.name}, `{strategy}`, all grid points pooled: collisions per encounter {_rate_text(*pooled)}"
                " (see its table for each point)."
            )
    section.blocks += [Bullets(tuple(section.headlines)), Table(_formatted(frame))]
    return section


def section_for(sweep: SweepData, figures: Path) -> Section:
    """Pick the analysis that fits the sweep's scenario and grid."""
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    if sweep.scenario == "paper":
        params = [k for k in swept if k in ("latency_s", "loss_probability")]
        if len(params) == 1 and len(swept) == 1:
            return paper_sensitivity_section(sweep, params[0], figures)
        if not swept and not sweep.unknown_keys:
            ok = _ok(sweep.summary)
            runs = one_run_per_point(ok, ["speed_mph", "strategy"]) if not ok.empty else None
            if runs is not None:
                return paper_table2_section(sweep, runs, figures)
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
            progress(f"report: {md_unescape(sweep.name)} ({len(sweep.summary)} runs)")
        sections.append(section_for(sweep, figures))
    runs = sum(len(s.summary) for s in sweeps)
    finished = sum(len(_ok(s.summary)) for s in sweeps)
    headlines = tuple(h for s in sections for h in s.headlines)
    blocks: list[Block] = [
        Heading("V2V collision avoidance: sensitivity and traffic experiments", 1),
        Para(
            f"{len(sweeps)} sweep{'s' if len(sweeps) > 1 else ''}, {runs} runs ({finished} finished), read from `{root}`."
            " Collisions are our footprint contacts with the AV moving. Rates are pooled over seeds with 95 % Wilson"
            " intervals [low, high] (on the trials divided by the runs' design effect where a run holds many) and"
            " their counts; means over seeds carry 95 % Student-t intervals, counts quasi-Poisson ones; a single"
            " run, or replications with identical results, is one outcome and has no interval. Every finding is"
            ' per strategy. Definitions: docs/traffic-experiments.md, "Density metrics".'
        ),
        Heading("Findings"),
        Bullets(headlines or (("No findings: no finished runs.",) if finished == 0 else ("No findings.",))),
    ]
    for section in sections:
        blocks.append(Heading(section.title))
        blocks += section.blocks
    markdown = root / "report.md"
    page = root / "report.html"
    write_text_atomic(markdown, to_markdown(blocks, root))
    write_text_atomic(page, to_html(blocks, "V2V collision avoidance: report"))
    return [markdown, page, *sorted(figures.glob("*.png"))]
