"""One co-simulation run of the paper's case study: SUMO steps, the controller decides.

Each 0.02 s step: SUMO advances; the adapter reads a snapshot; the controller side senses, sends,
receives and decides; the AV's speed for the next step and the pedestrian's next position go back
to SUMO. The result is data: a per-step table and a summary row.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from analysis.summary import summarise
from scenarios.config import RunConfig, check_speeds
from scenarios.paper.timeline import AV_ID, PED_ID, TRANSMITTER_ID, paper_routes_xml, paper_timeline
from scenarios.sumo_adapter import Backend, GuiOptions, SumoOptions, SumoSession, heading_of
from scenarios.trajectories import TrajectoryRecorder
from sumo_net import build_network, read_geometry
from v2v_controller.collision import footprint_clearance_many_m
from v2v_controller.cosim import ControllerSetup, CoSimulation, StepOutcome
from v2v_controller.strategy import get_strategy
from v2v_controller.world import WorldSnapshot

# After the pedestrian has crossed and the AV has stopped or passed, run this much longer (s).
_END_MARGIN_S = 0.5


@dataclass(frozen=True)
class RunResult:
    """A finished run: its id, configuration, per-step series and summary row, and its trajectories
    if they were recorded (scenarios.trajectories). `loop_wall_s` is the wall time of the stepping
    loop alone (for benchmarks; never part of the results).
    """

    run_id: str
    config: RunConfig
    series: pd.DataFrame
    summary: dict[str, Any]
    loop_wall_s: float = math.nan
    trajectories: pd.DataFrame | None = None


class StepObserver(Protocol):
    """Called after every step's decisions (e.g. to draw them in sumo-gui); must not change them."""

    def __call__(
        self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome, cosim: CoSimulation
    ) -> None: ...


def controller_side(config: RunConfig, setup: ControllerSetup, rng: np.random.Generator) -> CoSimulation:
    """The co-simulation's controller side for `setup`, with the run's strategy, sensor, V2V link,
    braking, TTC settings and step, drawing from the run's `rng`.
    """
    return CoSimulation(
        setup,
        get_strategy(config.run.strategy, "run.strategy"),
        config.sensor,
        config.v2v,
        config.braking,
        config.ttc,
        config.run.step_length_s,
        rng,
    )


def run_paper_scene(
    config: RunConfig,
    cache_dir: Path | None = None,
    *,
    backend: Backend = "libsumo",
    gui: GuiOptions | None = None,
    observer: StepObserver | None = None,
    trajectories: bool = False,
) -> RunResult:
    """Run the paper's case study once, on either backend (same results), recording every body's
    trajectory if asked. Raises ConfigError for a scene that does not fit (or --gui without a
    display), SumoError if SUMO fails.
    """
    check_speeds(config)
    net_path = build_network(config.road, cache_dir)
    geometry = read_geometry(net_path)
    timeline = paper_timeline(config, geometry)
    step_s = config.run.step_length_s
    rng = np.random.default_rng(config.run.seed)
    cosim = controller_side(
        config,
        ControllerSetup(
            av_ids=(AV_ID,),
            sensor_ids=(AV_ID, TRANSMITTER_ID),
            transmitter_ids=(TRANSMITTER_ID,),
            cruise_speeds_mps={AV_ID: timeline.av_speed_mps},
        ),
        rng,
    )
    rows: list[tuple[Any, ...]] = []
    recorder = TrajectoryRecorder({AV_ID: "av", TRANSMITTER_ID: "transmitter"}) if trajectories else None
    av_size_m = (config.scene.av_length_m, config.scene.av_width_m)
    ped_added = False
    stop_time = timeline.strike_time_s + config.run.max_duration_s
    scene = config.scene
    session = SumoSession(
        net_path,
        paper_routes_xml(config, geometry, timeline),
        SumoOptions(step_s, config.run.seed),
        backend=backend,
        gui=gui,
    )
    with session as sim:
        loop_started = time.perf_counter()
        first = True
        while True:
            time_s = sim.step()
            if first:
                missing = {AV_ID, TRANSMITTER_ID} - set(sim.vehicle_ids())
                if missing:
                    raise RuntimeError(f"SUMO did not insert {sorted(missing)} at t = {time_s:g} s")
                sim.take_control(AV_ID)
                sim.hold_lane(TRANSMITTER_ID)
                first = False
            snapshot = sim.snapshot()
            av = snapshot.vehicle(AV_ID)
            if av is None:
                break  # the AV has left the network
            tx = snapshot.vehicle(TRANSMITTER_ID)
            av_size_m = (av.length_m, av.width_m)  # as SUMO has it (the route file rounds)
            outcome = cosim.step(snapshot)
            if observer is not None:
                observer(sim, snapshot, outcome, cosim)
            decision = outcome.decisions[AV_ID]
            ped = snapshot.pedestrians[0] if snapshot.pedestrians else None
            if recorder is not None:
                walking = timeline.ped_state(time_s)
                speeds = {PED_ID: math.hypot(walking[2], walking[3])} if walking is not None else None
                recorder.record(time_s, snapshot.vehicles, snapshot.pedestrians, speeds)
            # SUMO's own contact report: kept beside ours (outcome.touching) as a cross-check.
            contacts = [c for c in sim.contacts() if {c.collider, c.victim} == {AV_ID, PED_ID}] if ped else []
            av_shares = cosim.suite.shares(AV_ID)
            tx_shares = cosim.suite.shares(TRANSMITTER_ID)
            detections = outcome.detections
            nan = math.nan
            rows.append(
                (
                    time_s, av.x_m, av.y_m, av.heading_deg, av.speed_mps, av.accel_mps2,
                    decision.cmd_accel_mps2, decision.ttc_s, decision.brake_decision, decision.pressure_bar,
                    decision.applied_pressure_bar, decision.info_source, decision.info_age_s,
                    decision.info_x_m, decision.info_y_m, av_shares.get(PED_ID, 0.0),
                    bool(detections.get(AV_ID)), tx_shares.get(PED_ID, 0.0),
                    bool(detections.get(TRANSMITTER_ID)), len(outcome.delivered.get(AV_ID, ())),
                    tx.x_m if tx else nan, tx.y_m if tx else nan, tx.speed_mps if tx else nan,
                    ped is not None, ped.x_m if ped else nan, ped.y_m if ped else nan,
                    ped.vx_mps if ped else nan, ped.vy_mps if ped else nan,
                    ped.heading_deg if ped else nan, bool(contacts), (AV_ID, PED_ID) in outcome.touching,
                    decision.post_contact,
                )
            )  # fmt: skip

            # Commands for the next step.
            sim.set_speed(AV_ID, decision.cmd_speed_mps)
            next_time = time_s + step_s
            state = timeline.ped_state(next_time)
            if state is not None:
                if not ped_added:
                    sim.add_pedestrian(
                        PED_ID, geometry.pedestrian_route, geometry.stop_line_x_m - geometry.road_start_x_m,
                        "ped_type", (scene.ped_length_m, scene.ped_width_m),
                    )  # fmt: skip
                    ped_added = True
                sim.place_pedestrian(
                    PED_ID, geometry.crossing_edge_id, state[0], state[1], heading_of(state[2], state[3])
                )

            crossed = time_s >= timeline.ped_done_time_s
            av_settled = (
                av.speed_mps <= 1e-6
                or av.x_m - av.length_m > geometry.crossing_x_m + geometry.crossing_width_m
            )
            if (
                crossed and av_settled and time_s >= timeline.ped_done_time_s + _END_MARGIN_S
            ) or time_s >= stop_time:
                break
        loop_wall_s = time.perf_counter() - loop_started
    series = _series(rows, av_size_m[0], av_size_m[1], (scene.ped_length_m, scene.ped_width_m))
    summary = summarise(
        series,
        config=config,
        timeline=timeline,
        channel_stats=cosim.channel.stats,
    )
    return RunResult(
        run_id=config.run_id(),
        config=config,
        series=series,
        summary=summary,
        loop_wall_s=loop_wall_s,
        trajectories=recorder.frame() if recorder is not None else None,
    )


# The order in which the loop records each step; distance_m and gap_m are computed afterwards.
_RECORDED: tuple[str, ...] = (
    "t_s", "av_x_m", "av_y_m", "av_heading_deg", "av_speed_mps", "av_accel_mps2", "cmd_accel_mps2",
    "ttc_s", "brake_decision", "pressure_bar", "applied_pressure_bar", "info_source", "info_age_s",
    "info_ped_x_m", "info_ped_y_m", "av_visible_share", "av_sensor_detects", "tx_visible_share",
    "tx_sensor_detects", "v2v_messages", "tx_x_m", "tx_y_m", "tx_speed_mps", "ped_present", "ped_x_m",
    "ped_y_m", "ped_vx_mps", "ped_vy_mps", "ped_heading_deg", "sumo_contact", "contact", "post_contact",
)  # fmt: skip


def _series(
    rows: list[tuple[Any, ...]], av_length_m: float, av_width_m: float, ped_size_m: tuple[float, float]
) -> pd.DataFrame:
    """The per-step table; the AV-pedestrian distance and footprint gap computed for all steps at once."""
    raw = pd.DataFrame.from_records(rows, columns=list(_RECORDED))
    heading = raw["av_heading_deg"].to_numpy(dtype=float)
    rad = np.radians(heading)
    centre_x = raw["av_x_m"].to_numpy(dtype=float) - np.sin(rad) * av_length_m / 2.0
    centre_y = raw["av_y_m"].to_numpy(dtype=float) - np.cos(rad) * av_length_m / 2.0
    ped_x = raw["ped_x_m"].to_numpy(dtype=float)
    ped_y = raw["ped_y_m"].to_numpy(dtype=float)
    raw["distance_m"] = np.hypot(ped_x - centre_x, ped_y - centre_y)
    raw["gap_m"] = footprint_clearance_many_m(
        (raw["av_x_m"].to_numpy(dtype=float), raw["av_y_m"].to_numpy(dtype=float)),
        heading,
        (av_length_m, av_width_m),
        (ped_x, ped_y),
        np.nan_to_num(raw["ped_heading_deg"].to_numpy(dtype=float)),
        ped_size_m,
    )
    return raw[list(SERIES_COLUMNS)]


SERIES_COLUMNS: tuple[str, ...] = (
    "t_s", "av_x_m", "av_y_m", "av_speed_mps", "av_accel_mps2", "cmd_accel_mps2", "ttc_s",
    "brake_decision", "pressure_bar", "applied_pressure_bar", "info_source", "info_age_s",
    "info_ped_x_m", "info_ped_y_m", "av_visible_share", "av_sensor_detects", "tx_visible_share",
    "tx_sensor_detects", "v2v_messages", "tx_x_m", "tx_y_m", "tx_speed_mps", "ped_present", "ped_x_m",
    "ped_y_m", "ped_vx_mps", "ped_vy_mps", "distance_m", "gap_m", "sumo_contact", "av_heading_deg",
    "ped_heading_deg", "contact", "post_contact",
)  # fmt: skip
