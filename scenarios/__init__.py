"""Scenario families on SUMO, their sweeps and reports. The Python API (scenarios.api):
`scenarios.run(config) -> RunResult`, `scenarios.sweep(spec, out_dir, ...) -> SweepResult`."""

from scenarios.api import SweepResult, check, run, sweep

__all__ = ["SweepResult", "check", "run", "sweep"]
