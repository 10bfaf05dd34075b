"""The report of the sweeps: reads sweep folders, aggregates over seeds, draws the figures and
states each finding with its numbers, as Markdown and as self-contained HTML.

`write_report(root, section_for)` takes a folder that is itself a sweep's output (summary.csv,
manifest.json) or holds several of them (e.g. one per shipped sweep), and writes root/report.md,
root/report.html (figures embedded) and root/figures/*.png, each figure named after its sweep's
folder (a safe slug), never after a name read from a file. This module knows no scenario family:
each sweep's section comes from `section_for` (scenarios.sweeps.report hands it each family's analysis,
scenarios/paper/report/ and scenarios/density/report/). What each sweep yields depends on its
family and grid:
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
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.io import (
    MANIFEST_FILE,
    SAFE_TOKEN,
    SUMMARY_FILE,
    inside,
    read_manifest,
    read_summary,
    write_text_atomic,
)
from analysis.metrics import Metric
from v2v_controller.braking import BrakingConfig
from v2v_controller.strategy import ordered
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

FULL_DECEL_MPS2 = BrakingConfig().max_decel_mps2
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


def to_markdown(blocks: Sequence[Block], base: Path, image_src: Callable[[Path], str] | None = None) -> str:
    """Markdown (CommonMark with GitHub's tables); figures are linked relative to `base`, or by
    `image_src(path)`."""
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
            src = image_src(block.path) if image_src else block.path.relative_to(base).as_posix()
            out.append(f"![{block.caption}]({src})\n\n*{block.caption}*")
    return "\n\n".join(out) + "\n"


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()


def to_html(blocks: Sequence[Block], title: str) -> str:
    """One self-contained HTML page: the report's Markdown rendered by markdown-it-py (raw HTML off,
    so text from input files stays text) into the page template, the figures embedded as PNG data."""
    from jinja2 import Environment, PackageLoader
    from markdown_it import MarkdownIt
    from markupsafe import Markup

    body = (
        MarkdownIt("commonmark", {"html": False})
        .enable("table")
        .render(to_markdown(blocks, Path("."), image_src=_data_uri))
    )
    environment = Environment(loader=PackageLoader("analysis", "templates"), autoescape=True)
    return environment.get_template("report.html.j2").render(title=title, body=Markup(body))


_MARKDOWN_CHARS = r"[\\`*_\[\]<>#!|&~]"
"""The characters md_escape backslash-escapes: every one Markdown (CommonMark with tables and
strikethrough) or HTML could act on. Parentheses and braces act only after an unescaped `]`, so
they stay as they are and read as themselves in any viewer."""
_MARKDOWN_SPECIAL = re.compile(f"({_MARKDOWN_CHARS})")
_MARKDOWN_ESCAPED = re.compile(f"\\\\({_MARKDOWN_CHARS})")


def md_unescape(text: str) -> str:
    """Text without md_escape's backslashes (for a figure's title, a progress line)."""
    return _MARKDOWN_ESCAPED.sub(r"\1", text)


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

    scenario: str = "paper"
    """The sweep's scenario family (run.scenario); "paper" for a folder that does not say (the
    paper scene's summaries and manifests predate the families)."""

    def figure(self, figures: Path, kind: str) -> Path:
        """Where the sweep's figure `kind` goes: figures/<slug>_<kind>.png (checked to stay there)."""
        return inside(figures, figures / f"{self.slug}_{safe_slug(kind)}.png")


def scenario_of(manifest: dict[str, Any], summary: pd.DataFrame | None = None) -> str:
    """The scenario family of a sweep's runs: its summary's `scenario` column, else its manifest's
    (a run's or the sweep's base), else "paper" (whose rows and manifests predate the families)."""
    if summary is not None and "scenario" in summary.columns:
        named = summary["scenario"].dropna().astype(str)
        if len(named) and SAFE_TOKEN.fullmatch(named.iloc[0]):
            return str(named.iloc[0])
    configs = list(manifest.get("runs", {}).values())[:1] or [manifest.get("base_config", {})]
    run = configs[0].get("run", {}) if isinstance(configs[0], dict) else {}
    scenario = run.get("scenario", "paper") if isinstance(run, dict) else "paper"
    return str(scenario) if SAFE_TOKEN.fullmatch(str(scenario)) else "paper"


_DOTTED_KEY = re.compile(r"[a-z][a-z0-9_]*\.[a-z][a-z0-9_]*")


def _from_runs(summary: pd.DataFrame, manifest: dict[str, Any], key: str) -> list[Any] | None:
    """Each summary row's value of the grid key `key` (table.name) from the manifest's run
    configurations; None when the key is no plain dotted name or a run lacks a scalar value."""
    runs = manifest.get("runs")
    if not _DOTTED_KEY.fullmatch(key) or not isinstance(runs, dict):
        return None
    table, name = key.split(".")
    values = []
    for run_id in summary["run_id"]:
        value = runs.get(run_id, {}).get(table, {}).get(name) if isinstance(runs.get(run_id), dict) else None
        if not isinstance(value, str | int | float):  # bool is an int: a switch (braking.enabled) too
            return None
        values.append(md_escape(value) if isinstance(value, str) else value)
    return values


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
        summary = read_summary(folder)
        for key in [k for k in grid_keys if k not in COLUMN_OF]:
            values = _from_runs(summary, manifest, key)
            if values is not None:  # a key the summary has no column for: its runs' values
                summary[key] = values
                grid[key] = [md_escape(v) if isinstance(v, str) else v for v in grid_keys[key]]
        unknown = tuple(k for k in grid_keys if k not in COLUMN_OF and k not in grid)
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
                summary=summary,
                slug=slug,
                full_decel_mps2=float(decel),
                scenario=scenario_of(manifest, summary),
            )
        )
    return sweeps


# Formatting -----------------------------------------------------------------------------------------


def pct(rate: float) -> str:
    return "n/a" if not math.isfinite(rate) else f"{100.0 * rate:.1f} %"


def rate_text(rate: float, low: float, high: float, events: int, trials: int) -> str:
    if trials == 0:
        return "no trials"
    return f"{pct(rate)} [{pct(low)}, {pct(high)}] ({events}/{trials})"


def row_rate(row: pd.Series, name: str) -> str:
    """A pooled rate of an aggregated row (analysis.aggregate) as text."""
    return rate_text(
        row[name],
        row[f"{name}_low"],
        row[f"{name}_high"],
        int(row[f"{name}_events"]),
        int(row[f"{name}_trials"]),
    )


def num(value: float, digits: int = 2) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"


def span_text(low: float, high: float, digits: int = 2, unit: str = " s") -> str:
    """A range "low-high" with its unit, or the one value when both ends round alike."""
    a, b = f"{low:.{digits}f}", f"{high:.{digits}f}"
    return f"{a}{unit}" if a == b else f"{a}-{b}{unit}"


def mean_text(row: pd.Series, name: str, digits: int = 2) -> str:
    mean, low, high = row.get(f"{name}_mean"), row.get(f"{name}_low"), row.get(f"{name}_high")
    if mean is None or not math.isfinite(mean):
        return "n/a"
    if not (math.isfinite(low) and math.isfinite(high)):
        return num(mean, digits)
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def value_text(v: Any) -> str:
    return f"{v:g}" if isinstance(v, int | float) else str(v)


def cell(value: Any) -> str:
    """A table cell: numbers with at most 3 significant decimals, missing values as '-'."""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "-" if not math.isfinite(value) else f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return "-" if value is None else str(value)


def formatted(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.apply(lambda column: column.map(cell))


def finished_runs(summary: pd.DataFrame) -> pd.DataFrame:
    return summary[summary["error"].fillna("").astype(str) == ""]


def failed_note(sweep: SweepData) -> list[Block]:
    failed = len(sweep.summary) - len(finished_runs(sweep.summary))
    if not failed:
        return []
    return [
        Para(
            f"**{failed} of {len(sweep.summary)} runs failed** and are left out; see `{sweep.folder}/store`."
        )
    ]


def numeric(values: Sequence[Any]) -> bool:
    """Whether a swept key's values are all numbers (not switches): a quantity a rate or a line
    can be drawn against."""
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def strategies_in(frame: pd.DataFrame) -> list[str]:
    """The strategies present, in the report's order (registered ones first)."""
    present = set(frame["strategy"])
    return ordered(present)


def speeds_text(speeds: Sequence[float]) -> str:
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


def quantity_text(param: str, value: float) -> str:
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


FIGURE7_SPEED_MPH = 45.0
"""The speed of the paper's Figure 7: the speed a report shows when one speed stands for all."""


def pick_speed(speeds: Sequence[float]) -> float:
    """45 mph (the paper's Figure 7 speed) if it was run, else the speed nearest to it (the lower
    of two as near).
    """
    return min(sorted(float(s) for s in speeds), key=lambda s: (abs(s - FIGURE7_SPEED_MPH), s))


def reference_speed(speeds: Sequence[float]) -> float:
    """45 mph (the paper's Figure 7 speed) if it was run, else the speed nearest to it."""
    return pick_speed(speeds)


GridTable = Callable[[SweepData, pd.DataFrame, list[str], Section], pd.DataFrame]
"""Builds a generic section's table from the sweep, its finished runs and the grid keys (and may
add headlines to the section)."""


def metrics_table(metrics: Sequence[Metric]) -> GridTable:
    """A GridTable of the declared measures: per grid point its runs and each measure aggregated
    (a rate with its interval and counts, a mean or count with its interval)."""

    def table(sweep: SweepData, ok: pd.DataFrame, keys: list[str], section: Section) -> pd.DataFrame:
        rows = []
        for key, group in ok.groupby(keys, sort=True):
            row: dict[str, Any] = dict(zip(keys, key if isinstance(key, tuple) else (key,), strict=True))
            row["runs"] = len(group)
            for metric in metrics:
                numbers = metric.aggregate(group)
                if not numbers:
                    continue
                if metric.aggregation == "rate":
                    row[metric.name] = row_rate(pd.Series(numbers), metric.name)
                elif metric.aggregation != "none":
                    row[metric.name] = mean_text(pd.Series(numbers), metric.name)
            rows.append(row)
        return pd.DataFrame(rows)

    return table


def with_added_measures(section: Section, sweep: SweepData, added: Sequence[Metric], family: str) -> Section:
    """`section` followed by a table per grid point of the measures added to the family from
    outside (none: unchanged): each family's hand-written analysis does not know them."""
    ok = finished_runs(sweep.summary)
    if added and not ok.empty:
        keys = [k for k in sweep.grid if k in ok.columns] or ["speed_mph", "strategy"]
        frame = metrics_table(added)(sweep, ok, keys, section)
        section.blocks += [
            Para(f"Measures added to the {family} family, per grid point:"),
            Table(formatted(frame)),
        ]
    return section


def generic_section(sweep: SweepData, grid_table: GridTable | None = None) -> Section:
    """Any sweep no family analysis fits: its table per grid point (by default every declared
    measure of none: the runs per point), numbers formatted."""
    keys = [k for k in sweep.grid if k in sweep.summary.columns] or ["speed_mph", "strategy"]
    if "strategy" not in keys and "strategy" in sweep.summary.columns:
        keys.append("strategy")
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    ok = finished_runs(sweep.summary)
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
    frame = (grid_table or metrics_table(()))(sweep, ok, keys, section)
    if section.headlines:
        section.blocks.append(Bullets(tuple(section.headlines)))
    section.blocks.append(Table(formatted(frame)))
    return section


SectionFor = Callable[[SweepData, Path], Section]
"""The section of one sweep (its family's analysis), given the report's figures folder."""


def write_report(
    root: Path,
    section_for: SectionFor | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    across: Callable[[list[SweepData], Path], list[Section]] | None = None,
) -> list[Path]:
    """Write root/report.md, root/report.html and their figures; return the paths written. Each
    sweep's section comes from `section_for` (scenarios.sweeps.report gives each family's analysis; the
    default is generic_section); `across` adds sections that read several sweeps together, after
    them. Raises FileNotFoundError when `root` holds no sweep output.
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
        sections.append(section_for(sweep, figures) if section_for else generic_section(sweep))
    if across is not None:
        sections += across(sweeps, figures)
    runs = sum(len(s.summary) for s in sweeps)
    finished = sum(len(finished_runs(s.summary)) for s in sweeps)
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
