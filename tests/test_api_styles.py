"""The Python API's parallel sweep, called the ways users call it: a plain script without a main
guard, `python -` (stdin), `python -c` and a notebook (a real Jupyter kernel through nbclient). Each
runs four real runs on two workers and must give the CLI's summary byte for byte; a sweep whose
runs fail raises SweepFailed, or with raise_on_failure=False returns a result that says so."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import scenarios
from scenarios.api import SweepFailed
from scenarios.cli import main

pytestmark = pytest.mark.sumo  # runs real SUMO

GRID = """name = "styles"
[base.run]
strategy = "v2v"
[grid.scene]
av_speed_mph = [30, 70]
[grid.run]
strategy = ["v2v", "no_v2v"]
"""


def _code(definition: Path, out: Path, scheduler: str | None = None) -> str:
    """What a user writes: the sweep at module level, no main guard."""
    where = f", scheduler={scheduler!r}" if scheduler else ""
    return (
        "import scenarios\n"
        f"swept = scenarios.sweep({str(definition)!r}, {str(out)!r}, jobs=2{where})\n"
        "print('collisions', int(swept.summary['collision'].sum()), 'failed', len(swept.failures))\n"
    )


@pytest.fixture(scope="module")
def cli_summary(tmp_path_factory) -> tuple[Path, bytes]:
    root = tmp_path_factory.mktemp("styles")
    definition = root / "grid.toml"
    definition.write_text(GRID)
    out = root / "cli"
    assert main(["sweep", str(definition), "--out", str(out), "--quiet", "--jobs", "2"]) == 0
    return definition, (out / "summary.csv").read_bytes()


def _python(args: list[str], stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *args], input=stdin, capture_output=True, text=True, timeout=600, check=False
    )


@pytest.mark.slow
@pytest.mark.parametrize("style", ["script", "stdin", "-c", "dask-script"])
def test_a_parallel_api_sweep_works_however_it_is_called(style, cli_summary, tmp_path) -> None:
    definition, expected = cli_summary
    out = tmp_path / "out"
    if style == "dask-script":
        pytest.importorskip("distributed")
    code = _code(definition, out, "local" if style == "dask-script" else None)
    if style in ("script", "dask-script"):
        script = tmp_path / "sweep_it.py"
        script.write_text(code)
        done = _python([str(script)])
    elif style == "stdin":
        done = _python(["-"], stdin=code)
    else:
        done = _python(["-c", code])
    assert done.returncode == 0, done.stderr[-2000:]
    assert "collisions 1 failed 0" in done.stdout  # 70 mph without V2V collides
    assert (out / "summary.csv").read_bytes() == expected


@pytest.mark.slow
def test_a_parallel_api_sweep_works_in_a_notebook(cli_summary, tmp_path) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    definition, expected = cli_summary
    out = tmp_path / "out"
    notebook = nbformat.v4.new_notebook()
    notebook.cells = [nbformat.v4.new_code_cell(_code(definition, out))]
    client = nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3")
    client.execute(cwd=str(tmp_path))
    printed = "".join(o.get("text", "") for o in notebook.cells[0].outputs if o.get("name") == "stdout")
    assert "collisions 1 failed 0" in printed
    assert (out / "summary.csv").read_bytes() == expected


def test_a_sweep_whose_runs_fail_raises_or_says_so(cli_summary, tmp_path) -> None:
    definition, _ = cli_summary
    # Every run outlives a 1 ms limit: each is recorded as failed (RunTimeout), none crashes the sweep.
    with pytest.raises(SweepFailed, match=r"^4 of 4 runs failed .*RunTimeout") as raised:
        scenarios.sweep(definition, tmp_path / "raised", jobs=2, run_timeout_s=0.001)
    assert len(raised.value.result.failures) == 4
    assert (tmp_path / "raised" / "summary.csv").is_file()  # the outputs were written first
    result = scenarios.sweep(
        definition, tmp_path / "returned", jobs=2, run_timeout_s=0.001, raise_on_failure=False
    )
    assert not result.ok and len(result.failures) == 4
    assert "4 FAILED" in repr(result)
