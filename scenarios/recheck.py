"""Rechecks of a stored run: its summary row recomputed from its own series, before a sweep trusts
the record on resume (an edited `collision = false` or `min_gap_m = -5` must not be used).

One function per scenario family (registered in scenarios.registry.RECHECKS): given the run's
configuration, its series as saved and the record's row, the names of the columns that disagree.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import pandas as pd

from scenarios.config import RunConfig


def same(a: Any, b: Any) -> bool:
    """Equal values, NaN (or JSON's null) equal to NaN, floats to 12 significant digits."""

    def missing(x: Any) -> bool:
        return x is None or (isinstance(x, float) and math.isnan(x))

    if missing(a) or missing(b):
        return missing(a) and missing(b)
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-12)
    return bool(a == b)


def recheck_paper_row(config: RunConfig, series: pd.DataFrame, row: dict[str, Any]) -> list[str]:
    """The columns of a paper run's row that its series (and configuration) do not give again. The
    channel's counts are not in the series: they are taken from the row."""
    from analysis.summary import summarise
    from scenarios.paper.timeline import paper_timeline
    from sumo_net import build_network, read_geometry

    timeline = paper_timeline(config, read_geometry(build_network(config.road)))
    stats = SimpleNamespace(
        sent=row.get("messages_sent"),
        delivered=row.get("messages_delivered"),
        lost=row.get("messages_lost"),
        too_old=row.get("messages_too_old"),
    )
    again = summarise(series, config=config, timeline=timeline, channel_stats=stats)
    return [name for name, value in again.items() if not same(value, row.get(name))]


def recheck_density_row(config: RunConfig, series: pd.DataFrame, row: dict[str, Any]) -> list[str]:
    """The columns of a density run's row that its event table does not give again (the counts,
    rates and extremes of encounters, contacts, braking AVs and braking episodes)."""
    kind = series["kind"] if "kind" in series else pd.Series(dtype=str)
    encounters = series[kind == "encounter"]
    contacts = series[kind == "contact"]
    avs = series[kind == "av"]
    collided = encounters[encounters["collision_s"].notna()] if len(encounters) else encounters

    def extreme(frame: pd.DataFrame, column: str, how: str) -> float:
        if column not in frame or not len(frame):
            return math.nan
        values = frame[column].astype(float)
        values = values[values.map(math.isfinite)]
        return float(getattr(values, how)()) if len(values) else math.nan

    n = len(encounters)
    expected = {
        "encounters": n,
        "collisions": len(collided),
        "collision_rate": len(collided) / n if n else math.nan,
        "min_ttc_s": extreme(encounters, "min_ttc_s", "min"),
        "min_gap_m": extreme(encounters, "min_gap_m", "min"),
        "impact_speed_max_mps": extreme(collided, "impact_speed_mps", "max"),
        "braking_avs": len(avs),
        "peak_decel_max_mps2": extreme(avs, "peak_decel_mps2", "max"),
        "brake_episodes": int((kind == "episode").sum()),
        "human_ped_contacts": int((contacts["av_id"].fillna("") == "").sum()) if len(contacts) else 0,
    }
    return [name for name, value in expected.items() if not same(value, row.get(name))]
