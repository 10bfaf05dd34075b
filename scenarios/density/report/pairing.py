"""Paired comparisons on shared seeds: the paired units of two strategies' event tables, the exact
McNemar test, the interval valid whatever the discordance, the seeds' sign-flip test, and the
headline and table they give per cell and pooled."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pandas as pd

from analysis.io import read_run_series
from analysis.paired import (
    Difference,
    count_pairs,
    mcnemar_detectable_difference,
    mcnemar_difference,
    mcnemar_exact,
    minimum_detectable_difference,
    newcombe_interval,
    paired_bootstrap_difference,
    paired_difference_bounds,
    paired_units,
    sign_flip_p,
)
from analysis.report import (
    NAMES,
    Block,
    Para,
    SweepData,
    Table,
    md_unescape,
    value_text,
)
from scenarios.density.report.comparisons import COMPARISONS, EPISODE_PAIRS, Comparison, PairRule
from scenarios.density.report.text import group_text, p_text, pp, span

ALPHA = 0.05
"""The exact McNemar test's level: a paired difference is resolved when p < ALPHA."""


TARGET_WIDTH = 0.005
"""A difference is bounded when its valid 95 % interval is at most this wide (0.5 percentage
points, issue 15's bar for a conclusive traffic finding)."""


PAIRED_BOOTSTRAP_SEED = 0
"""The paired bootstrap's generator seed: the same runs give the same report."""


def matched_runs(sweep: SweepData, ok: pd.DataFrame, a: str, b: str) -> pd.DataFrame | None:
    """Runs of `a` and `b` that share every grid value but the strategy, and the seed: one row per
    pair, columns suffixed _a and _b; None if a strategy has two runs at one grid point and seed
    (the pairing would be ambiguous)."""
    keys = list(dict.fromkeys([*(k for k in sweep.grid if k != "strategy" and k in ok), "speed_mph", "seed"]))
    left, right = ok[ok["strategy"] == a], ok[ok["strategy"] == b]
    if left.duplicated(keys).any() or right.duplicated(keys).any():
        return None
    return left.merge(right, on=keys, suffixes=("_a", "_b"))


def run_tables(
    sweep: SweepData, run_ids: Sequence[str], known: dict[str, pd.DataFrame] | None = None
) -> dict[str, pd.DataFrame] | None:
    """The event tables of these runs (runs/<run_id>.parquet; those in `known` are not read again),
    or None if one is missing."""
    tables = {}
    for run_id in run_ids:
        if known is not None and run_id in known:
            tables[run_id] = known[run_id]
            continue
        table = read_run_series(sweep.folder, run_id)
        if table is None:
            return None
        tables[run_id] = table
    return tables


class EventPairs(NamedTuple):
    """Paired units over matched runs: n in all, b with the event under the first strategy only,
    c under the second only, and per matched run (in `matched` order) its b minus its c."""

    n: int
    b: int
    c: int
    per_run: np.ndarray


def paired_event_units(
    matched: pd.DataFrame, events: dict[str, pd.DataFrame], rule: PairRule
) -> pd.DataFrame | None:
    """The units of the event rows paired by `rule` over the matched runs (`paired_units`, with
    "pair" the matched run's position in `matched`); None if a run's table is missing or its rows
    cannot pair. Read once; `event_pairs` counts any subset of the matched runs from it."""
    tables: dict[str, list[pd.DataFrame]] = {"a": [], "b": []}
    for pair, row in enumerate(matched.itertuples()):
        for side in ("a", "b"):
            table = events.get(getattr(row, f"run_id_{side}"))
            if table is None:
                return None
            units = rule.units(table[table["kind"] == rule.kind])
            if units is None:
                return None
            tables[side].append(units.assign(pair=pair))
    if not tables["a"]:
        return None
    keys = ["pair", "av", "unit"]
    left, right = pd.concat(tables["a"]), pd.concat(tables["b"])
    if "trial" in left:  # units that are trials on neither side are no units
        trials = pd.concat([left.loc[left["trial"], keys], right.loc[right["trial"], keys]]).drop_duplicates()
        left, right = left.merge(trials, on=keys), right.merge(trials, on=keys)
    return paired_units(left, right, keys, "hit")


def event_pairs(units: pd.DataFrame, matched: pd.DataFrame, runs: pd.DataFrame) -> EventPairs:
    """The paired units (of `paired_event_units` over `matched`) of the matched runs `runs`, rows
    of `matched`, counted, and each run's b minus c in `runs`' order."""
    positions = np.flatnonzero(matched.index.isin(runs.index))
    part = units[units["pair"].isin(positions)]
    counts = count_pairs(part)
    one_way = part["a"].astype(int) - part["b"].astype(int)  # +1 a only, -1 b only, 0 alike
    per_run = one_way.groupby(part["pair"]).sum().reindex(list(positions), fill_value=0).to_numpy()
    return EventPairs(counts.n, counts.b, counts.c, per_run)


def _flip_p(pairs: EventPairs, seeds: pd.Series) -> float:
    """The sign-flip p of the paired units' one-way differences summed per seed (`seeds`: the
    matched runs' seeds, in order): a seed is the independent unit, its runs in several grid cells
    share its traffic. Seeded: the same runs give the same report."""
    per_seed = pd.Series(pairs.per_run).groupby(seeds.to_numpy()).sum().to_numpy()
    return sign_flip_p(per_seed, np.random.default_rng(PAIRED_BOOTSTRAP_SEED))


MIN_DIFFERING_RUNS = 5
"""A bootstrap over runs says what this size could detect only when at least this many matched runs
differ between the strategies: its spread rests on them alone."""


def _detectable(paired: Difference, pairs: EventPairs | None, differing_runs: int) -> float:
    """The smallest difference this size detects: from the discordance of the paired units if
    there are any, else from the bootstrap interval (NaN if fewer than MIN_DIFFERING_RUNS matched
    runs differ: too little variation to say)."""
    if pairs is not None:
        return mcnemar_detectable_difference(pairs.b, pairs.c, pairs.n)
    if differing_runs < MIN_DIFFERING_RUNS:
        return math.nan
    return minimum_detectable_difference(paired)


class _PairedCell(NamedTuple):
    """One row of a paired comparison: the bootstrap difference, the independent interval (None
    without trials on a side), the event pairs (units, b, c) if they pair, the exact paired
    interval (None without discordant pairs), the valid paired interval (None without pairs) and
    the detectable difference."""

    paired: Difference
    independent: Difference | None
    pairs: EventPairs | None
    exact: Difference | None
    bounds: Difference | None
    detectable: float


def is_resolved(pairs: EventPairs | None, exact: Difference | None, seeds: pd.Series) -> bool:
    """Whether a paired difference is resolved: discordant pairs, and the seed-level sign-flip test
    at p < ALPHA; where no two matched runs share a seed, McNemar's exact test too (pooled over cells
    that share their seeds, only the seed-level test holds)."""
    if pairs is None or exact is None:
        return False
    flip = _flip_p(pairs, seeds)
    if seeds.duplicated().any():
        return flip < ALPHA
    return mcnemar_exact(pairs.b, pairs.c) < ALPHA and flip < ALPHA


def paired_cells(
    sweep: SweepData,
    c: Comparison,
    matched: pd.DataFrame,
    groups: Sequence[str],
    events: dict[str, pd.DataFrame] | None,
) -> tuple[list[str], list[dict[str, object]], _PairedCell]:
    """One comparison over its runs matched by seed: the grouping columns present, a table row per
    combination of them (and one for all), and the pooled cell (all combinations together)."""
    tables = (
        run_tables(sweep, [*matched["run_id_a"], *matched["run_id_b"]], known=events) if c.pairs else None
    )
    units = paired_event_units(matched, tables, c.pairs) if c.pairs and tables is not None else None
    rows = []
    pooled: _PairedCell | None = None
    group_cols = [g for g in groups if g in matched]
    label = (
        matched[group_cols].astype(str).agg("|".join, axis=1) if group_cols else pd.Series("", matched.index)
    )
    combos = [] if not group_cols else sorted(set(map(tuple, matched[group_cols].to_numpy().tolist())))
    for combo in [*combos, None]:
        if combo is None:
            part = matched
        else:
            part = matched[(matched[group_cols] == pd.Series(combo, index=group_cols)).all(axis=1)]
        cols = [
            part[f"{c.events}_a"],
            part[f"{c.trials}_a"],
            part[f"{c.events}_b"],
            part[f"{c.trials}_b"],
        ]
        ea, ta, eb, tb = (x.fillna(0).to_numpy(dtype=float) for x in cols)
        paired = paired_bootstrap_difference(
            ea, ta, eb, tb, np.random.default_rng(PAIRED_BOOTSTRAP_SEED),
            strata=label.loc[part.index].to_numpy(),
        )  # fmt: skip
        independent = (
            newcombe_interval(int(ea.sum()), int(ta.sum()), int(eb.sum()), int(tb.sum()))
            if ta.sum() > 0 and tb.sum() > 0
            else None
        )
        pairs = event_pairs(units, matched, part) if units is not None else None
        exact = mcnemar_difference(pairs.b, pairs.c, pairs.n) if pairs and pairs.b + pairs.c else None
        bounds = paired_difference_bounds(pairs.b, pairs.c, pairs.n) if pairs else None
        detectable = _detectable(paired, pairs, int(np.sum((ea != eb) | (ta != tb))))
        rows.append(
            {
                **{
                    NAMES.get(g, g): ("all" if combo is None else value_text(v))
                    for g, v in zip(group_cols, combo or [None] * len(group_cols), strict=True)
                },
                "matched runs": len(part),
                f"`{c.a}`": f"{int(ea.sum())}/{int(ta.sum())}",
                f"`{c.b}`": f"{int(eb.sum())}/{int(tb.sum())}",
                "rate difference (pp)": pp(paired.difference),
                "paired bootstrap 95 % (pp)": span(paired),
                "independent 95 % (pp)": span(independent),
                "discordant pairs": f"{pairs.b} / {pairs.c} of {pairs.n}" if pairs else "n/a",
                "conditional exact 95 % (pp)": span(exact, 2)
                if exact
                else ("no discordant pair" if pairs else "n/a"),
                "McNemar p": p_text(mcnemar_exact(pairs.b, pairs.c)) if pairs else "n/a",
                "seed sign-flip p": p_text(_flip_p(pairs, part["seed"])) if pairs else "n/a",
                "valid 95 % (pp)": span(bounds, 2),
                "detectable (pp)": f"{100.0 * detectable:.2f}" if math.isfinite(detectable) else "n/a",
            }
        )
        if combo is None:
            pooled = _PairedCell(paired, independent, pairs, exact, bounds, detectable)
    assert pooled is not None
    return group_cols, rows, pooled


def paired_comparisons(
    sweep: SweepData,
    ok: pd.DataFrame,
    by: dict[str, pd.DataFrame],
    groups: Sequence[str] = ("speed_mph",),
    events: dict[str, pd.DataFrame] | None = None,
) -> tuple[list[str], list[Block]]:
    """Per declared comparison: the difference a - b of the pooled rate over runs matched by seed,
    with its paired bootstrap interval (runs resampled within each speed) against the interval
    were the two independent; for a comparison with event pairs, the discordant units, the exact
    McNemar test and the exact interval of the paired difference, which then decides whether the
    difference is resolved; the minimum detectable difference at this size. One headline (all
    `groups` pooled) and a table per combination of `groups` (by default the speed); the bootstrap
    resamples runs within each combination. `events`: run tables already read (reused, not read
    again)."""
    headlines: list[str] = []
    blocks: list[Block] = []
    for c in COMPARISONS:
        if c.a not in by or c.b not in by:
            continue
        matched = matched_runs(sweep, ok, c.a, c.b)
        if matched is None or matched.empty:
            if matched is None:
                blocks.append(
                    Para(
                        f"No paired comparison of `{c.a}` and `{c.b}`: a strategy ran twice at one grid point and seed."
                    )
                )
            continue
        group_cols, rows, pooled = paired_cells(sweep, c, matched, groups, events)
        paired, independent, pairs, exact, bounds, _ = pooled
        if independent is None:  # no trials on one side: nothing to compare
            blocks.append(
                Para(f"No paired comparison of `{c.a}` and `{c.b}` on {c.trials}: none in one of them.")
            )
            continue
        # One finding per sentence: the paired answer and its verdict. Every interval, the seeds'
        # test and the detectable difference are in the table below it (its "all" row).
        scope = "all speeds pooled" if group_cols in (["speed_mph"], []) else "the whole sweep pooled"
        text = f"{c.what}, paired on {len(matched)} runs matched by seed, `{c.a}` minus `{c.b}`, {scope}: "
        if pairs is not None and bounds is not None:
            assert c.pairs is not None
            p_value = mcnemar_exact(pairs.b, pairs.c)
            if exact is None:
                text += f"none of {pairs.n} {c.trials_noun} paired by {c.pairs.unit} {c.verb} under one strategy only"
            else:
                text += (
                    f"{pairs.b} {c.verb} only with `{c.a}` and {pairs.c} only with `{c.b}` of {pairs.n}"
                    f" {c.trials_noun} paired by {c.pairs.unit}, {pp(exact.difference, 2)} points per paired"
                    f" unit (exact McNemar p {p_text(p_value, '= ')})"
                )
            width = bounds.high - bounds.low
            resolved = is_resolved(pairs, exact, matched["seed"])
            if matched["seed"].duplicated().any():
                # Pooled over grid cells that share their seeds (and so their traffic): McNemar's test
                # and the valid interval count the cells' units as independent, which they are not.
                text += (
                    "; resolved by the seeds' sign-flip test (the cells share their seeds)"
                    if resolved
                    else "; not resolved by the seeds' sign-flip test (the cells share their seeds)"
                )
            elif resolved:
                text += f"; resolved: McNemar's and the seeds' p < {ALPHA:g}"
            else:
                if exact is None:
                    text += "; not resolved: no discordant pair"
                elif p_value < ALPHA:
                    text += f"; not resolved: McNemar p < {ALPHA:g}, but not over the seeds (their units may be alike)"
                else:
                    text += f"; not resolved: McNemar p >= {ALPHA:g}"
                text += (
                    f"; bounded: the valid interval is at most {100.0 * TARGET_WIDTH:.1f} points wide"
                    if width <= TARGET_WIDTH
                    else f"; not bounded: the valid interval is wider than {100.0 * TARGET_WIDTH:.1f} points"
                )
        elif c.pairs:
            # The runs' outcomes pair up, but not here: the bootstrap over runs alone cannot decide
            # (the two rates have different denominators).
            text += f"the rates differ by {pp(paired.difference)} points; not decided: the pairing by {c.pairs.unit} needs every matched run's event table"
            if c.pairs is EPISODE_PAIRS:
                text += " with its episodes' conflict flags (written since issue 15)"
        else:
            resolved = paired.low > 0.0 or paired.high < 0.0
            text += (
                f"the rates differ by {pp(paired.difference)} points {span(paired)} (bootstrap over the matched"
                f" runs); {'resolved' if resolved else 'not resolved'}: the paired interval"
                f" {'excludes' if resolved else 'contains'} 0"
            )
        headlines.append(text + ".")
        blocks += [
            Para(f"Paired comparison, `{c.a}` against `{c.b}` ({md_unescape(c.what)}): runs matched by seed, per {group_text(group_cols)}."),
            Table(pd.DataFrame(rows)),
        ]  # fmt: skip
    return headlines, blocks
