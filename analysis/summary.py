"""The per-run summary row, computed from the per-step series (pure pandas, no SUMO)."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from v2v_controller.collision import MOVING_MPS
from v2v_controller.controller import INFO_NONE
from v2v_controller.ttc import NO_TTC_S

SUMMARY_COLUMNS: tuple[str, ...] = (
    "run_id", "speed_mph", "strategy", "latency_s", "latency_distribution", "loss_probability", "seed",
    "detected_time_s", "first_ttc_s", "detected_source", "first_info_time_s", "sensor_detected_time_s",
    "v2v_first_arrival_s", "strike_time_s", "ped_walk_time_s", "collision", "collision_time_s",
    "impact_speed_mps", "standstill_contact", "sumo_collision", "sumo_collision_time_s",
    "sumo_disagrees", "min_ttc_s", "min_distance_m", "min_gap_m",
    "max_decel_mps2", "max_pressure_bar", "max_applied_pressure_bar", "final_speed_mps", "stop_gap_m",
    "messages_sent", "messages_delivered", "messages_lost", "messages_too_old", "steps", "end_time_s",
    "error",
)  # fmt: skip


DENSITY_COLUMNS: tuple[str, ...] = (
    "run_id", "scenario", "speed_mph", "strategy", "latency_s", "latency_distribution",
    "loss_probability", "seed", "flow_veh_per_h_per_lane", "equipped_share", "av_share",
    "ped_rate_per_h", "parked_per_side", "height_aware", "vehicles_planned", "avs_planned",
    "equipped_planned", "avs_seen", "max_vehicles", "pedestrians", "encounters", "conflicts",
    "collisions", "collision_rate", "conflict_rate", "standstill_contacts", "impact_speed_mean_mps",
    "impact_speed_max_mps", "min_ttc_s", "min_gap_m", "lead_time_mean_s", "v2v_first_share",
    "v2v_first_encounters",
    "braking_avs", "peak_decel_max_mps2", "peak_decel_mean_mps2", "peak_jerk_max_mps3",
    "hard_braking_mean_s",
    "brake_episodes", "followed_episodes", "follower_min_gap_m", "follower_min_ttc_s",
    "follower_max_drac_mps2", "follower_contacts", "rear_end_conflicts", "rear_end_conflict_rate",
    "rear_end_collisions",
    "av_rear_end_collisions", "human_ped_contacts", "human_ped_collisions", "sumo_av_ped_contacts",
    "sumo_disagreements", "v2v_age_mean_s", "vehicles_departed",
    "depart_delay_mean_s", "depart_delay_max_s", "messages_sent",
    "messages_delivered", "messages_lost", "messages_out_of_range", "messages_too_old", "steps",
    "end_time_s", "error",
)  # fmt: skip
"""The summary row of a `density` run (scenarios.density.metrics defines each measure)."""


def run_identity(config: Any) -> dict[str, Any]:
    """The leading columns of a run's summary row, from its configuration alone (so a failed run
    keeps them): id, speed, strategy, V2V link and seed; for a density run also the scenario and
    its swept traffic keys.
    """
    identity: dict[str, Any] = {"run_id": config.run_id()}
    if config.run.scenario == "density":
        identity["scenario"] = config.run.scenario
    identity.update(
        speed_mph=config.scene.av_speed_mph,
        strategy=config.run.strategy,
        latency_s=config.v2v.latency_s,
        latency_distribution=config.v2v.latency_distribution,
        loss_probability=config.v2v.loss_probability,
        seed=config.run.seed,
    )
    if config.run.scenario == "density":
        density = config.density
        identity.update(
            flow_veh_per_h_per_lane=density.flow_veh_per_h_per_lane,
            equipped_share=density.equipped_share,
            av_share=density.av_share,
            ped_rate_per_h=density.ped_rate_per_h,
            parked_per_side=density.parked_per_side,
            height_aware=config.sensor.mount_height_m is not None,
        )
    return identity


def row_columns(row: dict[str, Any]) -> tuple[str, ...]:
    """The columns of a summary row: the density scenario's, or the paper scene's."""
    return DENSITY_COLUMNS if row.get("scenario") == "density" else SUMMARY_COLUMNS


def table_columns(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    """The columns of a summary of `rows`: the paper's when every row is a paper run (the file
    it always was), the density columns when every row is a density run, else both (in order).
    """
    kinds = {row_columns(row) for row in rows}
    if kinds == {DENSITY_COLUMNS}:
        return DENSITY_COLUMNS
    if DENSITY_COLUMNS not in kinds:
        return SUMMARY_COLUMNS
    return SUMMARY_COLUMNS[:-1] + tuple(c for c in DENSITY_COLUMNS if c not in SUMMARY_COLUMNS) + ("error",)


def _first(series: pd.DataFrame, mask: pd.Series, column: str) -> float:
    hits = series.loc[mask, column]
    return float(hits.iloc[0]) if len(hits) else math.nan


def summarise(
    series: pd.DataFrame,
    *,
    config: Any,
    timeline: Any,
    channel_stats: Any,
) -> dict[str, Any]:
    """One summary row (SUMMARY_COLUMNS) for a finished run.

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
        **run_identity(config),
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
        "steps": len(series),
        "end_time_s": float(series["t_s"].iloc[-1]),
        "error": "",
    }
