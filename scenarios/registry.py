"""The scenario families and their runners: an explicit table, not names turned into code."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from scenarios.config import SCENARIOS
from scenarios.density.run import run_density
from scenarios.paper.run import RunResult, run_paper_scene
from scenarios.recheck import recheck_density_row, recheck_paper_row
from v2v_controller.validation import ConfigError


class Runner(Protocol):
    """Runs one configuration: `runner(config, cache_dir, backend=...)` -> RunResult."""

    def __call__(self, config: Any, cache_dir: Path | None = None, **options: Any) -> RunResult: ...


RUNNERS: dict[str, Runner] = {
    "paper": run_paper_scene,
    "density": run_density,
}
assert tuple(RUNNERS) == SCENARIOS, "every scenario family of the configuration needs its runner"

RECHECKS: dict[str, Any] = {
    "paper": recheck_paper_row,
    "density": recheck_density_row,
}
"""Scenario family -> recheck(config, series, row) -> disagreeing columns (scenarios.recheck)."""
assert tuple(RECHECKS) == SCENARIOS, "every scenario family needs its recheck"


def runner_for(scenario: str) -> Runner:
    """The runner of a scenario family (run.scenario)."""
    try:
        return RUNNERS[scenario]
    except KeyError:
        raise ConfigError("run.scenario", scenario, "must be one of " + ", ".join(RUNNERS)) from None
