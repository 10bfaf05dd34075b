"""Scenario families on SUMO, their sweeps and reports. The Python API (scenarios.api):
`scenarios.run(config) -> RunResult`, `scenarios.sweep(spec, out_dir, ...) -> SweepResult`
(SweepFailed if runs failed)."""

from scenarios.api import SweepFailed, SweepResult, check, run, sweep

__all__ = ["SweepFailed", "SweepResult", "check", "run", "sweep"]
