"""The section of a density sweep run on the its_g5 channel (docs/channel.md): the channel's load
against traffic and V2V penetration, the delivery ratio against distance at the loads the packets
met, the findings per cell and the paired comparisons on shared seeds."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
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
    num,
    pct,
    row_rate,
    strategies_in,
    value_text,
)
from scenarios.density.measures import declared
from scenarios.density.report.pairing import paired_comparisons

PENETRATION = "equipped_share"


FLOW = "flow_veh_per_h_per_lane"


PDR_DISTANCES_M = np.arange(0.0, 501.0, 10.0)
"""Where the report draws each cell's PDR curve (m)."""


def is_channel_sweep(sweep: SweepData) -> bool:
    """Whether every finished run of the sweep ran on its_g5 (the rows' v2v_model)."""
    ok = finished_runs(sweep.summary)
    return "v2v_model" in ok and len(ok) > 0 and bool((ok["v2v_model"] == "its_g5").all())


def _cell(row: pd.Series, keys: list[str]) -> str:
    parts = []
    for key in keys:
        value = row[key]
        if key == PENETRATION:
            parts.append(f"{100 * float(value):g} % equipped")
        elif key == FLOW:
            parts.append(f"{float(value):g} veh/h/lane")
        elif key == "speed_mph":
            parts.append(f"{float(value):g} mph")
        else:
            parts.append(f"{NAMES.get(key, key)} {value_text(value)}")
    return ", ".join(parts)


def load_headlines(name: str, table: pd.DataFrame, keys: list[str]) -> list[str]:
    """One sentence each: where the mean CBR is lowest and highest and how high its 95th percentile
    goes; the model's PDR at 100 m over the cells; DCC's mean interval where the load is highest.
    `table`: the sweep aggregated by its cells (analysis.aggregate), both strategies pooled."""
    if table.empty or not table["cbr_mean_mean"].notna().any():
        return []
    low = table.loc[table["cbr_mean_mean"].idxmin()]
    high = table.loc[table["cbr_mean_mean"].idxmax()]
    sentences = [
        f"{name}: the mean channel busy ratio is lowest at {_cell(low, keys)} ({num(low['cbr_mean_mean'])})"
        f" and highest at {_cell(high, keys)} ({num(high['cbr_mean_mean'])}); its 95th percentile"
        f" reaches {num(float(table['cbr_p95_mean'].max()))} at most.",
        f"{name}: the link model's PDR at 100 m, at the loads the packets met, is"
        f" {num(float(table['pdr_100m_mean'].min()))}-{num(float(table['pdr_100m_mean'].max()))} over the"
        f" cells; at 200 m {num(float(table['pdr_200m_mean'].min()))}-{num(float(table['pdr_200m_mean'].max()))}.",
        f"{name}: where the load is highest, DCC's mean interval between a vehicle's messages is"
        f" {num(float(high['dcc_interval_mean_s_mean']), 3)} s (relaxed: 0.1 s) and a packet's mean latency"
        f" {num(float(high['latency_mean_ms_mean']))} ms.",
    ]
    return sentences


def pdr_curves(table: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Each cell's PDR against distance: the table (its_g5.PdrTable of the default radio) at the
    cell's mean load and mean packet size; columns label, distance_m, pdr."""
    from v2v_controller.its_g5 import RadioConfig, pdr_table

    table_pdr = pdr_table(RadioConfig())
    rows = []
    for _, row in table.iterrows():
        load, size = float(row["load_mean_mean"]), float(row["packet_bytes_mean_mean"])
        if not (math.isfinite(load) and math.isfinite(size)):
            continue
        values = table_pdr.at(PDR_DISTANCES_M, load, size)
        label = f"{_cell(row, keys)} (load {load:.2f}, {size:.0f} B)"
        rows += [
            {"label": label, "distance_m": d, "pdr": p} for d, p in zip(PDR_DISTANCES_M, values, strict=True)
        ]
    return pd.DataFrame(rows)


def channel_section(sweep: SweepData, figures: Path) -> Section:
    """The section of a density sweep on its_g5."""

    ok = finished_runs(sweep.summary)
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    cells = [k for k in (PENETRATION, FLOW, "speed_mph") if k in ok and ok[k].nunique() > 1]
    keys = cells or [k for k in (PENETRATION, FLOW) if k in ok]
    pooled = aggregate(ok, keys, declared())
    by_strategy = aggregate(ok, [*keys, "strategy"], declared())
    if pooled.empty:
        section.blocks.append(Para("No finished runs."))
        return section
    headlines = load_headlines(sweep.name, pooled, keys)
    by = {s: ok[ok["strategy"] == s] for s in strategies_in(ok)}
    paired, paired_blocks = paired_comparisons(sweep, ok, by, groups=cells)
    headlines += [f"{sweep.name}: {text}" for text in paired]
    section.headlines += headlines
    blocks: list[Block] = []
    x = FLOW if FLOW in cells else keys[0]
    series = PENETRATION if PENETRATION in keys and x != PENETRATION else None
    load_figure = plots.channel_load(
        pooled, x, series, sweep.figure(figures, "cbr"),
        x_label=NAMES.get(x, x), series_label="equipped share" if series == PENETRATION else str(series),
    )  # fmt: skip
    blocks.append(
        Image(
            load_figure,
            "The channel busy ratio against traffic, one line per V2V penetration: the mean over every"
            " V2X vehicle's 100 ms samples (solid, 95 % t band over runs) and its 95th percentile"
            " (dashed), both strategies pooled.",
        )
    )
    curves = pdr_curves(pooled, keys)
    if not curves.empty:
        blocks.append(
            Image(
                plots.pdr_against_distance(curves, sweep.figure(figures, "pdr")),
                "The link model's PDR against distance at each cell's mean offered load and packet size"
                " (its_g5.PdrTable): how far a CPM reaches at the loads the traffic made.",
            )
        )
    rows = []
    for _, row in by_strategy.iterrows():
        rows.append(
            {
                **{NAMES.get(k, k): value_text(row[k]) for k in [*keys, "strategy"]},
                "runs": int(row["runs"]),
                "CBR mean": mean_text(row, "cbr_mean"),
                "CBR p95": mean_text(row, "cbr_p95"),
                "PDR 50 / 100 / 200 m": " / ".join(num(float(row[f"pdr_{d}m_mean"])) for d in (50, 100, 200)),
                "latency (ms)": mean_text(row, "latency_mean_ms"),
                "DCC interval (s)": mean_text(row, "dcc_interval_mean_s", 3),
                "V2V first": row_rate(row, "v2v_first_rate"),
                "lead time (s)": mean_text(row, "lead_time_mean_s"),
                "collisions / encounters": row_rate(row, "collision_rate"),
                "conflicts": pct(row["conflict_rate"]),
                "rear-end conflicts / followed episodes": pct(row.get("rear_end_conflict_rate", math.nan)),
            }
        )
    blocks += [Table(pd.DataFrame(rows)), *paired_blocks]
    section.blocks += blocks
    return section


def applies(sweep: SweepData) -> bool:
    """A sweep on the its_g5 channel."""
    return is_channel_sweep(sweep)


def section(sweep: SweepData, figures: Path) -> Section:
    return channel_section(sweep, figures)
