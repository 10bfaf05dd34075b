"""The density family's report sections: the strategies compared speed by speed, or the
collisions against one swept traffic or V2V key, or a table per grid point."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from analysis import plots
from analysis.aggregate import clustered_rate_ci, mean_ci
from analysis.io import read_run_series
from analysis.metrics import aggregate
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
    Bullets,
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    generic_section,
    md_unescape,
    mean_text,
    num,
    numeric,
    pct,
    quantity_text,
    rate_text,
    row_rate,
    speeds_text,
    strategies_in,
    value_text,
    with_added_measures,
)
from scenarios.density.measures import EXTRA, declared
from v2v_controller.strategy import uses_v2v
from v2v_controller.units import MPH_TO_MPS

NEAR_FULL_DECEL_MPS2 = 8.5
"""A braking AV whose peak deceleration exceeds this is counted as braking nearly fully."""
FULL_DECEL_MPS2 = 9.0
"""The deceleration at full pressure when the sweep's manifest does not say (braking.max_decel_mps2)."""


class PairRule(NamedTuple):
    """How one kind of event row pairs up between two strategies' runs of one seed: `unit` names
    a row's matched unit in the text; `units(rows)` gives its key columns "av" and "unit", the
    boolean "hit" and optionally "trial" (units that are trials on neither side are dropped), or
    None if the rows cannot pair (a row naming no AV or other party, or tables
    written before the column the hit is read from)."""

    kind: str
    unit: str
    units: Callable[[pd.DataFrame], pd.DataFrame | None]


def _encounter_units(rows: pd.DataFrame) -> pd.DataFrame | None:
    if rows["av_id"].isna().any() or rows["other_id"].isna().any():
        return None
    return pd.DataFrame({"av": rows["av_id"].to_numpy(dtype=object),
                         "unit": rows["other_id"].to_numpy(dtype=object),
                         "hit": rows["collision_s"].notna().to_numpy()})  # fmt: skip


def _episode_units(rows: pd.DataFrame) -> pd.DataFrame | None:
    """A braking AV's episodes in order: its k-th under one strategy pairs with its k-th under the
    other (the two strategies see the same pedestrians at the same times; the follower may differ
    once the braking differs, so it is not part of the key). Every episode keeps its place in the
    order, followed or not, so one followed on one side only does not shift the rest; a unit is a
    trial if it was followed on either side (`trial`)."""
    if "rear_end_conflict" not in rows or rows["av_id"].isna().any():
        return None
    ordered = rows.sort_values("t_s", kind="stable")
    return pd.DataFrame({"av": ordered["av_id"].to_numpy(dtype=object),
                         "unit": ordered.groupby("av_id").cumcount().to_numpy(),
                         "hit": ordered["rear_end_conflict"].astype(bool).to_numpy(),
                         "trial": (ordered["samples"].astype(float) > 0).to_numpy()})  # fmt: skip


ENCOUNTER_PAIRS = PairRule("encounter", "planned pedestrian and AV", _encounter_units)
EPISODE_PAIRS = PairRule("episode", "braking AV and its k-th braking episode", _episode_units)

ALPHA = 0.05
"""The exact McNemar test's level: a paired difference is resolved when p < ALPHA."""

TARGET_WIDTH = 0.005
"""A difference is bounded when its valid 95 % interval is at most this wide (0.5 percentage
points, issue 15's bar for a conclusive traffic finding)."""


class Comparison(NamedTuple):
    """Strategy `a` against `b` on the pooled rate events / trials, speed by speed; `braking`: the
    two differ in their braking law, so their braking AVs' peak decelerations are compared too;
    `pairs`: how the event rows pair up between the strategies (in the runs of one seed) for the
    exact McNemar test and the valid paired interval, or None."""

    a: str
    b: str
    events: str
    trials: str
    what: str
    braking: bool = False
    pairs: PairRule | None = None
    trials_noun: str = "encounters"
    verb: str = "collided"


COMPARISONS: tuple[Comparison, ...] = (
    Comparison(
        "v2v", "no_v2v", "collisions", "encounters", "Random traffic, AV-pedestrian collisions per encounter",
        pairs=ENCOUNTER_PAIRS,
    ),
    Comparison(
        "v2v", "v2v_full_brake", "rear_end_conflicts", "followed_episodes",
        "Does proportional braking lower the risk behind? Rear-end conflicts per followed braking episode",
        braking=True, pairs=EPISODE_PAIRS, trials_noun="followed episodes", verb="had a rear-end conflict",
    ),
)  # fmt: skip
"""The strategy section's headline comparisons, as data: a new one is one line."""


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
        parts.append(f"{speed:g} mph {rate_text(*ra)} against {rate_text(*rb)}")
        verdict = _compare(ra, rb)
        if verdict == "lower":
            lower.append(speed)
        elif verdict == "higher":
            higher.append(speed)
    if lower or higher:
        verdict = "; ".join(
            text for text in (
                f"lower with `{a}` at {speeds_text(lower)} mph" if lower else "",
                f"higher with `{a}` at {speeds_text(higher)} mph" if higher else "",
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
        f" (all speeds pooled: {rate_text(*pooled_a)} against {rate_text(*pooled_b)})."
    )


def strategy_section(sweep: SweepData, figures: Path) -> Section:
    """The strategies on the same random scenes: pedestrian and rear-end risk, braking: headlines
    from COMPARISONS, one bullet per strategy, two figures and a table per speed and strategy."""
    ok = finished_runs(sweep.summary)
    table = aggregate(ok, ["speed_mph", "strategy"], declared())
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    if table.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    panels = plots.strategy_panels(
        table, sweep.figure(figures, "panels"), title=f"{md_unescape(sweep.name)}: by strategy"
    )
    bars = plots.grouped_bars(
        table, "speed_mph", "rear_end_conflict_rate", sweep.figure(figures, "rear_end"),
        x_label="speed (mph)", y_label="rear-end conflicts per followed braking episode",
        title="Rear-end conflict rate by strategy (95 % Wilson intervals)",
    )  # fmt: skip
    by = {s: ok[ok["strategy"] == s] for s in strategies_in(ok)}
    events = _event_tables(sweep)
    headlines = _strategy_headlines(sweep, ok, by, events)
    paired, paired_tables = _paired_comparisons(sweep, ok, by, events=events)
    headlines += paired
    section.headlines += headlines
    section.blocks += [
        Bullets(tuple(_strategy_bullets(sweep, ok, by, events))),
        *paired_tables,
        Image(panels, "By strategy against speed: pedestrian collisions per encounter and rear-end conflicts per followed braking episode (95 % Wilson bands, pooled over seeds); a braking AV's peak deceleration (mean over a run's braking AVs, then over seeds) and the smallest follower TTC (95 % t bands over seeds)."),
        Image(bars, "Rear-end conflicts (follower TTC <= 1.5 s or DRAC > 3.35 m/s^2) per followed braking episode (one with a vehicle behind), by strategy and speed."),
        Table(_strategy_table(table)),
    ]  # fmt: skip
    return section


def _strategy_headlines(
    sweep: SweepData, ok: pd.DataFrame, by: dict[str, pd.DataFrame], events: dict[str, pd.DataFrame] | None
) -> list[str]:
    """One headline per declared comparison whose two strategies ran (and, for one that compares
    braking laws, the braking AVs' peak decelerations speed by speed)."""
    headlines = []
    for c in COMPARISONS:
        if c.a not in by or c.b not in by:
            continue
        headlines.append(compare_by_speed(ok, c.a, c.b, c.events, c.trials, c.what))
        if not c.braking:
            continue
        decel = []
        for speed in sorted(ok["speed_mph"].astype(float).unique()):
            means = [
                mean_ci(by[s].loc[by[s]["speed_mph"] == speed, "peak_decel_mean_mps2"].to_numpy(dtype=float))[
                    0
                ]
                for s in (c.a, c.b)
            ]
            decel.append(f"{speed:g} mph {num(means[0])} against {num(means[1])}")
        headlines.append(
            "A braking AV's peak deceleration (m/s^2, mean over a run's braking AVs, then over runs), "
            f"`{c.a}` against `{c.b}`, speed by speed: " + "; ".join(decel) + _hard_share(sweep, events, (c.a, c.b)) + "."
        )  # fmt: skip
    return headlines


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


def _p_text(p: float, equals: str = "") -> str:
    """A p-value to 3 decimals, "< 0.001" below that (`equals` goes before a stated value)."""
    return "< 0.001" if p < 0.0005 else f"{equals}{p:.3f}"


def _pp(value: float, digits: int = 1) -> str:
    return f"{100.0 * value:+.{digits}f}" if math.isfinite(value) else "n/a"


def _span(d: Difference | None, digits: int = 1) -> str:
    return f"[{_pp(d.low, digits)}, {_pp(d.high, digits)}]" if d is not None else "n/a"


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


def _group_text(groups: Sequence[str]) -> str:
    """'speed', or the grouping quantities' names joined by ' x '."""
    names = ["speed" if g == "speed_mph" else NAMES.get(g, g) for g in groups]
    return " x ".join(names) or "sweep"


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


def _paired_cells(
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
                "rate difference (pp)": _pp(paired.difference),
                "paired bootstrap 95 % (pp)": _span(paired),
                "independent 95 % (pp)": _span(independent),
                "discordant pairs": f"{pairs.b} / {pairs.c} of {pairs.n}" if pairs else "n/a",
                "conditional exact 95 % (pp)": _span(exact, 2)
                if exact
                else ("no discordant pair" if pairs else "n/a"),
                "McNemar p": _p_text(mcnemar_exact(pairs.b, pairs.c)) if pairs else "n/a",
                "seed sign-flip p": _p_text(_flip_p(pairs, part["seed"])) if pairs else "n/a",
                "valid 95 % (pp)": _span(bounds, 2),
                "detectable (pp)": f"{100.0 * detectable:.2f}" if math.isfinite(detectable) else "n/a",
            }
        )
        if combo is None:
            pooled = _PairedCell(paired, independent, pairs, exact, bounds, detectable)
    assert pooled is not None
    return group_cols, rows, pooled


def _paired_comparisons(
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
        group_cols, rows, pooled = _paired_cells(sweep, c, matched, groups, events)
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
                    f" {c.trials_noun} paired by {c.pairs.unit}, {_pp(exact.difference, 2)} points per paired"
                    f" unit (exact McNemar p {_p_text(p_value, '= ')})"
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
            text += f"the rates differ by {_pp(paired.difference)} points; not decided: the pairing by {c.pairs.unit} needs every matched run's event table"
            if c.pairs is EPISODE_PAIRS:
                text += " with its episodes' conflict flags (written since issue 15)"
        else:
            resolved = paired.low > 0.0 or paired.high < 0.0
            text += (
                f"the rates differ by {_pp(paired.difference)} points {_span(paired)} (bootstrap over the matched"
                f" runs); {'resolved' if resolved else 'not resolved'}: the paired interval"
                f" {'excludes' if resolved else 'contains'} 0"
            )
        headlines.append(text + ".")
        blocks += [
            Para(f"Paired comparison, `{c.a}` against `{c.b}` ({md_unescape(c.what)}): runs matched by seed, per {_group_text(group_cols)}."),
            Table(pd.DataFrame(rows)),
        ]  # fmt: skip
    return headlines, blocks


def _strategy_bullets(
    sweep: SweepData, ok: pd.DataFrame, by: dict[str, pd.DataFrame], events: dict[str, pd.DataFrame] | None
) -> list[str]:
    """Per strategy, all speeds pooled: its pedestrian, rear-end, braking and V2V numbers."""
    overall = aggregate(ok.assign(all="all"), ["all", "strategy"], declared())
    bullets = []
    for s, runs in by.items():
        row = overall[overall["strategy"] == s].iloc[0]
        impacts = runs["impact_speed_max_mps"].dropna()
        anatomy = _collision_anatomy(sweep, events, s)
        bullets.append(
            f"`{s}`, all speeds pooled: pedestrian collisions per encounter {row_rate(row, 'collision_rate')}"
            + (f" ({anatomy})" if anatomy else "")
            + (f", impact speeds up to {impacts.max():.1f} m/s" if len(impacts) else "")
            + f"; standstill contacts {int(runs['standstill_contacts'].sum())};"
            f" conflicts (sphere TTC <= 1.5 s) per encounter {row_rate(row, 'conflict_rate')};"
            f" rear-end conflicts per followed braking episode {row_rate(row, 'rear_end_conflict_rate')}, follower contacts"
            f" {int(runs['follower_contacts'].sum())}, SUMO rear-end collisions"
            f" {int(runs['rear_end_collisions'].sum())} (an AV hit: {int(runs['av_rear_end_collisions'].sum())});"
            f" a braking AV's peak deceleration {mean_text(row, 'peak_decel_mean_mps2')} m/s^2 (mean over a run's"
            f" braking AVs, then over runs), the largest peak in a run {mean_text(row, 'peak_decel_max_mps2')} m/s^2,"
            f" the largest peak jerk in a run {mean_text(row, 'peak_jerk_max_mps3', 0)} m/s^3,"
            f" {mean_text(row, 'hard_braking_mean_s')} s above 4 m/s^2;"
            f" smallest follower gap {mean_text(row, 'follower_min_gap_m')} m; V2V per run: sent"
            f" {mean_text(row, 'messages_sent', 0)}, delivered {mean_text(row, 'messages_delivered', 0)}, lost"
            f" {mean_text(row, 'messages_lost', 0)}; age of the V2V information behind brake decisions"
            f" {mean_text(row, 'v2v_age_mean_s')} s; pedestrians hit by human drivers"
            f" {int(runs['human_ped_contacts'].sum())} ({int(runs['human_ped_collisions'].sum())} with the vehicle"
            f" moving); vehicle-pedestrian contacts SUMO's own check disagrees on {int(runs['sumo_disagreements'].sum())}."
        )
    return bullets


def _strategy_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per speed and strategy: the rates with their intervals and the braking and follower means."""
    rows = []
    for _, row in table.iterrows():
        rows.append(
            {
                "speed (mph)": value_text(row["speed_mph"]),
                "strategy": row["strategy"],
                "runs": int(row["runs"]),
                "collisions / encounters": row_rate(row, "collision_rate"),
                "conflicts (TTC <= 1.5 s)": pct(row["conflict_rate"]),
                "rear-end conflicts / followed episodes": row_rate(row, "rear_end_conflict_rate"),
                "braking AV peak decel (m/s^2)": mean_text(row, "peak_decel_mean_mps2"),
                "largest peak jerk (m/s^3)": mean_text(row, "peak_jerk_max_mps3", 0),
                "follower min TTC (s)": mean_text(row, "follower_min_ttc_s"),
                "follower max DRAC (m/s^2)": mean_text(row, "follower_max_drac_mps2"),
                "lead time (s)": mean_text(row, "lead_time_mean_s"),
            }
        )  # fmt: skip
    return pd.DataFrame(rows)


def _event_tables(sweep: SweepData) -> dict[str, pd.DataFrame] | None:
    """Every finished run's event table (runs/<run_id>.parquet), read once; None if one is missing."""
    return run_tables(sweep, list(finished_runs(sweep.summary)["run_id"]))


def _hard_share(sweep: SweepData, events: dict[str, pd.DataFrame] | None, strategies: Sequence[str]) -> str:
    """From the runs' event tables: the share of braking AVs whose peak deceleration exceeds
    NEAR_FULL_DECEL_MPS2 (near full braking), per strategy; '' when the tables are not there.
    """
    if events is None:
        return ""
    ok = finished_runs(sweep.summary)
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
    ok = finished_runs(sweep.summary)
    short, long_speeds, total = 0, [], 0
    for _, run in ok[ok["strategy"] == strategy].iterrows():
        table = events[run["run_id"]]
        hits = table[(table["kind"] == "encounter") & table["collision_s"].notna()]
        for _, hit in hits.iterrows():
            total += 1
            first = hit["own_detection_s"]
            if uses_v2v(strategy) and (math.isnan(first) or hit["v2v_first_s"] < first):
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
                f" ({'the 95 % intervals overlap' if _compare(_agg_rate(first), _agg_rate(last)).startswith('not') else 'the 95 % intervals are apart'})"
                if len(ordered) > 1
                else ""
            )
            + "."
        )
    by = {s: ok[ok["strategy"] == s] for s in strategies_in(ok)}
    varying = [k for k in ("speed_mph", param) if k in ok and ok[k].nunique() > 1]
    paired, paired_blocks = _paired_comparisons(sweep, ok, by, groups=varying)
    headlines += [f"{sweep.name}: {text}" for text in paired]
    section.headlines += headlines
    section.blocks += [*blocks, Table(pd.DataFrame(rows)), *paired_blocks]
    return section


def _agg_rate(row: pd.Series, name: str = "collision_rate") -> tuple[float, float, float, int, int]:
    return (
        float(row[name]),
        float(row[f"{name}_low"]),
        float(row[f"{name}_high"]),
        int(row[f"{name}_events"]),
        int(row[f"{name}_trials"]),
    )


def _grid_table(sweep: SweepData, ok: pd.DataFrame, keys: list[str], section: Section) -> pd.DataFrame:
    """Per grid point its runs and rates; per strategy a headline pooled over the grid."""
    table = aggregate(ok, keys, declared())
    frame = table[[*keys, "runs"]].assign(
        collisions_per_encounter=[row_rate(r, "collision_rate") for _, r in table.iterrows()],
        rear_end_conflicts_per_episode=[row_rate(r, "rear_end_conflict_rate") for _, r in table.iterrows()],
    )
    for strategy in strategies_in(ok):
        pooled = _pooled(ok[ok["strategy"] == strategy], "collisions", "encounters")
        section.headlines.append(
            f"{sweep.name}, `{strategy}`, all grid points pooled: collisions per encounter {rate_text(*pooled)}"
            " (see its table for each point)."
        )
    return frame


def section_for(sweep: SweepData, figures: Path) -> Section:
    """Pick the analysis that fits the density sweep's grid; measures added to the family (not
    written about by hand here) follow as a table per grid point."""
    return with_added_measures(_analysis(sweep, figures), sweep, EXTRA, "density")


def _analysis(sweep: SweepData, figures: Path) -> Section:
    from scenarios.density.channel_report import channel_section, is_channel_sweep

    if is_channel_sweep(sweep):
        return channel_section(sweep, figures)
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    if not swept and "strategy" in sweep.grid:
        return strategy_section(sweep, figures)
    if len(swept) == 1 and not sweep.unknown_keys and numeric(sweep.grid[swept[0]]):
        return density_param_section(sweep, swept[0], figures)
    return generic_section(sweep, _grid_table)
