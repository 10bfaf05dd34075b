"""`v2v-sim animate` on a density run: a replay around one encounter, from the run's trajectories."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from PIL import Image

from analysis.encounter_replay import encounter_ids
from scenarios.cli import main

pytestmark = pytest.mark.sumo  # runs real SUMO

DENSITY_TOML = """
[run]
scenario = "density"
seed = 3
[road]
length_m = 1200.0
crossing_x_m = 600.0
[density]
duration_s = 40.0
ped_rate_per_h = 360.0
av_share = 0.3
"""


@pytest.fixture(scope="module")
def density_out(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    root = tmp_path_factory.mktemp("density-replay")
    config = root / "density.toml"
    config.write_text(DENSITY_TOML)
    out = root / "out"
    assert (
        main(
            [
                "run",
                "--speed-mph",
                "30",
                "--strategy",
                "v2v",
                "--config",
                str(config),
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    run_id = pd.read_csv(out / "summary.csv")["run_id"].iloc[0]
    return out, run_id


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in lines[0]
    return lines[0]


@pytest.mark.slow
def test_an_encounter_replays_from_the_trajectories(density_out, tmp_path) -> None:
    out, run_id = density_out
    events = pd.read_parquet(out / "runs" / f"{run_id}.parquet")
    encounter = encounter_ids(events)[0]
    target = tmp_path / "enc.gif"
    start = float(events.loc[events["kind"] == "encounter", "t_s"].iloc[0])
    argv = ["animate", str(out), run_id, "--encounter", encounter, "--out", str(target), "--quiet"]
    assert main([*argv, "--start-s", f"{start - 0.2}", "--end-s", f"{start + 0.2}"]) == 0
    with Image.open(target) as gif:
        assert gif.n_frames == 11  # 0.4 s of 0.02 s steps, every second one drawn
    assert [p.name for p in tmp_path.iterdir()] == ["enc.gif"]  # nothing left aside


def test_a_density_run_needs_a_known_encounter(density_out, capsys) -> None:
    out, run_id = density_out
    assert main(["animate", str(out), run_id]) == 2
    assert "--encounter" in _one_error_line(capsys)
    assert main(["animate", str(out), run_id, "--encounter", "av:nobody"]) == 2
    line = _one_error_line(capsys)
    assert "no such encounter" in line and ":ped" in line  # it lists the run's encounters


def test_a_window_outside_the_run_is_a_usage_error(density_out, capsys) -> None:
    out, run_id = density_out
    encounter = encounter_ids(pd.read_parquet(out / "runs" / f"{run_id}.parquet"))[0]
    argv = ["animate", str(out), run_id, "--encounter", encounter, "--start-s", "500", "--end-s", "600"]
    assert main(argv) == 2
    assert "the run spans" in _one_error_line(capsys)


def test_without_trajectories_the_replay_says_how_to_get_them(tmp_path, capsys) -> None:
    config = tmp_path / "density.toml"
    config.write_text(DENSITY_TOML)
    out = tmp_path / "out"
    argv = ["run", "--speed-mph", "30", "--strategy", "v2v", "--config", str(config), "--out", str(out)]
    assert main([*argv, "--quiet", "--no-trajectories"]) == 0
    capsys.readouterr()
    run_id = pd.read_csv(out / "summary.csv")["run_id"].iloc[0]
    events = pd.read_parquet(out / "runs" / f"{run_id}.parquet")
    assert main(["animate", str(out), run_id, "--encounter", encounter_ids(events)[0]]) == 2
    assert "has no trajectories" in _one_error_line(capsys)


def test_a_paper_run_has_no_encounters_to_choose(tmp_path, capsys) -> None:
    out = tmp_path / "paper"
    assert main(["run", "--speed-mph", "45", "--strategy", "v2v", "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    run_id = pd.read_csv(out / "summary.csv")["run_id"].iloc[0]
    assert main(["animate", str(out), run_id, "--encounter", "av:ped"]) == 2
    assert "paper run" in _one_error_line(capsys)


def test_the_strips_ttc_is_the_closed_form_on_a_straight_approach() -> None:
    """An AV (4.45 m long, centre at x = 10 t) driving east at 10 m/s at a pedestrian standing at
    x = 50: the spheres (2.225 m and 1.524 m, the paper's) touch when 50 - 10 t = 3.749, so the TTC
    at time t is (46.251 - 10 t) / 10; once the pedestrian is gone there is none."""
    from analysis.encounter_replay import Encounter, true_ttc
    from v2v_controller.ttc import NO_TTC_S

    times = [0.0, 1.0, 2.0, 3.0]
    rows = [
        {"t_s": t, "id": "av", "kind": "vehicle", "role": "av", "x_m": 10.0 * t, "y_m": 0.0,
         "heading_deg": 90.0, "speed_mps": 10.0, "accel_mps2": 0.0, "length_m": 4.45, "width_m": 1.8}
        for t in times
    ] + [
        {"t_s": t, "id": "p", "kind": "person", "role": "pedestrian", "x_m": 50.0, "y_m": 0.0,
         "heading_deg": 0.0, "speed_mps": 0.0, "accel_mps2": float("nan"), "length_m": 0.215,
         "width_m": 0.478}
        for t in times[:3]
    ]  # fmt: skip
    encounter = Encounter(
        "r", "av:p", pd.Series({"collision_s": float("nan")}), pd.DataFrame(rows), None, "v2v"
    )
    ttc = true_ttc(encounter, __import__("numpy").array(times))
    assert ttc[:3] == pytest.approx([(46.251 - 10.0 * t) / 10.0 for t in times[:3]], abs=1e-3)
    assert ttc[3] == NO_TTC_S
