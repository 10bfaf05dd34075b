"""The density run's summary row (its columns declared in scenarios.density.measures) and the
recheck of a stored row against its event table."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import pandas as pd

from analysis.metrics import columns
from scenarios.density import measures
from scenarios.density.plan import density_of
from scenarios.sweeps.recheck import same

if TYPE_CHECKING:  # pragma: no cover - types only
    from scenarios.density.metrics import DensityMetrics
    from scenarios.density.plan import DensityPlan
    from scenarios.run_config import RunConfig
    from v2v_controller.channel import Channel


def summary_row(
    config: RunConfig,
    plan: DensityPlan,
    metrics: DensityMetrics,
    channel: Channel,
    steps: int,
    end_s: float,
    sumo_counts: dict[str, Any],
) -> dict[str, Any]:
    """The run's row: identity, then every declared measure in declaration order, then "error";
    `sumo_counts`: SUMO's log counts (SumoLog.counts)."""
    from v2v_controller.its_g5_channel import link_values

    stats = channel.stats
    values = {
        "vehicles_planned": len(plan.vehicles),
        "avs_planned": len(plan.av_ids),
        "equipped_planned": len(plan.equipped_ids),
        **metrics.row(),
        "messages_sent": stats.sent,
        "messages_delivered": stats.delivered,
        "messages_lost": stats.lost,
        "messages_out_of_range": stats.out_of_range,
        "messages_too_old": stats.too_old,
        **link_values(channel),
        **sumo_counts,
        "steps": steps,
        "end_time_s": end_s,
        **measures.MEASURE_SET.computed(metrics),
    }
    return {
        **measures.density_identity(config),
        **{name: values[name] for name in columns(measures.declared())},
        "error": "",
    }


def recheck_row(config: RunConfig, series: pd.DataFrame, row: dict[str, Any]) -> list[str]:
    """The columns of a density run's row that its event table does not give again (the counts,
    rates and extremes of encounters, contacts, braking AVs and braking episodes; the rear-end
    conflicts from the followers' TTC and DRAC at the run's thresholds)."""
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
    episodes = series[kind == "episode"]
    followed = episodes[episodes["samples"].astype(float) > 0] if len(episodes) else episodes
    rear = density_of(config)
    conflicted = (
        (followed["follower_min_ttc_s"].astype(float) <= rear.rear_ttc_s)
        | (followed["follower_max_drac_mps2"].astype(float) > rear.rear_drac_mps2)
        if len(followed)
        else pd.Series(dtype=bool)
    )
    # The episode rows' own flag (series written since issue 15) must say the same per episode.
    flag_agrees = "rear_end_conflict" not in followed or bool(
        (followed["rear_end_conflict"].astype(bool) == conflicted).all()
    )
    expected = {
        "encounters": n,
        "collisions": len(collided),
        "collision_rate": len(collided) / n if n else math.nan,
        "min_ttc_s": extreme(encounters, "min_ttc_s", "min"),
        "min_gap_m": extreme(encounters, "min_gap_m", "min"),
        "impact_speed_max_mps": extreme(collided, "impact_speed_mps", "max"),
        "braking_avs": len(avs),
        "peak_decel_max_mps2": extreme(avs, "peak_decel_mps2", "max"),
        "brake_episodes": len(episodes),
        "followed_episodes": len(followed),
        "rear_end_conflicts": int(conflicted.sum()),
        "human_ped_contacts": int((contacts["av_id"].fillna("") == "").sum()) if len(contacts) else 0,
    }
    wrong = [name for name, value in expected.items() if not same(value, row.get(name))]
    if not flag_agrees and "rear_end_conflicts" not in wrong:
        wrong.append("rear_end_conflicts")  # the count may agree while a flag does not
    return wrong
