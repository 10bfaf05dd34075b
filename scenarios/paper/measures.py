"""The paper family's summary row, declared once (analysis.metrics.Metric): its columns follow from
these declarations (scenarios.paper.summary.summarise computes them; a test holds its keys equal), and so
does the summary table of docs/model.md. Definitions: summarise's docstring.
"""

from __future__ import annotations

from analysis.metrics import MeasureSet, Metric
from scenarios.family import sumo_log_measures

IDENTITY: tuple[str, ...] = (
    "run_id", "speed_mph", "strategy", "latency_s", "latency_distribution", "loss_probability", "seed",
)  # fmt: skip
"""The leading columns, from the configuration alone (the paper's have no `scenario` column: its
summaries predate the families)."""

MEASURES: tuple[Metric, ...] = (
    Metric(
        "detected_time_s",
        "s",
        "mean",
        "first step with information that gives a valid TTC (the paper's detected time)",
    ),
    Metric("first_ttc_s", "s", "mean", "that TTC (the paper's TTC)"),
    Metric("detected_source", "-", "none", "where that information came from: sensor or v2v (none: never)"),
    Metric("first_info_time_s", "s", "mean", "first step with any information (it may give no valid TTC)"),
    Metric("sensor_detected_time_s", "s", "mean", "the AV's own first detection"),
    Metric("v2v_first_arrival_s", "s", "mean", "first V2V message delivered to the AV"),
    Metric(
        "strike_time_s", "s", "none", "when an unbraked AV's front bumper reaches the crossing's centreline"
    ),
    Metric("ped_walk_time_s", "s", "none", "when the pedestrian starts to walk (the timing rule)"),
    Metric(
        "collision",
        "1",
        "mean",
        "our footprint contact that began with the AV moving (the collision of record)",
    ),
    Metric("collision_time_s", "s", "mean", "its first step"),
    Metric("impact_speed_mps", "m/s", "mean", "the AV's speed then"),
    Metric("standstill_contact", "1", "mean", "a first contact with the AV at rest"),
    Metric("sumo_collision", "1", "mean", "SUMO's own report of AV-pedestrian contact (a cross-check)"),
    Metric("sumo_collision_time_s", "s", "none", "its first step"),
    Metric("sumo_disagrees", "1", "count", "one of the two found a contact and the other did not"),
    Metric("min_ttc_s", "s", "mean", "smallest TTC of the run (10000: no valid TTC)"),
    Metric(
        "min_distance_m",
        "m",
        "mean",
        "smallest distance from the AV's sphere centre to the pedestrian's centre",
    ),
    Metric("min_gap_m", "m", "mean", "smallest footprint clearance (0: contact)"),
    Metric("max_decel_mps2", "m/s^2", "mean", "largest deceleration"),
    Metric(
        "max_pressure_bar", "bar", "mean", "eq. 18's largest command (the post-contact rule's P_max is none)"
    ),
    Metric("max_applied_pressure_bar", "bar", "mean", "largest pressure after the brake model"),
    Metric("final_speed_mps", "m/s", "mean", "the AV's speed at the end"),
    Metric(
        "stop_gap_m",
        "m",
        "mean",
        "stopped without contact: front bumper to the near edge of the pedestrian's path",
    ),
    Metric("messages_sent", "1", "count", "V2V messages offered to the channel"),
    Metric("messages_delivered", "1", "count", "delivered"),
    Metric("messages_lost", "1", "count", "lost"),
    Metric("messages_too_old", "1", "count", "delivered older than v2v.max_age_s (never used)"),
    *sumo_log_measures(),
    Metric("steps", "1", "none", "simulation steps"),
    Metric("end_time_s", "s", "none", "simulated time at the end"),
)
"""What summarise returns after the identity, in its order."""

MEASURE_SET = MeasureSet(IDENTITY, MEASURES)
"""The paper row: identity, summarise's measures, then measures added from outside
(register_measure, each computed from the run's per-step series)."""

register_measure = MEASURE_SET.register
