"""The paper run's summary row, computed from its per-step series (pure pandas, no SUMO), and the
recheck of a stored row against its series."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import pandas as pd

from scenarios.family import identity
from scenarios.paper.measures import MEASURE_SET
from scenarios.sumo.adapter import SUMO_LOG_COLUMNS
from scenarios.sweeps.recheck import same
from v2v_controller.collision import MOVING_MPS
from v2v_controller.controller import INFO_NONE
from v2v_controller.ttc import NO_TTC_S

if TYPE_CHECKING:  # pragma: no cover - types only
    from scenarios.run_config import RunConfig


def _first(series: pd.DataFrame, mask: pd.Series, column: str) -> float:
    hits = series.loc[mask, column]
    return float(hits.iloc[0]) if len(hits) else math.nan


def summarise(
    series: pd.DataFrame,
    *,
    config: Any,
    timeline: Any,
    channel_stats: Any,
    sumo_counts: dict[str, Any],
) -> dict[str, Any]:
    """One summary row (the columns of scenarios.paper.measures.MEASURE_SET) for a finished run;
    `sumo_counts`: SUMO's log counts (SumoLog.counts), which no series holds.

    - detected_time_s / first_ttc_s: the first step at which the AV has pedestrian information that
      gives a valid TTC (< 10000 s), and that TTC: the paper's "detected time" and "TTC" of Table 2.
    - first_info_time_s: the first step with any pedestrian information (it may give no valid TTC,
      e.g. a pedestrian still waiting at the kerb).
    - collision: the AV's footprint touched the pedestrian's (our geometry, the series' `contact`)
      with the AV moving (above collision.MOVING_MPS) at the first step of contact;
      collision_time_s is that step and impact_speed_mps the AV's speed then. A first contact with
      the AV at rest is a standstill_contact instead (the pedestrian walked into it).
    - sumo_collision, sumo_collision_time_s: SUMO's own report of AV-pedestrian contact (the
      series' `sumo_contact`), a cross-check; sumo_disagrees: one of the two found a contact and
      the other did not.
    - min_gap_m: the smallest footprint clearance; min_distance_m: the smallest distance between the
      AV's sphere centre and the pedestrian's centre.
    - max_pressure_bar: eq. 18's largest command (the post-contact rule's P_max left out: it is no
      decision of the braking law); max_applied_pressure_bar and max_decel_mps2 over every step.
    - stop_gap_m: if the AV ended at rest without contact, the distance along the road from its
      front bumper to the near edge of the pedestrian's path: the crossing centreline minus the
      pedestrian's half-extent along the road (it walks across the road, so its half-width);
      else NaN.
    """
    valid = series["ttc_s"] < NO_TTC_S
    has_info = series["info_source"] != INFO_NONE
    contact = series["contact"].astype(bool)
    sumo = series["sumo_contact"].astype(bool)
    detected_time = _first(series, valid, "t_s")
    detected_source = str(series.loc[valid, "info_source"].iloc[0]) if valid.any() else INFO_NONE
    contact_speed = _first(series, contact, "av_speed_mps")
    collision = bool(contact.any()) and contact_speed > MOVING_MPS
    final_speed = float(series["av_speed_mps"].iloc[-1])
    stop_gap = math.nan
    if not contact.any() and final_speed <= 1e-6:
        # The pedestrian walks north (across the road): its width lies along the road.
        stop_gap = float(timeline.ped_x_m - series["av_x_m"].iloc[-1] - config.scene.ped_width_m / 2.0)
    return {
        **identity(config, with_scenario=False),
        "detected_time_s": detected_time,
        "first_ttc_s": _first(series, valid, "ttc_s"),
        "detected_source": detected_source,
        "first_info_time_s": _first(series, has_info, "t_s"),
        "sensor_detected_time_s": _first(series, series["av_sensor_detects"], "t_s"),
        "v2v_first_arrival_s": _first(series, series["v2v_messages"] > 0, "t_s"),
        "strike_time_s": timeline.strike_time_s,
        "ped_walk_time_s": timeline.ped_walk_time_s,
        "collision": collision,
        "collision_time_s": _first(series, contact, "t_s") if collision else math.nan,
        "impact_speed_mps": contact_speed if collision else math.nan,
        "standstill_contact": bool(contact.any()) and not collision,
        "sumo_collision": bool(sumo.any()),
        "sumo_collision_time_s": _first(series, sumo, "t_s"),
        "sumo_disagrees": bool(sumo.any()) != bool(contact.any()),
        "min_ttc_s": float(series["ttc_s"].min()),
        "min_distance_m": float(series["distance_m"].min()),
        "min_gap_m": float(series["gap_m"].min()),
        "max_decel_mps2": max(0.0, float(-series["av_accel_mps2"].min())),
        "max_pressure_bar": float(series.loc[~series["post_contact"].astype(bool), "pressure_bar"].max()),
        "max_applied_pressure_bar": float(series["applied_pressure_bar"].max()),
        "final_speed_mps": final_speed,
        "stop_gap_m": stop_gap,
        "messages_sent": channel_stats.sent,
        "messages_delivered": channel_stats.delivered,
        "messages_lost": channel_stats.lost,
        "messages_too_old": channel_stats.too_old,
        **{name: sumo_counts.get(name) for name in SUMO_LOG_COLUMNS},
        "steps": len(series),
        "end_time_s": float(series["t_s"].iloc[-1]),
        **MEASURE_SET.computed(series),
        "error": "",
    }


def recheck_row(config: RunConfig, series: pd.DataFrame, row: dict[str, Any]) -> list[str]:
    """The columns of a paper run's row that its series (and configuration) do not give again. The
    channel's and SUMO's log counts are not in the series: they are taken from the row."""
    from scenarios.paper.timeline import paper_timeline
    from sumo_net import build_network, read_geometry

    timeline = paper_timeline(config, read_geometry(build_network(config.road)))
    stats = SimpleNamespace(
        sent=row.get("messages_sent"),
        delivered=row.get("messages_delivered"),
        lost=row.get("messages_lost"),
        too_old=row.get("messages_too_old"),
    )
    sumo = {name: row.get(name) for name in SUMO_LOG_COLUMNS}
    again = summarise(series, config=config, timeline=timeline, channel_stats=stats, sumo_counts=sumo)
    return [name for name, value in again.items() if not same(value, row.get(name))]
