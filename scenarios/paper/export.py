"""The paper scene as plain SUMO inputs (scenarios.sumo.export has what every family's export shares)."""

from __future__ import annotations

from pathlib import Path

from analysis.io import check_out_dir
from scenarios.paper.timeline import PED_ID, paper_routes_xml, paper_timeline
from scenarios.run_config import RunConfig, check_speeds
from scenarios.sumo.adapter import SumoOptions
from scenarios.sumo.export import (
    CONTROL_NOTE,
    HOLD_NOTE,
    PERSONS_FILE,
    ROUTES_FILE,
    Walk,
    header,
    persons_xml,
    write_scene,
)
from sumo_net import build_network, read_geometry


def export_paper(config: RunConfig, out_dir: Path, cache_dir: Path | None = None) -> list[Path]:
    """Write the paper scene of `config` into `out_dir` as plain SUMO inputs (see the module).
    ConfigError for an `out_dir` that cannot hold them or a scene that does not fit."""
    check_out_dir(out_dir)
    check_speeds(config)
    net_path = build_network(config.road, cache_dir)
    geometry = read_geometry(net_path)
    tl = paper_timeline(config, geometry)
    scene, limit, v_av = config.scene, config.road.speed_limit_mps, tl.av_speed_mps
    crossing = next(c for c in geometry.crossings if c.edge_id == geometry.crossing_edge_id)
    # The run's pedestrian walks north from where it waits in the outside lane, from ped_walk_time_s.
    kerb_s = tl.ped_walk_time_s - (tl.ped_wait_y_m - crossing.south_y_m) / tl.ped_speed_mps
    walk = Walk(PED_ID, "walker", crossing, +1, tl.ped_speed_mps, kerb_s)
    types = (f'  <vType id="walker" vClass="pedestrian" length="{scene.ped_length_m:.4f}"'
             f' width="{scene.ped_width_m:.4f}" speedDev="0"/>\n')  # fmt: skip
    notes = [HOLD_NOTE.format(who="The transmitter", them="it")]
    if limit > v_av + 1e-9:  # the AV's vType allows the road's limit: the run sets its speed
        notes.append(f"SUMO speeds the AV up from its cruise speed, {v_av:.2f} m/s, to the road's limit,\n"
                     f"{limit:.2f} m/s, so it reaches the crossing earlier than in the run.")  # fmt: skip
    ped_note = (
        f"In the run the pedestrian stands in the outside lane from t = {tl.ped_appear_time_s:.2f} s\n"
        f"(which is what stops the transmitter), walks on from {tl.ped_walk_time_s:.2f} s and is at\n"
        f"the strike point at {tl.strike_time_s:.2f} s; here it steps onto the crossing at {kerb_s:.2f} s\n"
        "and is on the road only while it walks."
    )
    files = {
        ROUTES_FILE: header(config, [CONTROL_NOTE, *notes]) + paper_routes_xml(config, geometry, tl),
        PERSONS_FILE: persons_xml(config, net_path, geometry, [walk], types, [ped_note]),
    }
    # The run's own limit on its length (SUMO steps on, on an empty road, once everyone has left).
    end_s = tl.strike_time_s + config.run.max_duration_s
    options = SumoOptions(config.run.step_length_s, config.run.seed)
    return write_scene(config, out_dir, net_path, files, options, end_s, notes)
