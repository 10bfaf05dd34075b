"""How many replications a density sweep needs for its paired comparisons to be conclusive, from
a pilot (issue 15): `v2v-sim size PILOT_DIR`.

For each declared comparison with paired events (report.COMPARISONS), in each cell of the pilot's
grid (every grid value but the strategy) and pooled: the pilot's pairs and discordant pairs, the
Jeffreys planning values of the two discordant shares (analysis.paired.pilot_discordance), the
pairs at which the valid paired interval at the expected counts is at most `width` wide
(pairs_for_width), the pairs at which the exact McNemar test resolves a difference of the
pilot's size with 80 % power (pairs_for_power), and so the replications: the fewer of the two
over the pairs per seed, rounded up. A plan, not a promise: the width is met at the expected
counts (an independent enumeration put the chance of a conclusive result at the planned size at
0.65-0.80), and the power assumes the true difference is the pilot's, which a pilot of a few
discordant pairs knows poorly. The design re-planned from its own first seeds (an internal pilot)
uses their effect as well as their discordance; its tests are computed as for a fixed size.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import pandas as pd

from analysis.paired import pairs_for_power, pairs_for_width, pilot_discordance
from analysis.report import SweepData, find_sweeps, finished_runs, value_text
from scenarios.density.report.comparisons import COMPARISONS
from scenarios.density.report.pairing import (
    TARGET_WIDTH,
    event_pairs,
    matched_runs,
    paired_event_units,
    run_tables,
)

POWER = 0.8
"""The planned chance that the exact McNemar test resolves a difference the size the pilot saw."""


class SizeRow(NamedTuple):
    """One comparison in one cell of the pilot (cell "all": the pilot pooled)."""

    comparison: str
    cell: str
    seeds: int
    pairs: int
    b: int
    c: int
    pairs_needed: int
    pairs_for_power: int
    replications_needed: int


def _cells(sweep: SweepData, matched: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    keys = [k for k in sweep.grid if k != "strategy" and k in matched]
    if "speed_mph" in matched and matched["speed_mph"].nunique() > 1 and "speed_mph" not in keys:
        keys.append("speed_mph")
    cells = []
    if keys:
        for values, part in matched.groupby(keys, sort=True):
            values = values if isinstance(values, tuple) else (values,)
            label = ", ".join(f"{k}={value_text(v)}" for k, v in zip(keys, values, strict=True))
            cells.append((label, part))
    if len(cells) <= 1:  # pooled over cells that share seeds, units would count twice: no plan
        cells = [("all", matched)]
    return cells


def plan_sizes(folder: Path, width: float = TARGET_WIDTH) -> list[SizeRow]:
    """Every paired comparison of the density sweep in `folder`, per cell and pooled."""
    sweeps = [s for s in find_sweeps(folder) if s.folder == folder]
    if not sweeps:
        raise ValueError(f"{folder} holds no sweep (summary.csv)")
    sweep = sweeps[0]
    if sweep.scenario != "density":
        raise ValueError(
            f"is a {sweep.scenario} sweep: `size` plans density sweeps (their runs' paired event tables)"
        )
    ok = finished_runs(sweep.summary)
    rows = []
    for c in COMPARISONS:
        if c.pairs is None:
            continue
        matched = matched_runs(sweep, ok, c.a, c.b)
        if matched is None or matched.empty:
            continue
        tables = run_tables(sweep, [*matched["run_id_a"], *matched["run_id_b"]])
        if tables is None:
            raise ValueError(f"{folder}: a matched run's event table (runs/<run_id>.parquet) is missing")
        units = paired_event_units(matched, tables, c.pairs)
        if units is None:
            continue
        for label, part in _cells(sweep, matched):
            pairs = event_pairs(units, matched, part)
            if pairs.n == 0:  # no unit to plan from
                continue
            n, b, d = pairs.n, pairs.b, pairs.c
            p_b, p_c = pilot_discordance(b, d, n)
            needed = pairs_for_width(p_b, p_c, width)
            powered = pairs_for_power(p_b, p_c, POWER, max_pairs=needed)  # past `needed` the bound serves
            seeds = int(part["seed"].nunique())  # replications: every cell has the same seeds
            per_seed = n / seeds if seeds else math.nan
            replications = math.ceil(min(needed, powered) / per_seed) if per_seed > 0 else 0
            what = f"{c.a} - {c.b}: {c.events} / {c.trials}"
            rows.append(SizeRow(what, label, seeds, n, b, d, needed, powered, replications))
    return rows


def format_sizes(rows: list[SizeRow], width: float) -> str:
    """The plan as a plain-text table, and the replications that serve every cell."""
    lines = [
        f"pairs for a valid paired 95 % interval at most {100.0 * width:.2f} points wide, and for"
        f" {100.0 * POWER:.0f} % power of the exact McNemar test (5 %, two-sided), at the pilot's"
        " discordance (Jeffreys planning values); replications: the fewer of the two over the pairs per seed",
        f"  {'comparison':60s} {'cell':20s} {'seeds':>5s} {'pairs':>6s} {'b/c':>7s} {'bound':>9s}"
        f" {'power':>9s} {'replications':>12s}",
    ]
    for r in rows:
        lines.append(
            f"  {r.comparison:60s} {r.cell:20s} {r.seeds:5d} {r.pairs:6d} {f'{r.b}/{r.c}':>7s}"
            f" {r.pairs_needed:9d} {r.pairs_for_power:9d} {r.replications_needed:12d}"
        )
    cells = [r.replications_needed for r in rows if r.cell != "all"] or [r.replications_needed for r in rows]
    lines.append(f"replications for every cell and comparison: {max(cells)}")
    return "\n".join(lines)
