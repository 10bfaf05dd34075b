"""The same grid sweep gives byte-identical summaries on one process, a process pool and a real Dask
LocalCluster, whatever order the runs finish in."""

from __future__ import annotations

import pytest

from scenarios.cli import main

pytestmark = pytest.mark.sumo  # runs real SUMO

GRID = """name = "executors"
[base.run]
strategy = "v2v"
[grid.scene]
av_speed_mph = [30, 50]
[grid.v2v]
latency_s = [0.1, 0.6]
[grid.run]
strategy = ["v2v", "no_v2v"]
"""


@pytest.mark.slow
def test_jobs_1_jobs_2_and_dask_local_give_the_same_summary(tmp_path) -> None:
    pytest.importorskip("distributed")
    definition = tmp_path / "grid.toml"
    definition.write_text(GRID)
    outputs = {}
    for name, options in {
        "one": ["--jobs", "1"],
        "pool": ["--jobs", "2"],
        "dask": ["--scheduler", "local", "--jobs", "2"],
    }.items():
        out = tmp_path / name
        assert main(["sweep", str(definition), "--out", str(out), "--quiet", *options]) == 0, name
        outputs[name] = (out / "summary.csv").read_bytes()
    assert outputs["one"] == outputs["pool"] == outputs["dask"]
    assert outputs["one"].count(b"\n") == 1 + 8


@pytest.mark.slow
def test_an_unreachable_scheduler_is_a_usage_error(tmp_path, capsys) -> None:
    pytest.importorskip("distributed")
    definition = tmp_path / "grid.toml"
    definition.write_text(GRID)
    code = main(
        [
            "sweep",
            str(definition),
            "--out",
            str(tmp_path / "o"),
            "--scheduler",
            "tcp://127.0.0.1:9",
            "--quiet",
        ]
    )
    assert code == 2
    assert "--scheduler" in capsys.readouterr().err
