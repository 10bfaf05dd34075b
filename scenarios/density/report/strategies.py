"""The strategies compared on the same random scenes: pedestrian and rear-end risk and braking,
speed by speed (a sweep whose grid varies only speed and strategy)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis import plots
from analysis.aggregate import mean_ci
from analysis.metrics import aggregate
from analysis.report import (
    Bullets,
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    md_unescape,
    mean_text,
    num,
    pct,
    rate_text,
    row_rate,
    speeds_text,
    strategies_in,
    value_text,
)
from scenarios.density.measures import declared
from scenarios.density.report.anatomy import collision_anatomy, event_tables, hard_share
from scenarios.density.report.comparisons import COMPARISONS
from scenarios.density.report.pairing import paired_comparisons
from scenarios.density.report.text import compare, pooled_rate


def compare_by_speed(ok: pd.DataFrame, a: str, b: str, events: str, trials: str, what: str) -> str:
    """One headline: strategy `a` against `b` on one pooled rate, speed by speed (each speed's rate
    pooled over its seeds), which speeds differ (disjoint 95 % intervals), and all speeds pooled.
    """
    parts, lower, higher = [], [], []
    for speed in sorted(ok["speed_mph"].astype(float).unique()):
        at = ok[ok["speed_mph"] == speed]
        ra = pooled_rate(at[at["strategy"] == a], events, trials)
        rb = pooled_rate(at[at["strategy"] == b], events, trials)
        parts.append(f"{speed:g} mph {rate_text(*ra)} against {rate_text(*rb)}")
        verdict = compare(ra, rb)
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
    pooled_a = pooled_rate(ok[ok["strategy"] == a], events, trials)
    pooled_b = pooled_rate(ok[ok["strategy"] == b], events, trials)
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
    events = event_tables(sweep)
    headlines = _strategy_headlines(sweep, ok, by, events)
    paired, paired_tables = paired_comparisons(sweep, ok, by, events=events)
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
            f"`{c.a}` against `{c.b}`, speed by speed: " + "; ".join(decel) + hard_share(sweep, events, (c.a, c.b)) + "."
        )  # fmt: skip
    return headlines


def _strategy_bullets(
    sweep: SweepData, ok: pd.DataFrame, by: dict[str, pd.DataFrame], events: dict[str, pd.DataFrame] | None
) -> list[str]:
    """Per strategy, all speeds pooled: its pedestrian, rear-end, braking and V2V numbers."""
    overall = aggregate(ok.assign(all="all"), ["all", "strategy"], declared())
    bullets = []
    for s, runs in by.items():
        row = overall[overall["strategy"] == s].iloc[0]
        impacts = runs["impact_speed_max_mps"].dropna()
        anatomy = collision_anatomy(sweep, events, s)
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


def applies(sweep: SweepData) -> bool:
    """A grid that varies the strategy and nothing but the speed besides."""
    swept = [k for k in sweep.grid if k not in ("speed_mph", "strategy")]
    return not swept and "strategy" in sweep.grid


def section(sweep: SweepData, figures: Path) -> Section:
    return strategy_section(sweep, figures)
