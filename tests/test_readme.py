"""The README's example sweep, run as written: its report states each strategy's outcome per speed,
the 70 mph failure with V2V at 1 s of latency included."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.sumo  # runs real SUMO

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.mark.slow
def test_the_readmes_example_sweep_reports_the_70_mph_failure(tmp_path) -> None:
    found = re.search(r"```toml\n(name = \"latency\".*?)```", README.read_text(), re.S)
    assert found is not None, "the README's example sweep definition"
    definition = tmp_path / "example.toml"
    definition.write_text(found.group(1))
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "scenarios.cli", "sweep", str(definition), "--out", str(out), "--jobs", "2", "--quiet"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    text = (out / "report.md").read_text()
    assert (
        "`v2v`, paper scene, V2V latency (s) 0.1-1: no collision at any tested value at 30, 50 mph; at 70 mph no"
        " collision up to 0.5 s of latency, the first at 1 s of latency (3 identical runs, all collided: one"
        " deterministic outcome)." in text
    )
    assert "`no_v2v`, paper scene, V2V latency (s) 0.1-1:" in text


@pytest.mark.slow
def test_the_readmes_python_example_runs_as_written(tmp_path) -> None:
    """As a plain script (no main guard, as written), its jobs=2 sweep gives the CLI's summary."""
    found = re.search(r"## Python API\n\n```python\n(.*?)```", README.read_text(), re.S)
    assert found is not None, "the README's Python example"
    script = tmp_path / "example.py"
    script.write_text(found.group(1))
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("True 6.3")
    # The sweep's summary, as `v2v-sim sweep paper` writes it: no_v2v collides at 60, 65, 70 mph.
    assert re.search(r"no_v2v\s+3\n", done.stdout) and re.search(r"\nv2v\s+0\n", done.stdout), done.stdout
    assert (tmp_path / "results" / "paper" / "report.md").is_file()
    cli = subprocess.run(
        [sys.executable, "-m", "scenarios.cli", "sweep", "paper", "--out", str(tmp_path / "cli"), "--jobs", "2",
         "--quiet"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert cli.returncode == 0, cli.stderr
    summary = (tmp_path / "results" / "paper" / "summary.csv").read_bytes()
    assert summary == (tmp_path / "cli" / "summary.csv").read_bytes()
