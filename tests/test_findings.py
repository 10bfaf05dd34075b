"""Aggregation over seeds and the findings report: interval formulas against known values, the
latency tolerance, and the report written from small sweeps (a constructed paper-scene table and a
real two-seed density sweep through the CLI)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.aggregate import Z_95, clustered_rate_ci, mean_ci, t_975, wilson_ci
from analysis.io import write_summary
from analysis.metrics import aggregate
from analysis.report import find_sweeps
from scenarios.density.measures import declared
from scenarios.paper.report.sensitivity import tolerance
from scenarios.sweeps.report import report as write_findings

pytestmark = pytest.mark.sumo  # runs real SUMO


def test_the_normal_quantiles_are_scipys() -> None:
    from scipy import stats

    from analysis.paired import Z_80

    assert float(stats.norm.ppf(0.975)) == Z_95 and float(stats.norm.ppf(0.8)) == Z_80


def test_t_quantiles_and_mean_interval() -> None:
    # The published tables' values (e.g. NIST/SEMATECH's t table), to their 3 decimals and beyond.
    assert t_975(1) == pytest.approx(12.7062, abs=1e-4) and t_975(9) == pytest.approx(2.2622, abs=1e-4)
    assert t_975(30) == pytest.approx(2.0423, abs=1e-4) and t_975(60) == pytest.approx(2.0003, abs=1e-4)
    assert 1.96 < t_975(1000) < 1.963
    mean, low, high, n = mean_ci([1.0, 2.0, 3.0, 4.0, math.nan])
    half = 3.1824 * np.std([1, 2, 3, 4], ddof=1) / 2.0
    assert (mean, n) == (2.5, 4) and low == pytest.approx(2.5 - half, abs=1e-4)
    assert high == pytest.approx(2.5 + half, abs=1e-4)
    assert math.isnan(mean_ci([5.0])[1]) and mean_ci([])[3] == 0


def test_wilson_interval_known_values() -> None:
    # 0 of 10: [0, 0.2775]; 5 of 10: [0.2366, 0.7634] (the textbook Wilson score values).
    rate, low, high = wilson_ci(0, 10)
    assert rate == 0.0 and low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    rate, low, high = wilson_ci(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)
    assert all(math.isnan(v) for v in wilson_ci(0, 0))


def test_clustered_rate_widens_with_clustered_events() -> None:
    # The same 10 events in 100 trials: spread evenly over 10 runs, or all in one run.
    even = clustered_rate_ci([1] * 10, [10] * 10)
    lumped = clustered_rate_ci([10] + [0] * 9, [10] * 10)
    assert even[0] == lumped[0] == pytest.approx(0.1)
    assert even[3] == 1.0  # no more variance than binomial: the plain Wilson interval
    assert even[1:3] == pytest.approx(wilson_ci(10, 100)[1:])
    assert lumped[3] > 5.0 and lumped[2] - lumped[1] > 2 * (even[2] - even[1])
    assert math.isnan(clustered_rate_ci([0, 0], [0, 0])[0])


def test_aggregate_pools_events_over_runs_and_skips_failures() -> None:
    summary = pd.DataFrame(
        {
            "speed_mph": [30.0] * 4,
            "strategy": ["v2v"] * 4,
            "collisions": [1, 0, 2, 9],
            "encounters": [4, 0, 6, 9],
            "conflicts": [1, 0, 3, 9],
            "rear_end_conflicts": [0, 0, 1, 0],
            "followed_episodes": [2, 0, 3, 0],
            "peak_decel_max_mps2": [8.0, math.nan, 9.0, 1.0],
            "error": ["", "", "", "SumoError: boom"],
        }
    )
    row = aggregate(summary, ["speed_mph", "strategy"], declared()).iloc[0]
    assert row["runs"] == 4 and row["failed"] == 1
    assert row["collision_rate"] == pytest.approx(3 / 10)
    assert (row["collision_rate_events"], row["collision_rate_trials"]) == (3, 10)
    assert row["rear_end_conflict_rate"] == pytest.approx(1 / 5)
    assert row["peak_decel_max_mps2_mean"] == pytest.approx(8.5) and row["peak_decel_max_mps2_n"] == 2


def test_tolerance_is_the_largest_value_before_the_first_collision() -> None:
    table = pd.DataFrame(
        {
            "speed_mph": [30.0] * 4 + [70.0] * 4 + [80.0] * 2,
            "latency_s": [0.0, 0.5, 1.0, 2.0] * 2 + [0.0, 0.5],
            # 70 mph collides at 1.0 s, not at 2.0 s: the tolerance stops at the first collision.
            "collision_rate": [0, 0, 0, 0, 0, 0, 1, 0, 1, 1],
        }
    )
    tol = tolerance(table, "latency_s")
    assert tol[30.0] == 2.0 and tol[70.0] == 0.5 and math.isnan(tol[80.0])


def _paper_sweep(folder: Path) -> None:
    rows = []
    for speed in (30.0, 45.0, 70.0):
        for latency in (0.0, 1.0, 2.0):
            hit = speed == 70.0 and latency >= 1.0
            rows.append(
                {
                    "run_id": f"{speed:g}mph_v2v_{int(latency * 10):02d}", "speed_mph": speed,
                    "strategy": "v2v", "latency_s": latency, "latency_distribution": "fixed",
                    "loss_probability": 0.0, "seed": 0, "collision": hit,
                    "impact_speed_mps": 12.0 if hit else math.nan, "min_gap_m": 0.0 if hit else 2.0,
                    "v2v_first_arrival_s": 5.0 + latency, "detected_time_s": 14.0 + latency / 2,
                    "detected_source": "v2v", "error": "",
                }
            )  # fmt: skip
    write_summary(folder, rows)
    manifest = {"sweep": "latency", "description": "test", "replications": 1,
                "grid": {"scene.av_speed_mph": [30, 45, 70], "v2v.latency_s": [0.0, 1.0, 2.0]}}  # fmt: skip
    (folder / "manifest.json").write_text(json.dumps(manifest))


def test_report_of_a_paper_latency_sweep_states_the_tolerance(tmp_path: Path) -> None:
    _paper_sweep(tmp_path / "latency")
    written = write_findings(tmp_path)
    text = (tmp_path / "report.md").read_text()
    assert (
        "`v2v`, paper scene, V2V latency (s) 0-2: no collision at any tested value at 30, 45 mph; at 70 mph no"
        " collision up to 0 s of latency, the first at 1 s of latency (1 run, collided)." in text
    )
    page = (tmp_path / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 2  # self-contained: lines and heatmap embedded
    assert all(path.exists() for path in written)
    bullets = [line for line in text.splitlines() if line.startswith("- ")]
    assert bullets and len(bullets) == len(set(bullets))  # each finding stated once, under Findings
    # The page is the Markdown rendered: every table a table, no escape left showing as a backslash.
    tables = sum(line.startswith("|---") for line in text.splitlines())
    assert tables > 0 and page.count("<table>") == tables
    assert "\\" not in page.split("<body>")[1] and "<h2>latency:" in page


def test_report_refuses_a_folder_without_sweeps(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        write_findings(tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "scenarios.cli", "report", str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and "dir" in done.stderr


@pytest.mark.slow
def test_density_sweep_through_the_cli_and_its_report(tmp_path: Path) -> None:
    definition = tmp_path / "tiny.toml"
    definition.write_text(
        """name = "tiny_density"
description = "two seeds, two strategies"
replications = 2
[base.run]
scenario = "density"
[base.road]
length_m = 1000.0
crossing_x_m = 500.0
[base.scene]
av_speed_mph = 30
[base.density]
duration_s = 30.0
ped_rate_per_h = 600.0
av_share = 0.3
[grid.run]
strategy = ["no_v2v", "v2v"]
"""
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "scenarios.cli", "sweep", str(definition), "--out", str(out),
         "--jobs", "2", "--quiet"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = pd.read_csv(out / "summary.csv", dtype={"error": str})
    assert len(summary) == 4 and set(summary["scenario"]) == {"density"}
    assert (summary["error"].fillna("") == "").all()
    (sweep,) = find_sweeps(out)
    assert sweep.grid == {"strategy": ["no_v2v", "v2v"]} and sweep.scenario == "density"
    text = (out / "report.md").read_text()
    assert "pedestrian collisions per encounter" in text
    assert "Does proportional braking" not in text  # no full-braking runs to compare with
    assert (out / "report.html").read_text().count("data:image/png;base64,") == 2
