"""The density family's measures, declared once (analysis.metrics.Metric): the summary row's
columns, the aggregated table and the measures table of docs/traffic-experiments.md follow from
this tuple. scenarios.density.metrics.DensityMetrics.row() computes the built-in ones (a test
holds its keys equal to these names); a measure added later can carry its own `compute`.

Definitions: scenarios.density.metrics (module docstring) and docs/traffic-experiments.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from analysis.metrics import MeasureSet, Metric
from scenarios.density.plan import density_of
from scenarios.family import identity, sumo_log_measures

if TYPE_CHECKING:  # pragma: no cover - types only
    from scenarios.run_config import RunConfig

IDENTITY: tuple[str, ...] = (
    "run_id", "scenario", "speed_mph", "strategy", "latency_s", "latency_distribution",
    "loss_probability", "seed", "flow_veh_per_h_per_lane", "equipped_share", "av_share",
    "ped_rate_per_h", "parked_per_side", "height_aware", "v2v_model",
)  # fmt: skip
"""The leading columns, from the configuration alone (scenarios.density.family)."""

PLANNED: tuple[Metric, ...] = (
    Metric("vehicles_planned", "1", "none", "vehicles the plan inserts"),
    Metric("avs_planned", "1", "none", "AVs among them"),
    Metric("equipped_planned", "1", "none", "V2V-equipped vehicles among them (AVs included)"),
)

MEASURES: tuple[Metric, ...] = (
    Metric("avs_seen", "1", "none", "AVs that entered the road during the run"),
    Metric("max_vehicles", "1", "none", "most vehicles on the road at once"),
    Metric("pedestrians", "1", "none", "pedestrians that crossed"),
    Metric("encounters", "1", "count", "AV-pedestrian pairs whose true sphere TTC fell to 10 s or below"),
    Metric("conflicts", "1", "none", "encounters with a smallest true TTC at or under 1.5 s"),
    Metric("collisions", "1", "count", "AV-pedestrian footprint contacts begun with the AV moving"),
    Metric("collision_rate", "1", "rate", "collisions per encounter", "collisions", "encounters"),
    Metric("conflict_rate", "1", "rate", "conflicts per encounter", "conflicts", "encounters"),
    Metric("standstill_contacts", "1", "count", "AV-pedestrian contacts begun with the AV at rest"),
    Metric(
        "impact_speed_mean_mps", "m/s", "mean", "mean AV speed at first contact over the run's collisions"
    ),
    Metric("impact_speed_max_mps", "m/s", "mean", "largest AV speed at first contact"),
    Metric("min_ttc_s", "s", "mean", "smallest true sphere TTC over the encounters"),
    Metric("min_gap_m", "m", "none", "smallest footprint clearance over the encounters"),
    Metric(
        "lead_time_mean_s",
        "s",
        "mean",
        "mean over encounters of first own detection minus first V2V message (> 0: V2V earlier)",
        signed=True,
    ),
    Metric("v2v_first_share", "1", "none", "share of encounters where V2V informed the AV first"),
    Metric("v2v_first_encounters", "1", "none", "encounters where V2V informed the AV first"),
    Metric(
        "v2v_first_rate",
        "1",
        "rate",
        "pooled share of encounters where V2V was first",
        "v2v_first_encounters",
        "encounters",
        column=False,
    ),
    Metric("braking_avs", "1", "none", "AVs that braked"),
    Metric("peak_decel_max_mps2", "m/s^2", "mean", "largest peak deceleration over the braking AVs"),
    Metric("peak_decel_mean_mps2", "m/s^2", "mean", "mean peak deceleration over the braking AVs"),
    Metric("peak_jerk_max_mps3", "m/s^3", "mean", "largest peak jerk over the braking AVs"),
    Metric("hard_braking_mean_s", "s", "mean", "mean time above 4 m/s^2 over the braking AVs"),
    Metric("brake_episodes", "1", "none", "braking episodes (first brake decision to 5 s after hand-back)"),
    Metric("followed_episodes", "1", "none", "episodes with a follower"),
    Metric("follower_min_gap_m", "m", "mean", "followers' smallest gap"),
    Metric("follower_min_ttc_s", "s", "mean", "followers' smallest car-following TTC"),
    Metric("follower_max_drac_mps2", "m/s^2", "mean", "followers' largest DRAC (episodes without contact)"),
    Metric("follower_contacts", "1", "count", "episodes whose follower touched the AV"),
    Metric("rear_end_conflicts", "1", "none", "followed episodes with TTC <= 1.5 s or DRAC > 3.35 m/s^2"),
    Metric(
        "rear_end_conflict_rate",
        "1",
        "rate",
        "rear-end conflicts per followed episode",
        "rear_end_conflicts",
        "followed_episodes",
    ),
    Metric("rear_end_collisions", "1", "count", "SUMO's vehicle-vehicle contacts, each pair once"),
    Metric("av_rear_end_collisions", "1", "none", "of which an AV was hit"),
    Metric("human_ped_contacts", "1", "count", "human-driven vehicles' contacts with pedestrians"),
    Metric("human_ped_collisions", "1", "count", "of which begun with the vehicle moving"),
    Metric("sumo_av_ped_contacts", "1", "none", "SUMO's own count of AV-pedestrian contacts"),
    Metric(
        "sumo_disagreements", "1", "count", "pairs in contact by one of our footprints and SUMO, not both"
    ),
    Metric("v2v_age_mean_s", "s", "mean", "mean age of the V2V information behind brake decisions"),
    Metric("vehicles_departed", "1", "none", "vehicles SUMO inserted"),
    Metric("depart_delay_mean_s", "s", "mean", "mean insertion delay"),
    Metric("depart_delay_max_s", "s", "none", "largest insertion delay"),
)
"""What DensityMetrics.row() returns, in its order."""

CHANNEL: tuple[Metric, ...] = (
    Metric("messages_sent", "1", "count", "messages offered to the channel, per receiver in range"),
    Metric("messages_delivered", "1", "count", "messages delivered"),
    Metric("messages_lost", "1", "count", "messages lost"),
    Metric("messages_out_of_range", "1", "none", "messages to receivers out of range"),
    Metric("messages_too_old", "1", "count", "delivered messages older than v2v.max_age_s"),
    # The radio layer (v2v.model = "its_g5"; empty under the abstract link): docs/channel.md.
    Metric("cbr_mean", "1", "mean", "channel busy ratio, mean over every V2X vehicle's 100 ms samples"),
    Metric("cbr_p95", "1", "mean", "95th percentile of those CBR samples"),
    Metric(
        "load_mean", "1", "mean", "offered load (channels) each packet's sender sensed, mean over packets"
    ),
    Metric(
        "packet_bytes_mean", "B", "mean", "packets' size (facilities, security, GeoNetworking, BTP), mean"
    ),
    Metric("pdr_50m", "1", "mean", "the link model's PDR at 50 m at each packet's load and size, mean"),
    Metric("pdr_100m", "1", "mean", "the same at 100 m"),
    Metric("pdr_200m", "1", "mean", "the same at 200 m"),
    Metric("latency_mean_ms", "ms", "mean", "packets' latency (DCC gate + MAC access + airtime), mean"),
    Metric("latency_p95_ms", "ms", "mean", "95th percentile of the packets' latency"),
    Metric("cam_packets", "1", "mean", "CAMs put on air"),
    Metric("cpm_packets", "1", "mean", "CPMs put on air"),
    Metric("cpm_objects_mean", "1", "mean", "perceived objects per CPM"),
    Metric(
        "dcc_dropped",
        "1",
        "mean",
        "packets that never went on air: replaced at the DCC gate, or held there when their vehicle left",
    ),
    Metric("dcc_interval_mean_s", "s", "mean", "DCC's shortest interval (T_off), mean over vehicle samples"),
    *sumo_log_measures(),
    Metric("steps", "1", "none", "simulation steps"),
    Metric("end_time_s", "s", "none", "simulated time at the end"),
)

MEASURE_SET = MeasureSet(IDENTITY, (*PLANNED, *MEASURES, *CHANNEL))
"""The density row: identity, the plan's counts, DensityMetrics.row()'s measures, the channel's
counts and the steps, then measures added from outside (register_measure)."""

EXTRA = MEASURE_SET.extra
declared = MEASURE_SET.declared
all_columns = MEASURE_SET.columns
register_measure = MEASURE_SET.register


def density_identity(config: RunConfig) -> dict[str, Any]:
    """The row's leading columns (measures.IDENTITY): the run's identity and its traffic keys."""
    density = density_of(config)
    return identity(
        config,
        flow_veh_per_h_per_lane=density.flow_veh_per_h_per_lane,
        equipped_share=density.equipped_share,
        av_share=density.av_share,
        ped_rate_per_h=density.ped_rate_per_h,
        parked_per_side=density.parked_per_side,
        height_aware=config.sensor.mount_height_m is not None,
        v2v_model=config.v2v.model,
    )
