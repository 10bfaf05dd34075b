"""One co-simulation run of the paper's case study: SUMO steps, the controller decides.

Each 0.02 s step (scenarios.loop): SUMO advances; the adapter reads a snapshot; the controller side
senses, sends, receives and decides; the AV's speed for the next step and the pedestrian's next
position go back to SUMO. The result is data: a per-step table and a summary row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd

from scenarios.family import RunResult, StepObserver, controller_side
from scenarios.loop import AlwaysInControl, Combined, ControlHandover, run_loop
from scenarios.paper.summary import summarise
from scenarios.paper.timeline import (
    AV_ID,
    PED_ID,
    TRANSMITTER_ID,
    PaperTimeline,
    paper_routes_xml,
    paper_timeline,
)
from scenarios.run_config import RunConfig
from scenarios.sumo.adapter import Backend, GuiOptions, SumoOptions, SumoSession, heading_of
from scenarios.trajectories import TrajectoryRecorder
from sumo_net import build_network, read_geometry
from sumo_net.geometry import RoadGeometry
from v2v_controller.collision import footprint_clearance_many_m
from v2v_controller.cosim import ControllerSetup, CoSimulation, StepOutcome
from v2v_controller.world import VehicleState, WorldSnapshot
from v2v_controller.yielding import YieldingDriver

# After the pedestrian has crossed and the AV has stopped or passed, run this much longer (s).
_END_MARGIN_S = 0.5


class PaperStep(NamedTuple):
    """One step of the paper scene as the loop records it (distance_m and gap_m are computed for
    all steps at once afterwards)."""

    t_s: float
    av_x_m: float
    av_y_m: float
    av_heading_deg: float
    av_speed_mps: float
    av_accel_mps2: float
    cmd_accel_mps2: float
    ttc_s: float
    brake_decision: bool
    pressure_bar: float
    applied_pressure_bar: float
    info_source: str
    info_age_s: float
    info_ped_x_m: float
    info_ped_y_m: float
    av_visible_share: float
    av_sensor_detects: bool
    tx_visible_share: float
    tx_sensor_detects: bool
    v2v_messages: int
    tx_x_m: float
    tx_y_m: float
    tx_speed_mps: float
    ped_present: bool
    ped_x_m: float
    ped_y_m: float
    ped_vx_mps: float
    ped_vy_mps: float
    ped_heading_deg: float
    sumo_contact: bool
    contact: bool
    post_contact: bool


@dataclass
class TransmitterYields:
    """The walking scene's transmitter: driven by the project from the first step, at its speed
    until its yielding model (v2v_controller.yielding, from its own sensor's detections) brakes it
    to rest before the pedestrian's path."""

    driver: YieldingDriver
    step_s: float

    def start(self, sim: SumoSession, time_s: float) -> None:
        sim.take_control(self.driver.vehicle_id)

    def apply(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        vehicle = snapshot.vehicle(self.driver.vehicle_id)
        if vehicle is None:
            return
        detections = outcome.detections.get(self.driver.vehicle_id)
        speed = self.driver.speed_mps(vehicle, detections, snapshot.time_s, self.step_s)
        sim.set_speed(self.driver.vehicle_id, vehicle.speed_mps if speed is None else speed)


class _PaperSteps:
    """The paper scene's hooks of the run loop (scenarios.loop): it reads the world, records each
    step, places the pedestrian for the next one and ends the run once the pedestrian has crossed
    and the AV has stopped or passed (or at the time limit)."""

    def __init__(
        self,
        config: RunConfig,
        geometry: RoadGeometry,
        timeline: PaperTimeline,
        cosim: CoSimulation,
        recorder: TrajectoryRecorder | None,
    ) -> None:
        self.config = config
        self.geometry = geometry
        self.timeline = timeline
        self.cosim = cosim
        self.recorder = recorder
        self.rows: list[PaperStep] = []
        self.av_size_m = (config.scene.av_length_m, config.scene.av_width_m)
        self.ped_added = False
        self.stop_time_s = timeline.strike_time_s + config.run.max_duration_s
        self._av: VehicleState | None = None

    def before_step(self, sim: SumoSession, next_time_s: float) -> None:
        pass

    def after_step(self, sim: SumoSession, time_s: float) -> None:
        pass

    def snapshot(self, sim: SumoSession, time_s: float) -> WorldSnapshot | None:
        snapshot = sim.snapshot()
        self._av = snapshot.vehicle(AV_ID)
        return snapshot if self._av is not None else None  # None: the AV has left the network

    def record(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        av = self._av
        assert av is not None
        time_s = snapshot.time_s
        tx = snapshot.vehicle(TRANSMITTER_ID)
        self.av_size_m = (av.length_m, av.width_m)  # as SUMO has it (the route file rounds)
        decision = outcome.decisions[AV_ID]
        ped = snapshot.pedestrians[0] if snapshot.pedestrians else None
        if self.recorder is not None:
            walking = self.timeline.ped_state(time_s)
            speeds = {PED_ID: math.hypot(walking[2], walking[3])} if walking is not None else None
            self.recorder.record(time_s, snapshot.vehicles, snapshot.pedestrians, speeds)
        # SUMO's own contact report: kept beside ours (outcome.touching) as a cross-check.
        contacts = [c for c in sim.contacts() if {c.collider, c.victim} == {AV_ID, PED_ID}] if ped else []
        av_shares = self.cosim.suite.shares(AV_ID)
        tx_shares = self.cosim.suite.shares(TRANSMITTER_ID)
        detections = outcome.detections
        nan = math.nan
        self.rows.append(
            PaperStep(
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
        self._place_pedestrian(sim, time_s + self.config.run.step_length_s)

    def _place_pedestrian(self, sim: SumoSession, next_time_s: float) -> None:
        """The pedestrian where the timing rule has it at the next step (added when it appears)."""
        state = self.timeline.ped_state(next_time_s)
        if state is None:
            return
        geometry, scene = self.geometry, self.config.scene
        if not self.ped_added:
            sim.add_pedestrian(
                PED_ID, geometry.pedestrian_route, geometry.stop_line_x_m - geometry.road_start_x_m,
                "ped_type", (scene.ped_length_m, scene.ped_width_m),
            )  # fmt: skip
            self.ped_added = True
        sim.place_pedestrian(
            PED_ID, geometry.crossing_edge_id, state[0], state[1], heading_of(state[2], state[3])
        )

    def done(self, time_s: float) -> bool:
        av, geometry, timeline = self._av, self.geometry, self.timeline
        assert av is not None
        crossed = time_s >= timeline.ped_done_time_s
        av_settled = (
            av.speed_mps <= 1e-6 or av.x_m - av.length_m > geometry.crossing_x_m + geometry.crossing_width_m
        )
        return (
            crossed and av_settled and time_s >= timeline.ped_done_time_s + _END_MARGIN_S
        ) or time_s >= self.stop_time_s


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
    recorder = TrajectoryRecorder({AV_ID: "av", TRANSMITTER_ID: "transmitter"}) if trajectories else None
    hooks = _PaperSteps(config, geometry, timeline, cosim, recorder)
    handover: ControlHandover = AlwaysInControl(
        (AV_ID,), lane_held_ids=(TRANSMITTER_ID,), require=(AV_ID, TRANSMITTER_ID)
    )
    if timeline.variant == "walking":
        scene = config.scene
        yielding = YieldingDriver(
            TRANSMITTER_ID, timeline.transmitter_stop_x_m, timeline.transmitter_lane_far_y_m,
            scene.yield_decel_mps2, max(scene.transmitter_decel_mps2, scene.yield_decel_mps2),
        )  # fmt: skip
        handover = Combined((handover, TransmitterYields(yielding, step_s)))
    session = SumoSession(
        net_path,
        paper_routes_xml(config, geometry, timeline),
        SumoOptions(step_s, config.run.seed),
        backend=backend,
        gui=gui,
    )
    with session as sim:
        ended = run_loop(
            sim, cosim, hooks, handover, step_s=step_s, observers=(observer,) if observer is not None else ()
        )
    scene = config.scene
    length_m, width_m = hooks.av_size_m
    series = _series(hooks.rows, length_m, width_m, (scene.ped_length_m, scene.ped_width_m))
    summary = summarise(
        series,
        config=config,
        timeline=timeline,
        channel_stats=cosim.channel.stats,
        sumo_counts=sim.log.counts(),
    )
    return RunResult(
        run_id=config.run_id(),
        config=config,
        series=series,
        summary=summary,
        loop_wall_s=ended.wall_s,
        trajectories=recorder.frame() if recorder is not None else None,
        sumo_log=sim.log.text,
    )


def _series(
    rows: list[PaperStep], av_length_m: float, av_width_m: float, ped_size_m: tuple[float, float]
) -> pd.DataFrame:
    """The per-step table; the AV-pedestrian distance and footprint gap computed for all steps at once."""
    raw = pd.DataFrame.from_records(rows, columns=list(PaperStep._fields))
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
