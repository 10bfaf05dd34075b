"""Hardening (issue 11): bad input, damaged stores, signals and untrusted folders, each case as the
hostile tester ran it. Every usage error exits 2 with one line naming the field; nothing reaches a
user as a traceback; a damaged record is rerun with a warning naming its file.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from analysis.io import TEMP_MARK, atomic_write, read_summary
from analysis.store import STORE_DIR, read_records, run_key
from scenarios.cli import main
from scenarios.config import RunConfig, SceneConfig, apply_overrides, load_config
from scenarios.paper.run import run_paper_scene
from scenarios.sweeps.engine import SweepProgress, run_many
from scenarios.sweeps.interrupts import clear_stop, request_stop
from scenarios.sweeps.spec import parse_sweep
from sumo_net.build import build_network, cache_key, verify_geometry
from sumo_net.spec import RoadSpec
from v2v_controller.validation import ConfigError

pytestmark = pytest.mark.sumo  # runs real SUMO

CLI = [sys.executable, "-m", "scenarios.cli"]


def _usage_error(argv: list[str], capsys: pytest.CaptureFixture[str], field: str) -> str:
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert field in err, err
    return err


def _run_with_config(config: Path, out: Path) -> list[str]:
    """`run` at 45 mph with `--config config`."""
    return ["run", "--speed-mph", "45", "--strategy", "v2v", "--config", str(config), "--out", str(out)]


def _toml(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# Input --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("content", "reason"),
    [(b"[scene]\nav_speed_mph = 45 # \xff\xfe\n", "not UTF-8"), (b"\x00\x01\x02binary", "binary")],
)
def test_a_config_that_is_not_text_is_a_usage_error(tmp_path, capsys, content, reason) -> None:
    path = tmp_path / "c.toml"
    path.write_bytes(content)
    err = _usage_error(_run_with_config(path, tmp_path / "o"), capsys, "--config")
    assert reason in err


def test_a_fifo_as_config_is_refused_at_once(tmp_path) -> None:
    fifo = tmp_path / "c.toml"
    os.mkfifo(fifo)
    started = time.monotonic()
    result = subprocess.run(
        [*CLI, *_run_with_config(fifo, tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and "not a regular file" in result.stderr
    assert time.monotonic() - started < 30


@pytest.mark.parametrize("mix", ['["a", 1, 0, 0]', "[[0.5], 0.5, 0, 0]", '[1, 0, 0, "x"]', "[true, 0, 0, 0]"])
def test_vehicle_mix_of_the_wrong_types_names_the_share(tmp_path, mix) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(_toml(tmp_path, f"[run]\nscenario = 'density'\n[density]\nvehicle_mix = {mix}\n"))
    assert info.value.field.startswith("density.vehicle_mix")
    with pytest.raises(ConfigError) as info:
        parse_sweep({"grid": {"density": {"vehicle_mix": [json.loads(mix)]}}}, "s.toml")
    assert info.value.field.startswith("density.vehicle_mix")


def test_vehicle_mix_from_python_is_checked_before_conversion() -> None:
    from scenarios.density.plan import DensityConfig

    with pytest.raises(ConfigError) as info:
        DensityConfig(vehicle_mix=("a", 1, 0, 0))  # type: ignore[arg-type]
    assert info.value.field == "density.vehicle_mix[0]"


def test_seeds_are_exact_integers_in_range(tmp_path, capsys) -> None:
    big = 9007199254740993  # 2^53 + 1: a float would make it ...992
    assert main(["sweep", "paper", "--speeds", "45", "--seed", str(big), "--dry-run"]) == 0
    assert f"seed={big}" in capsys.readouterr().out
    for bad in ("1e20", "1.5", "-1", str(2**63)):
        _usage_error(["sweep", "paper", "--seed", bad, "--dry-run"], capsys, "--seed")
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), {"run": {"seed": 2**63}})
    assert info.value.field == "run.seed"


def test_empty_speeds_and_out_and_files_in_the_way(tmp_path, capsys) -> None:
    _usage_error(["sweep", "paper", "--speeds", "", "--dry-run"], capsys, "--speeds")
    _usage_error(["sweep", "paper", "--speeds", "45", "--out", ""], capsys, "--out")
    _usage_error(["run", "--speed-mph", "45", "--strategy", "v2v", "--out", ""], capsys, "--out")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    _usage_error(["sweep", "paper", "--speeds", "45", "--out", str(blocker)], capsys, "--out")
    _usage_error(["run", "--speed-mph", "45", "--strategy", "v2v", "--out", str(blocker)], capsys, "--out")
    for name in ("store", "runs", "figures"):
        out = tmp_path / f"with_{name}"
        out.mkdir()
        (out / name).write_text("x")
        err = _usage_error(["sweep", "paper", "--speeds", "45", "--out", str(out)], capsys, "--out")
        assert name in err
        assert sorted(p.name for p in out.iterdir()) == [name]  # nothing ran, nothing was written


@pytest.mark.parametrize(
    ("argv", "config", "field"),
    [
        (["--speed-mph", "3"], "", "scene.av_speed_mph"),
        (
            ["--speed-mph", "45"],
            "[scene]\ntransmitter_speed_factor = 100\n",
            "scene.transmitter_speed_factor",
        ),
        (["--speed-mph", "45"], "[scene]\nav_width_m = 20\n", "scene.av_width_m"),
    ],
)
def test_errors_name_the_field_the_user_set(tmp_path, capsys, argv, config, field) -> None:
    extra = ["--config", str(_toml(tmp_path, config))] if config else []
    err = _usage_error(
        ["run", *argv, "--strategy", "v2v", *extra, "--out", str(tmp_path / "o")], capsys, field
    )
    assert err.split(": ")[2].startswith(field), err


def test_a_signed_non_number_after_an_option_is_named(tmp_path, capsys) -> None:
    for value in ("-inf", "-nan", "-1e400"):
        err = _usage_error(
            ["run", "--speed-mph", value, "--strategy", "v2v", "--out", str(tmp_path)], capsys, "--speed-mph"
        )
        assert value in err


def test_a_grid_overridden_option_and_jobs_with_a_scheduler_are_usage_errors(tmp_path, capsys) -> None:
    _usage_error(["sweep", "latency", "--latency-s", "0.9", "--dry-run"], capsys, "--latency-s")
    config = _toml(tmp_path, "[v2v]\nlatency_s = 0.9\n")
    _usage_error(["sweep", "latency", "--config", str(config), "--dry-run"], capsys, "--config")
    _usage_error(
        ["sweep", "paper", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "o")],
        capsys,
        "--jobs",
    )


def test_one_physics_one_run_id_from_toml_cli_and_python(tmp_path) -> None:
    from_int = load_config(_toml(tmp_path, "[scene]\nav_speed_mph = 60\n", "a.toml"))
    from_float = load_config(_toml(tmp_path, "[scene]\nav_speed_mph = 60.0\n", "b.toml"))
    from_python = RunConfig(scene=SceneConfig(av_speed_mph=60))
    assert from_int.run_id() == from_float.run_id() == from_python.run_id()
    assert isinstance(from_python.scene.av_speed_mph, float)
    with pytest.raises(ConfigError) as info:
        RunConfig(scene=SceneConfig(av_speed_mph="fast"))  # type: ignore[arg-type]
    assert info.value.field == "scene.av_speed_mph"


def test_the_python_path_gets_the_same_scene_checks() -> None:
    with pytest.raises(ConfigError) as info:
        run_paper_scene(apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 80}}))
    assert info.value.field == "scene.av_speed_mph"


def test_run_refuses_a_folder_holding_another_run_without_force(tmp_path, capsys) -> None:
    out = tmp_path / "o"
    base = ["run", "--strategy", "v2v", "--no-trajectories", "--quiet", "--out", str(out)]
    assert main([*base, "--speed-mph", "40"]) == 0
    assert main([*base, "--speed-mph", "40"]) == 0  # the same run again replaces itself
    _usage_error([*base, "--speed-mph", "45"], capsys, "--out")
    assert main([*base, "--speed-mph", "45", "--force"]) == 0
    summary = read_summary(out)
    series = sorted(p.name for p in (out / "runs").iterdir())
    assert len(summary) == 1 and series == [f"{summary['run_id'][0]}.parquet"]


# Sweep definitions ----------------------------------------------------------------------------------


def test_enormous_sweeps_are_refused_before_anything_is_listed(tmp_path, capsys) -> None:
    huge = _toml(tmp_path, 'name = "huge"\nreplications = 1000000000\n', "huge.toml")
    started = time.monotonic()
    err = _usage_error(["sweep", str(huge), "--dry-run"], capsys, "sweep")
    assert "--max-runs" in err
    cube = "[grid.v2v]\n" + "".join(
        f"{k} = [{', '.join(str(round(step * i, 6)) for i in range(1, 1001))}]\n"
        for k, step in (("latency_s", 0.0001), ("loss_probability", 0.0005))
    )
    cube_file = _toml(
        tmp_path, cube + "[grid.scene]\nav_speed_mph = [" + ", ".join(str(s) for s in range(1, 1001)) + "]\n"
    )
    _usage_error(["sweep", str(cube_file), "--dry-run"], capsys, "sweep")
    _usage_error(["sweep", "paper", "--speeds", "1:1e9:1", "--dry-run"], capsys, "--speeds")
    assert time.monotonic() - started < 60


def test_a_dry_run_streams_its_first_lines_at_once(tmp_path) -> None:
    huge = _toml(tmp_path, 'name = "huge"\nreplications = 1000000000\n', "huge.toml")
    process = subprocess.Popen(
        [*CLI, "sweep", str(huge), "--dry-run", "--max-runs", "2000000000"], stdout=subprocess.PIPE, text=True
    )
    try:
        started = time.monotonic()
        first = process.stdout.readline() if process.stdout else ""
        assert "replication=0" in first and time.monotonic() - started < 20
    finally:
        process.kill()
        process.wait()
    # Cut short by a reader that has seen enough: no traceback.
    shell = subprocess.run(
        f"{sys.executable} -m scenarios.cli sweep paper --dry-run | head -1",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "Traceback" not in shell.stderr and shell.stdout.count("\n") == 1


def test_duplicate_runs_are_named_by_their_grid_points_in_the_dry_run_too(tmp_path, capsys) -> None:
    # A paper run reads no [density] table, so the two av_share values give one paper run twice.
    spec = _toml(
        tmp_path,
        'name = "dup"\n[grid.run]\nscenario = ["density", "paper"]\n[grid.density]\nav_share = [0.1, 0.2]\n',
    )
    err = _usage_error(["sweep", str(spec), "--dry-run"], capsys, "sweep")
    assert "density.av_share=0.1" in err and "density.av_share=0.2" in err


@pytest.mark.parametrize("name", ["x" * 300, "../../x", "/etc/passwd", ".hidden", "a b", ""])
def test_sweep_names_are_safe_slugs(tmp_path, capsys, name) -> None:
    spec = _toml(tmp_path, f"name = {json.dumps(name)}\n")
    _usage_error(["sweep", str(spec), "--dry-run"], capsys, "name")


# The store ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def stored(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished two-run paper sweep (45 mph, both strategies), copied by each test that damages it."""
    out = tmp_path_factory.mktemp("stored") / "paper"
    assert main(["sweep", "paper", "--speeds", "45", "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    return out


def _configs() -> list[RunConfig]:
    from scenarios.sweeps.spec import resolve_sweep

    return resolve_sweep("paper").with_values("scene.av_speed_mph", (45.0,)).configs()


def _copy(stored: Path, tmp_path: Path) -> tuple[Path, Path, RunConfig]:
    out = tmp_path / "paper"
    shutil.copytree(stored, out)
    config = _configs()[0]
    return out, out / STORE_DIR / f"{run_key(config.digest())}.json", config


def _damage(record: Path, how: str) -> None:
    text = record.read_text()
    document = json.loads(text)
    if how == "truncated":
        record.write_text(text[: len(text) // 2])
    elif how == "invalid json":
        record.write_text("{not json")
    elif how == "empty":
        record.write_bytes(b"")
    elif how == "empty object":
        record.write_text("{}")
    elif how == "array":
        record.write_text("[1, 2]")
    elif how == "no row":
        del document["row"]
        record.write_text(json.dumps(document))
    elif how == "dropped column":
        del document["row"]["min_gap_m"]
        record.write_text(json.dumps(document))
    elif how == "random bytes":
        record.write_bytes(os.urandom(256))
    elif how == "collision edited":
        document["row"]["collision"] = not document["row"]["collision"]
        record.write_text(json.dumps(document))
    elif how == "min_gap edited":
        document["row"]["min_gap_m"] = -5.0
        record.write_text(json.dumps(document))
    elif how == "run_id edited":
        document["row"]["run_id"] = "../../../x"
        record.write_text(json.dumps(document))
    elif how == "ok with an error":
        document["row"]["error"] = "RuntimeError: boom"
        record.write_text(json.dumps(document))
    elif how == "config edited":
        document["config"]["scene"]["av_speed_mph"] = 50.0
        record.write_text(json.dumps(document))
    elif how == "key edited":
        document["key"] = "0" * 20
        record.write_text(json.dumps(document))


DAMAGES = [
    "truncated", "invalid json", "empty", "empty object", "array", "no row", "dropped column",
    "random bytes", "collision edited", "min_gap edited", "run_id edited", "ok with an error",
    "config edited", "key edited",
]  # fmt: skip


@pytest.mark.parametrize("how", DAMAGES)
def test_a_damaged_or_edited_record_is_rerun_with_a_warning(stored, tmp_path, capsys, how) -> None:
    out, record, config = _copy(stored, tmp_path)
    before = (stored / "summary.csv").read_bytes()
    _damage(record, how)
    progress = SweepProgress(quiet=True)
    rows = run_many(_configs(), out, jobs=1, progress=progress)
    err = capsys.readouterr().err
    assert progress.done == 1 and progress.skipped == 1, err
    assert str(record) in err and "runs again" in err and "Traceback" not in err
    assert rows[0]["run_id"] == config.run_id() and not rows[0]["error"]
    assert json.loads(record.read_text())["row"]["run_id"] == config.run_id()
    assert main(["sweep", "paper", "--speeds", "45", "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    assert (out / "summary.csv").read_bytes() == before


def test_read_records_skips_a_foreign_file_with_a_warning(stored, tmp_path, capsys) -> None:
    out, _, _ = _copy(stored, tmp_path)
    (out / STORE_DIR / "foreign.json").write_text('{"hello": 1}')
    table = read_records(out)
    assert len(table) == 2 and "foreign.json" in capsys.readouterr().err


def test_atomic_write_flushes_the_file_and_its_folder(tmp_path, monkeypatch) -> None:
    synced: list[int] = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd))[1])
    atomic_write(tmp_path / "a.txt", lambda tmp: tmp.write_text("x"))
    assert len(synced) == 2 and (tmp_path / "a.txt").read_text() == "x"


def test_stray_temporaries_of_a_kill_are_removed_at_the_next_start(stored, tmp_path, capsys) -> None:
    out, _, _ = _copy(stored, tmp_path)
    old = out / f"{TEMP_MARK}sweep_overview.png.abc123.png"
    fresh = out / "runs" / f"{TEMP_MARK}x.parquet.def456.parquet"
    for path in (old, fresh):
        path.write_bytes(b"partial")
    hour_ago = time.time() - 3600
    os.utime(old, (hour_ago, hour_ago))
    run_many(_configs(), out, jobs=1)
    assert not old.exists() and fresh.exists()  # a live writer's file is left alone
    assert str(old) in capsys.readouterr().err


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            continue
    return found


def _workers(pid: int) -> set[int]:
    """The pool's worker processes of the sweep `pid` (loky's worker processes)."""
    found = set()
    for child in _children(pid):
        try:
            if b"popen_loky" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.add(child)
        except OSError:
            continue
    return found


def _alive(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "\nState:\tZ" not in status


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_ends_the_workers_and_keeps_whole_records(tmp_path, signum, code) -> None:
    out = tmp_path / "o"
    process = subprocess.Popen(
        [*CLI, "sweep", "paper", "--jobs", "2", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    workers: set[int] = set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        workers = _workers(process.pid)
        if len(workers) >= 2 and list((out / STORE_DIR).glob("*.json")):
            break
        time.sleep(0.05)
    assert process.poll() is None, "the sweep ended before it could be interrupted"
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    assert process.returncode == code, err
    assert "Traceback" not in err
    time.sleep(1)
    assert not [w for w in workers if _alive(w)]
    for record in (out / STORE_DIR).glob("*.json"):
        json.loads(record.read_text())  # every record whole
    # The next start finishes the rest.
    assert main(["sweep", "paper", "--jobs", "2", "--quiet", "--out", str(out)]) == 0


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_a_stop_whose_exception_was_lost_still_stops_the_sweep(tmp_path, jobs) -> None:
    # The handler's KeyboardInterrupt can be cleared by C code that checks for signals; the request
    # it left behind stops the sweep at the next finished run, which keeps its record.
    request_stop(KeyboardInterrupt)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_many(_configs(), tmp_path / "o", jobs=jobs)
    finally:
        clear_stop()
    assert 1 <= len(list((tmp_path / "o" / STORE_DIR).glob("*.json"))) <= jobs
    assert len(run_many(_configs(), tmp_path / "o", jobs=jobs)) == 2  # resumed, nothing in the way


@pytest.mark.slow
def test_a_run_past_its_time_limit_is_recorded_as_failed(tmp_path) -> None:
    configs = _configs()
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        rows = run_many(configs, out, jobs=jobs, run_timeout_s=0.01)
        assert all("RunTimeout" in row["error"] and "run-timeout-s" in row["error"] for row in rows), [
            row["error"] for row in rows
        ]
        # Not trusted on resume: they run again, now with time enough.
        rows = run_many(configs, out, jobs=jobs)
        assert all(not row["error"] for row in rows)


@pytest.mark.slow
def test_a_stopped_worker_does_not_stall_the_sweep(tmp_path) -> None:
    out = tmp_path / "o"
    process = subprocess.Popen(
        [*CLI, "sweep", "paper", "--jobs", "2", "--quiet", "--run-timeout-s", "10", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stopped = None
    deadline = time.monotonic() + 120
    while stopped is None and time.monotonic() < deadline and process.poll() is None:
        for child in _workers(process.pid):
            os.kill(child, signal.SIGSTOP)
            stopped = child
            break
        time.sleep(0.02)
    assert stopped is not None
    try:
        _, err = process.communicate(timeout=180)
    finally:
        if _alive(stopped):
            os.kill(stopped, signal.SIGKILL)
    assert process.returncode in (0, 1), err
    summary = read_summary(out)
    assert len(summary) == 26
    failed = summary[summary["error"].fillna("") != ""]
    assert all("RunTimeout" in e for e in failed["error"])
    assert not _alive(stopped)


@pytest.mark.parametrize(
    ("summary", "manifest", "what"),
    [
        (b"", None, "empty"),
        (b"run_id,speed_mph,strategy\n", None, "no runs"),
        (b"a,b\n1,2\n", None, "no column"),
        (os.urandom(300) + b"\x00", None, "summary.csv"),
        (None, b"{broken", "not valid JSON"),
        (None, b"[1, 2]", "not a JSON object"),
        (None, b'{"replications": "many"}', "replications"),
        (None, b'{"grid": {"scene.av_speed_mph": 5}}', "grid"),
    ],
)
def test_a_malformed_results_folder_is_a_usage_error(
    stored, tmp_path, capsys, summary, manifest, what
) -> None:
    out, _, _ = _copy(stored, tmp_path)
    if summary is not None:
        (out / "summary.csv").write_bytes(summary)
    if manifest is not None:
        (out / "manifest.json").write_bytes(manifest)
    err = _usage_error(["report", str(out), "--quiet"], capsys, str(out))
    assert what in err


# Untrusted folders and caches -------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["../../x", "../../etc/passwd", "/tmp/abs"])
def test_a_manifest_name_never_builds_a_path(stored, tmp_path, name) -> None:
    root = tmp_path / "root"
    root.mkdir()
    out, _, _ = _copy(stored, root)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["sweep"] = name
    (out / "manifest.json").write_text(json.dumps(manifest))
    before = {p for p in tmp_path.rglob("*")}
    assert main(["report", str(root), "--quiet"]) == 0
    written = {p for p in tmp_path.rglob("*")} - before
    assert written and all(p.resolve().is_relative_to(root.resolve()) for p in written)


def test_report_md_escapes_names_and_descriptions(stored, tmp_path) -> None:
    out, _, _ = _copy(stored, tmp_path)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["sweep"] = "<script>alert(1)</script>"
    manifest["description"] = (
        "x <img src=x onerror=alert(1)> [y](javascript:alert(1)) (10-70 mph)\n# injected"
    )
    (out / "manifest.json").write_text(json.dumps(manifest))
    assert main(["report", str(out), "--quiet"]) == 0
    markdown = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    # Escaped (a backslash before each character Markdown or HTML acts on), so shown as text.
    assert not re.search(r"(?<!\\)<(script|img)|(?<!\\)\]\(javascript", markdown), markdown
    assert not any(line.startswith("# injected") for line in markdown.splitlines())
    assert "<script>alert" not in page and "<img src=x" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page  # shown, as text
    assert " (10-70 mph)" in markdown  # what cannot act is left as written, not backslashed


def test_the_network_cache_is_keyed_verified_and_rebuilt(tmp_path, capsys, monkeypatch) -> None:
    spec, other = RoadSpec(), RoadSpec(lane_width_m=3.5)
    path = build_network(spec, tmp_path)
    assert verify_geometry(path, spec) == [] and verify_geometry(path, other)
    # A network for another road planted under this road's key is found out and rebuilt.
    planted = build_network(other, tmp_path)
    shutil.copy(planted, path)
    os.utime(path, ns=(time.time_ns(), time.time_ns()))
    assert build_network(spec, tmp_path) == path and verify_geometry(path, spec) == []
    assert "does not match its road" in capsys.readouterr().err
    # An unparsable cached file is rebuilt too.
    path.write_text("<net><broken")
    assert build_network(spec, tmp_path) == path and verify_geometry(path, spec) == []
    assert "does not parse" in capsys.readouterr().err
    # The key follows what netconvert is given: a change to the generator gives a new network.
    import sumo_net.build as build

    key = cache_key(spec)
    monkeypatch.setattr(build, "nodes_xml", lambda s: "<nodes/>")
    assert cache_key(spec) != key


def test_paper_summary_is_unchanged_by_a_resume(stored, tmp_path) -> None:
    out, _, _ = _copy(stored, tmp_path)
    before = (out / "summary.csv").read_bytes()
    progress = SweepProgress(quiet=True)
    run_many(_configs(), out, jobs=1, progress=progress)
    assert progress.skipped == 2
    assert main(["sweep", "paper", "--speeds", "45", "--jobs", "1", "--quiet", "--out", str(out)]) == 0
    assert (out / "summary.csv").read_bytes() == before
    assert sorted(pd.read_csv(out / "summary.csv")["run_id"]) == sorted(c.run_id() for c in _configs())
