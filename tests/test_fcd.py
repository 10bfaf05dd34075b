"""`v2v-sim fcd`: a run's trajectories as SUMO FCD XML, read back by sumolib's own FCD parser and
checked against the run's per-step series (a separate record of SUMO's positions: the AV's front
bumper, as SUMO reports it, and the pedestrian's position)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import sumolib

pytestmark = pytest.mark.sumo  # runs real SUMO


def test_a_runs_fcd_reads_back_through_sumolib_as_its_series_says(tmp_path) -> None:
    out = tmp_path / "run"
    cli = [sys.executable, "-m", "scenarios.cli"]
    done = subprocess.run(
        [*cli, "run", "--speed-mph", "45", "--strategy", "v2v", "--out", str(out), "--quiet"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    run_id = pd.read_csv(out / "summary.csv")["run_id"].iloc[0]
    fcd = tmp_path / "fcd.xml"
    done = subprocess.run([*cli, "fcd", str(out), run_id, "--out", str(fcd)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    read = {
        (float(step.time), body.id): (float(body.x), float(body.y), float(body.speed))
        for kind in ("vehicle", "person")
        for step, body in sumolib.xml.parse_fast_nested(
            str(fcd), "timestep", ["time"], kind, ["id", "x", "y", "speed"]
        )
    }
    series = pd.read_parquet(out / "runs" / f"{run_id}.parquet")
    av = np.array([read[(round(t, 2), "av")] for t in series["t_s"]])
    np.testing.assert_allclose(av[:, 0], series["av_x_m"], atol=0.006)  # 2 decimals, as SUMO writes
    np.testing.assert_allclose(av[:, 1], series["av_y_m"], atol=0.006)
    np.testing.assert_allclose(av[:, 2], series["av_speed_mps"], atol=0.006)
    walking = series[series["ped_present"].astype(bool)]
    assert len(walking) > 100
    ped = np.array([read[(round(t, 2), "ped")] for t in walking["t_s"]])
    np.testing.assert_allclose(ped[:, 0], walking["ped_x_m"], atol=0.006)
    np.testing.assert_allclose(ped[:, 1], walking["ped_y_m"], atol=0.006)
    missing = subprocess.run([*cli, "fcd", str(out), "no_such_run"], capture_output=True, text=True)
    assert missing.returncode == 2 and len(missing.stderr.strip().splitlines()) == 1
