"""The density scene (the run's seeded plan) as plain SUMO inputs (scenarios.sumo.export has what every
family's export shares)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analysis.io import check_out_dir
from scenarios.density.plan import SIDEWALK_INSET_M, density_of, density_routes_xml, plan_density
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
from v2v_controller.units import PED_LENGTH_M, PED_WIDTH_M


def export_density(config: RunConfig, out_dir: Path, cache_dir: Path | None = None) -> list[Path]:
    """Write the density scene of `config` (the run's seeded plan) into `out_dir` as plain SUMO
    inputs (see the module). ConfigError for an `out_dir` that cannot hold them or a bad plan."""
    check_out_dir(out_dir)
    check_speeds(config)
    net_path = build_network(config.road, cache_dir)
    geometry = read_geometry(net_path)
    density = density_of(config)
    # The plan is the run's first draw from its Generator, made as the run makes it: same seed, same scene.
    rng = np.random.default_rng(config.run.seed)
    plan = plan_density(density, geometry, config.scene.av_speed_mps, config.scene.ped_speed_mps, rng)
    walks = [
        # The run's pedestrian starts SIDEWALK_INSET_M behind the kerb at start_s.
        Walk(p.ped_id, "walker_child" if p.child else "walker_adult", geometry.crossings[p.crossing_index],
              p.direction, p.speed_mps, p.start_s + SIDEWALK_INSET_M / p.speed_mps)
        for p in plan.pedestrians
    ]  # fmt: skip
    types = "".join(
        f'  <vType id="walker_{name}" vClass="pedestrian" length="{PED_LENGTH_M}" width="{PED_WIDTH_M}"'
        f' height="{height}" speedDev="0"/>\n'
        for name, height in (("adult", density.adult_height_m), ("child", density.child_height_m))
    )
    notes = [] if density.lane_changes else [HOLD_NOTE.format(who="Vehicles", them="every one")]
    if plan.parked:
        notes.append("The parked cars exist only in the controller's world: they are not SUMO vehicles.")
    files = {
        ROUTES_FILE: header(config, [CONTROL_NOTE, *notes]) + density_routes_xml(plan, geometry),
        PERSONS_FILE: persons_xml(config, net_path, geometry, walks, types, []),
    }
    continuous = density.lane_change_duration_s if density.lane_changes else 0.0
    options = SumoOptions(config.run.step_length_s, config.run.seed, lane_change_duration_s=continuous)
    return write_scene(config, out_dir, net_path, files, options, density.duration_s, notes)
