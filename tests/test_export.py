"""The SUMO export: its files run in SUMO's own binary, with nothing of this package, and hold the
run's network, vehicles and pedestrians."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import sumo

from scenarios.config import RunConfig, apply_overrides
from scenarios.density.export import export_density
from scenarios.density.plan import density_routes_xml, plan_density
from scenarios.families import FAMILIES
from scenarios.paper.export import export_paper
from scenarios.paper.timeline import AV_ID, PED_ID, TRANSMITTER_ID, paper_routes_xml, paper_timeline
from sumo_net import build_network, read_geometry
from v2v_controller.validation import ConfigError

pytestmark = pytest.mark.sumo

# The C++ binary of the eclipse-sumo wheel, not the venv's Python wrapper script.
SUMO_BINARY = Path(sumo.SUMO_HOME) / "bin" / "sumo"
NAMES = ["scene.net.xml", "scene.rou.xml", "scene.ped.rou.xml", "scene.sumocfg"]


def _plain_sumo(exported: Path, tmp_path: Path) -> tuple[ET.Element, ET.Element, ET.Element]:
    """Run the exported .sumocfg, moved elsewhere (it names its inputs relatively), in SUMO's own
    binary with an empty environment; return its statistics, trip infos and FCD output."""
    folder = shutil.copytree(exported, tmp_path / "elsewhere")
    outputs = ["--statistic-output", "stats.xml", "--tripinfo-output", "trips.xml",
               "--tripinfo-output.write-unfinished", "--fcd-output", "fcd.xml"]  # fmt: skip
    result = subprocess.run(
        [str(SUMO_BINARY), "-c", "scene.sumocfg", "--no-step-log", *outputs],
        cwd=folder, env={}, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    return tuple(ET.parse(folder / name).getroot() for name in ("stats.xml", "trips.xml", "fcd.xml"))


def _check_files(config: RunConfig, paths: list[Path], routes_xml: str) -> None:
    assert [p.name for p in paths] == NAMES
    routes, persons, sumocfg = (p.read_text() for p in paths[1:])
    for text in (routes, persons, sumocfg):
        assert text.startswith("<!-- Exported by v2v-sim ")
        assert config.run_id() in text.split("-->")[0]
        assert 'jmIgnoreJunctionFoeProb="1"' in text.split("-->")[0]
        ET.fromstring(text)  # well-formed
    assert routes.endswith(routes_xml)  # the run's own route file, after the comment
    # Byte-equal to the network the run uses.
    assert paths[0].read_bytes() == build_network(config.road).read_bytes()
    cfg = ET.fromstring(sumocfg)
    assert cfg.find("time/step-length").get("value") == f"{config.run.step_length_s}"
    assert cfg.find("time/begin").get("value") == "0"
    assert cfg.find("random_number/seed").get("value") == str(config.run.seed)
    assert cfg.find("input/route-files").get("value") == "scene.rou.xml,scene.ped.rou.xml"


@pytest.mark.parametrize("speed_mph", [45.0, 60.0])
def test_paper_export_runs_in_plain_sumo(tmp_path: Path, speed_mph: float) -> None:
    config = apply_overrides(RunConfig(), {"scene": {"av_speed_mph": speed_mph}})
    paths = export_paper(config, tmp_path / "out")
    geometry = read_geometry(build_network(config.road))
    timeline = paper_timeline(config, geometry)
    _check_files(config, paths, paper_routes_xml(config, geometry, timeline))

    stats, trips, fcd = _plain_sumo(tmp_path / "out", tmp_path)
    assert {"loaded": "2", "inserted": "2"}.items() <= stats.find("vehicles").attrib.items()
    assert stats.find("persons").get("loaded") == "1"
    departed = {t.get("id"): float(t.get("depart", "-1")) for t in trips.iter("tripinfo")}
    assert departed == {AV_ID: 0.0, TRANSMITTER_ID: 0.0}
    (person,) = trips.iter("personinfo")
    assert person.get("id") == PED_ID and float(person.get("depart", "-1")) > 0.0
    assert float(person.get("duration", "-1")) > 0.0  # it arrived, across the crossing
    # While the run's pedestrian walks, SUMO's person is on the crossing where it is, or behind by
    # the time SUMO kept it waiting at the kerb for a car to pass (a crossing without priority).
    lag_m = float(person.get("waitingTime", "nan")) * timeline.ped_speed_mps
    errors = []
    for step in fcd.iter("timestep"):
        time_s = float(step.get("time", "nan"))
        if timeline.ped_walk_time_s <= time_s < timeline.ped_done_time_s - 1.0:
            (found,) = step.iter("person")
            assert found.get("edge") == geometry.crossing_edge_id
            planned_y = timeline.ped_state(time_s)[1]
            errors.append(planned_y - float(found.get("y", "nan")) - lag_m)
    assert len(errors) > 100 and max(map(abs, errors)) < 0.06


def test_density_export_runs_in_plain_sumo(tmp_path: Path) -> None:
    config = apply_overrides(
        RunConfig(),
        {
            "run": {"scenario": "density", "seed": 3},
            "scene": {"av_speed_mph": 30.0},
            "road": {"length_m": 1200.0, "crossing_x_m": 600.0},
            "density": {"duration_s": 20.0, "ped_rate_per_h": 3600.0, "ped_start_s": 1.0, "av_share": 0.3},
        },
    )
    paths = export_density(config, tmp_path / "out")
    geometry = read_geometry(build_network(config.road))
    density, scene = config.table("density"), config.scene
    rng = np.random.default_rng(config.run.seed)
    plan = plan_density(density, geometry, scene.av_speed_mps, scene.ped_speed_mps, rng)
    assert plan.av_ids and plan.pedestrians
    _check_files(config, paths, density_routes_xml(plan, geometry))
    # The same seed, the same files.
    again = export_density(config, tmp_path / "again")
    assert [p.read_bytes() for p in paths] == [p.read_bytes() for p in again]

    stats, trips, _ = _plain_sumo(tmp_path / "out", tmp_path)
    count = str(len(plan.vehicles))
    assert {"loaded": count, "inserted": count}.items() <= stats.find("vehicles").attrib.items()
    assert stats.find("persons").get("loaded") == str(len(plan.pedestrians))
    assert {t.get("id") for t in trips.iter("tripinfo")} == {v.vehicle_id for v in plan.vehicles}
    # Every person departed when the export says (to within a step), before the run's pedestrian
    # steps off the sidewalk at start_s: it first walks along the sidewalk to the crossing.
    exported = {p.get("id"): float(p.get("depart", "nan")) for p in ET.parse(paths[2]).iter("person")}
    departed = {p.get("id"): float(p.get("depart", "-1")) for p in trips.iter("personinfo")}
    assert set(departed) == set(exported) == {p.ped_id for p in plan.pedestrians}
    for ped in plan.pedestrians:
        assert 0.0 <= exported[ped.ped_id] < ped.start_s
        assert 0.0 <= departed[ped.ped_id] - exported[ped.ped_id] <= config.run.step_length_s + 1e-9


@pytest.mark.parametrize("scenario", ["paper", "density"])
def test_export_refuses_a_file_as_out_dir(tmp_path: Path, scenario: str) -> None:
    target = tmp_path / "taken"
    target.write_text("keep")
    config = apply_overrides(RunConfig(), {"run": {"scenario": scenario}})
    with pytest.raises(ConfigError, match="--out"):
        FAMILIES[scenario].export(config, target)
    assert target.read_text() == "keep"


def test_the_cli_exports_a_scene_and_refuses_a_file_as_out(tmp_path: Path, capsys) -> None:
    from scenarios.cli import main

    assert main(["export", "--speed-mph", "45", "--out", str(tmp_path / "scene")]) == 0
    assert sorted(p.name for p in (tmp_path / "scene").iterdir()) == [
        "scene.net.xml", "scene.ped.rou.xml", "scene.rou.xml", "scene.sumocfg",
    ]  # fmt: skip
    assert "without the co-simulated braking" in capsys.readouterr().out
    (tmp_path / "file").write_text("x")
    assert main(["export", "--out", str(tmp_path / "file")]) == 2
    assert "--out" in capsys.readouterr().err
