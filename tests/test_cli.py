"""The command line: bad input exits 2 with one line; sweeps write their tables and figures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from scenarios.cli import main, parse_speeds
from scenarios.config import RunConfig, apply_overrides
from scenarios.sweeps.engine import run_many
from v2v_controller.validation import ConfigError

pytestmark = pytest.mark.sumo  # runs real SUMO


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["run", "--speed-mph", "abc", "--strategy", "v2v"], "--speed-mph"),
        (["run", "--speed-mph", "-5", "--strategy", "v2v"], "scene.av_speed_mph"),
        (["run", "--speed-mph", "0", "--strategy", "v2v"], "scene.av_speed_mph"),
        (["run", "--speed-mph", "nan", "--strategy", "v2v"], "--speed-mph"),
        (["run", "--speed-mph", "45", "--strategy", "v2v", "--latency-s", "-0.1"], "v2v.latency_s"),
        (["run", "--speed-mph", "45", "--strategy", "v2v", "--latency-s", "nan"], "--latency-s"),
        (["run", "--speed-mph", "45", "--strategy", "v2v", "--loss", "1.5"], "v2v.loss_probability"),
        # The latency trap: every message would arrive older than v2v.max_age_s (1 s) and be dropped.
        (["run", "--speed-mph", "45", "--strategy", "v2v", "--latency-s", "1.0"], "v2v.max_age_s"),
        (["sweep", "paper", "--latency-s", "1.5"], "v2v.latency_s"),
        (["run", "--speed-mph", "45", "--strategy", "fast"], "run.strategy"),
        (["run", "--speed-mph", "45", "--strategy", "v2v", "--config", "/nonexistent.toml"], "--config"),
        (["run", "--speed-mph", "80", "--strategy", "v2v"], "scene.av_speed_mph"),
        (["sweep", "nope"], "sweep"),
        (["sweep", "paper", "--speeds", "70:10:5"], "--speeds"),
        (["sweep", "paper", "--jobs", "0"], "--jobs"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, field, tmp_path, capsys) -> None:
    code = main([*argv, "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert field in lines[0]
    assert "Traceback" not in captured.err
    assert not (tmp_path / "out" / "summary.csv").exists()


@pytest.mark.parametrize(
    ("content", "field"),
    [
        ("[scene]\nav_speed_mph = 'fast'\n", "scene.av_speed_mph"),
        ("[scene]\nunknown_key_m = 3\n", "scene.unknown_key_m"),
        ("[nosuchtable]\nx = 1\n", "nosuchtable"),
        ("[scene\nav_speed_mph = 3\n", "--config"),
        ("[v2v]\nlatency_distribution = 'normal'\n", "v2v.latency_distribution"),
    ],
)
def test_bad_config_file_exits_2(content, field, tmp_path, capsys) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(content)
    code = main(
        ["run", "--speed-mph", "45", "--strategy", "v2v", "--config", str(path), "--out", str(tmp_path)]
    )
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and field in lines[0]


def test_parse_speeds() -> None:
    assert parse_speeds("10:70:5") == [float(s) for s in range(10, 75, 5)]
    assert parse_speeds("10,25.5") == [10.0, 25.5]
    with pytest.raises(ConfigError):
        parse_speeds("a:b")


def test_a_run_that_fails_is_isolated(tmp_path) -> None:
    # A road limit below the cars' departure speed: the runner refuses it (SUMO would too) and the
    # run is recorded as failed; the next run goes on.
    bad = apply_overrides(RunConfig(), {"road": {"speed_limit_mps": 10.0}, "scene": {"av_speed_mph": 45}})
    good = [apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 40}, "run": {"strategy": "v2v"}})]
    rows = run_many([bad, *good], tmp_path, jobs=1)
    assert rows[0]["error"].startswith("ConfigError: road.speed_limit_mps: invalid value 10.0")
    assert rows[1]["error"] == "" and rows[1]["collision"] is False


def _sweep(out: Path, jobs: int) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "scenarios.cli", "sweep", "paper", "--speeds", "40:50:5",
               "--jobs", str(jobs), "--out", str(out)]  # fmt: skip
    return subprocess.run(command, capture_output=True, text=True, check=False, timeout=300)


@pytest.mark.slow
def test_sweep_end_to_end_is_deterministic_and_rebuilds(tmp_path) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    result = _sweep(first, jobs=2)
    assert result.returncode == 0, result.stderr
    assert "[6/6]" in result.stderr  # progress lines
    for name in ("summary.csv", "table2.md", "fig7.png", "speed_pressure.png", "manifest.json"):
        assert (first / name).is_file(), name
    summary = pd.read_csv(first / "summary.csv")
    assert len(summary) == 6
    assert not summary.loc[summary["strategy"] == "v2v", "collision"].any()
    assert (summary["error"].isna()).all()
    table = (first / "table2.md").read_text()
    assert "| 45 |" in table and "7.82" in table  # ours beside the paper's
    assert _sweep(second, jobs=1).returncode == 0
    assert (first / "summary.csv").read_bytes() == (second / "summary.csv").read_bytes()
    (first / "fig7.png").unlink()
    assert main(["report", str(first)]) == 0
    assert (first / "fig7.png").stat().st_size > 10_000


def test_run_command_writes_series_summary_manifest(tmp_path, capsys) -> None:
    code = main(
        ["run", "--speed-mph", "30", "--strategy", "no_v2v", "--latency-s", "0.05", "--out", str(tmp_path)]
    )
    assert code == 0
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert summary["latency_s"].iloc[0] == 0.05 and summary["strategy"].iloc[0] == "no_v2v"
    run_id = summary["run_id"].iloc[0]
    series = pd.read_parquet(tmp_path / "runs" / f"{run_id}.parquet")
    assert len(series) == summary["steps"].iloc[0]
    assert "package_versions" in (tmp_path / "manifest.json").read_text()
    assert run_id in capsys.readouterr().out


def test_animate_command_renders_a_window_of_a_saved_run(tmp_path, capsys) -> None:
    assert main(["run", "--speed-mph", "45", "--strategy", "no_v2v", "--out", str(tmp_path), "--quiet"]) == 0
    run_id = pd.read_csv(tmp_path / "summary.csv")["run_id"].iloc[0]
    out = tmp_path / "replay.gif"
    code = main(
        ["animate", str(tmp_path), run_id, "--out", str(out), "--start-s", "23", "--end-s", "23.4", "--quiet"]
    )
    assert code == 0 and out.stat().st_size > 10_000
    assert main(["animate", str(tmp_path), "no_such_run"]) == 2
    assert main(["animate", str(tmp_path), run_id, "--out", str(tmp_path / "x.png")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2 and "run_id" in errors[0] and "--out" in errors[1]


def test_density_flow_sumo_cannot_insert_is_a_usage_error(tmp_path) -> None:
    import subprocess
    import sys

    config = tmp_path / "dense.toml"
    config.write_text('[run]\nscenario = "density"\n[density]\nflow_veh_per_h_per_lane = 1800.0\n')
    done = subprocess.run(
        [sys.executable, "-m", "scenarios.cli", "run", "--speed-mph", "10", "--strategy", "v2v",
         "--config", str(config), "--out", str(tmp_path / "out")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "density.flow_veh_per_h_per_lane" in done.stderr


def test_cli_conventions(tmp_path, capsys) -> None:
    from importlib.metadata import version

    assert main(["--version"]) == 0 and version("v2v-sim") in capsys.readouterr().out
    assert main([]) == 0 and "COMMAND" in capsys.readouterr().out  # bare: usage and the commands
    assert main(["sweep", "--help"]) == 0
    shown = capsys.readouterr().out
    assert "shipped sweeps:" in shown and "density_strategies" in shown and "example:" in shown
    # Short flags: -j, -q, -o.
    assert main(["sweep", "paper", "--speeds", "45", "-j", "1", "-q", "-o", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o" / "summary.csv").is_file()
    done = subprocess.run(
        [sys.executable, "-m", "scenarios", "sweep", "paper", "--speeds", "45", "--dry-run"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0 and "2 runs" in done.stdout


def test_debug_shows_the_traceback_a_failure_otherwise_hides(monkeypatch, capsys) -> None:
    import scenarios.cli as cli

    def boom(args):
        raise RuntimeError("planted")

    monkeypatch.setattr(cli.report, "handle", boom)
    assert cli.main(["report", "x"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and "RuntimeError: planted" in err
    assert cli.main(["--debug", "report", "x"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_config_show_prints_toml_that_config_reads_back(tmp_path, capsys) -> None:
    assert main(["config", "show", "--speed-mph", "60", "--strategy", "no_v2v", "--seed", "7"]) == 0
    shown = capsys.readouterr().out
    path = tmp_path / "c.toml"
    path.write_text(shown)
    assert main(["config", "show", "--config", str(path)]) == 0
    assert capsys.readouterr().out == shown
    config = apply_overrides(
        RunConfig(), {"scene": {"av_speed_mph": 60}, "run": {"strategy": "no_v2v", "seed": 7}}
    )
    assert config.run_id() in shown.splitlines()[0]


def test_every_commands_help_has_its_description_defaults_and_an_example(capsys) -> None:
    for command in ("run", "sweep", "report", "animate", "bench", "config", "export"):
        assert main([command, "--help"]) == 0
        text = capsys.readouterr().out
        assert "example: v2v-sim " + command in text, command
        usage_end = text.index("\n\n")
        assert text[usage_end:].strip().split("\n")[0], f"{command}: no description"


def test_size_plans_from_a_pilot_and_refuses_bad_input(tmp_path, capsys) -> None:
    """`v2v-sim size` on the planted pilot of test_report_known_answers (2,000 pairs, none
    discordant: 2,545 pairs, 26 replications); a missing folder or a width of 0 exits 2 with one
    line naming the field."""
    from test_report_known_answers import _no_discordance_sweep

    folder = _no_discordance_sweep(tmp_path)
    assert main(["size", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "2545" in out and "replications for every cell and comparison: 26" in out
    assert main(["size", str(tmp_path / "nowhere")]) == 2
    assert main(["size", str(folder), "--width-pp", "0"]) == 2
    err = capsys.readouterr().err
    assert "--width-pp" in err and "Traceback" not in err
    # A paper sweep (two strategies on shared seeds, but no paired event tables) is refused in one
    # line, not with a KeyError.
    from test_findings import _paper_sweep

    _paper_sweep(tmp_path / "paper")
    assert main(["size", str(tmp_path / "paper")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a paper sweep" in err[0]


def test_a_mistyped_option_or_key_is_named_with_the_nearest_name(tmp_path, capsys) -> None:
    """A typo is named as the typo (not as the option it missed), with the nearest known name."""
    assert main(["run", "--stratgy", "v2v", "--speed-mph", "30", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["v2v-sim run: error: unrecognized argument --stratgy; did you mean --strategy?"]
    config = tmp_path / "c.toml"
    config.write_text("[scene]\nav_speed_mhp = 30\n")
    args = [
        "run",
        "--config",
        str(config),
        "--speed-mph",
        "30",
        "--strategy",
        "v2v",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scene.av_speed_mhp" in err[0] and "did you mean 'av_speed_mph'?" in err[0]
    config.write_text("[secne]\nav_speed_mph = 30\n")
    assert main(args) == 2
    assert "unknown table; did you mean 'scene'?" in capsys.readouterr().err
