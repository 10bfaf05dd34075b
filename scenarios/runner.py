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
from scenarios.config import RunConfig
from scenarios.paper import AV_ID, PED_ID, TRANSMITTER_ID, paper_routes_xml, paper_timeline
from scenarios.sumo_adapter import Backend, GuiOptions, SumoOptions, SumoSession, heading_of
from sumo_net import build_network, read_geometry
from v2v_controller.collision import footprint_clearance_m
from v2v_controller.cosim import ControllerSetup, CoSimulation, StepOutcome
from v2v_controller.strategy import get_strategy
from v2v_controller.world import WorldSnapshot

# After the pedestrian has crossed and the AV has stopped or passed, run this much longer (s).
_END_MARGIN_S = 0.5


@dataclass(frozen=True)
class RunResult:
    """A finished run: its id, configuration, per-step series and summary row. `loop_wall_s` is the
    wall time of the stepping loop alone (for benchmarks; never part of the results).
    """

    run_id: str
    config: RunConfig
    series: pd.DataFrame
    summary: dict[str, Any]
    loop_wall_s: float = math.nan


class StepObserver(Protocol):
    """Called after every step's decisions (e.g. to draw them in sumo-gui); must not change them."""

    def __call__(
        self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome, cosim: CoSimulation
    ) -> None: ...


def run_paper_scene(
    config: RunConfig,
    cache_dir: Path | None = None,
    *,
    backend: Backend = "libsumo",
    gui: GuiOptions | None = None,
    observer: StepObserver | None = None,
) -> RunResult:
    """Run the paper's case study once, on either backend (same results). Raises ConfigError for a
    scene that does not fit (or --gui without a display), SumoError if SUMO fails.
    """
    net_path = build_network(config.road, cache_dir)
    geometry = read_geometry(net_path)
    timeline = paper_timeline(config, geometry)
    strategy = get_strategy(config.run.strategy, "run.strategy")
    step_s = config.run.step_length_s
    rng = np.random.default_rng(config.run.seed)
    cosim = CoSimulation(
        ControllerSetup(
            av_ids=(AV_ID,),
            sensor_ids=(AV_ID, TRANSMITTER_ID),
            transmitter_ids=(TRANSMITTER_ID,),
            cruise_speeds_mps={AV_ID: timeline.av_speed_mps},
        ),
        strategy,
        config.sensor,
        config.v2v,
        config.braking,
        config.ttc,
        step_s,
        rng,
    )
    columns: dict[str, list[Any]] = {name: [] for name in SERIES_COLUMNS}
    ped_added = False
    sumo_contact_time: float | None = None
    sumo_contact_speed = math.nan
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
            outcome = cosim.step(snapshot)
            if observer is not None:
                observer(sim, snapshot, outcome, cosim)
            decision = outcome.decisions[AV_ID]
            ped = snapshot.pedestrians[0] if snapshot.pedestrians else None
            contacts = [c for c in sim.contacts() if {c.collider, c.victim} == {AV_ID, PED_ID}]
            if contacts and sumo_contact_time is None:
                sumo_contact_time, sumo_contact_speed = time_s, av.speed_mps
            av_share = cosim.sensors[AV_ID].last_shares.get(PED_ID, 0.0)
            tx_share = cosim.sensors[TRANSMITTER_ID].last_shares.get(PED_ID, 0.0)
            centre = av.centre
            row = {
                "t_s": time_s,
                "av_x_m": av.x_m,
                "av_y_m": av.y_m,
                "av_speed_mps": av.speed_mps,
                "av_accel_mps2": av.accel_mps2,
                "cmd_accel_mps2": decision.cmd_accel_mps2,
                "ttc_s": decision.ttc_s,
                "brake_decision": decision.brake_decision,
                "pressure_bar": decision.pressure_bar,
                "applied_pressure_bar": decision.applied_pressure_bar,
                "info_source": decision.info_source,
                "info_age_s": decision.info_age_s,
                "info_ped_x_m": decision.info_x_m,
                "info_ped_y_m": decision.info_y_m,
                "av_visible_share": av_share,
                "av_sensor_detects": bool(outcome.detections.get(AV_ID)),
                "tx_visible_share": tx_share,
                "tx_sensor_detects": bool(outcome.detections.get(TRANSMITTER_ID)),
                "v2v_messages": len(outcome.delivered.get(AV_ID, ())),
                "tx_x_m": tx.x_m if tx else math.nan,
                "tx_y_m": tx.y_m if tx else math.nan,
                "tx_speed_mps": tx.speed_mps if tx else math.nan,
                "ped_present": ped is not None,
                "ped_x_m": ped.x_m if ped else math.nan,
                "ped_y_m": ped.y_m if ped else math.nan,
                "ped_vx_mps": ped.vx_mps if ped else math.nan,
                "ped_vy_mps": ped.vy_mps if ped else math.nan,
                "distance_m": math.hypot(ped.x_m - centre[0], ped.y_m - centre[1]) if ped else math.nan,
                "gap_m": footprint_clearance_m(av, ped) if ped else math.nan,
                "sumo_contact": bool(contacts),
            }
            for name in SERIES_COLUMNS:
                columns[name].append(row[name])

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
    series = pd.DataFrame(columns)
    summary = summarise(
        series,
        run_id=config.run_id(),
        config=config,
        timeline=timeline,
        sumo_contact_time_s=sumo_contact_time,
        sumo_contact_speed_mps=sumo_contact_speed,
        channel_stats=cosim.channel.stats,
    )
    return RunResult(
        run_id=config.run_id(), config=config, series=series, summary=summary, loop_wall_s=loop_wall_s
    )


SERIES_COLUMNS: tuple[str, ...] = (
    "t_s", "av_x_m", "av_y_m", "av_speed_mps", "av_accel_mps2", "cmd_accel_mps2", "ttc_s",
    "brake_decision", "pressure_bar", "applied_pressure_bar", "info_source", "info_age_s",
    "info_ped_x_m", "info_ped_y_m", "av_visible_share", "av_sensor_detects", "tx_visible_share",
    "tx_sensor_detects", "v2v_messages", "tx_x_m", "tx_y_m", "tx_speed_mps", "ped_present", "ped_x_m",
    "ped_y_m", "ped_vx_mps", "ped_vy_mps", "distance_m", "gap_m", "sumo_contact",
)  # fmt: skip
