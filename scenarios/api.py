"""The Python API: one run, or a sweep, exactly as the command line does them (the CLI only parses
and prints). `scenarios.run` and `scenarios.sweep` are these functions.

    import scenarios
    from scenarios.config import from_dict

    result = scenarios.run(from_dict({"scene": {"av_speed_mph": 60}}))
    result.summary["collision"], result.series.head()

    swept = scenarios.sweep("paper", "results/paper", jobs=2)
    swept.summary  # a DataFrame, one row per run; swept.failures, swept.paths
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover - types only
    import pandas as pd

    from scenarios.config import RunConfig
    from scenarios.family import RunResult
    from scenarios.sweeps.engine import SweepProgress
    from scenarios.sweeps.spec import SweepSpec


def check(config: RunConfig) -> None:
    """ConfigError for a configuration its family cannot run (before SUMO starts)."""
    from scenarios.config import resolve
    from scenarios.families import family_of

    family_of(config.run.scenario).check(resolve(config))


def run(
    config: RunConfig,
    cache_dir: Path | None = None,
    *,
    backend: str = "libsumo",
    trajectories: bool = False,
    **options: Any,
) -> RunResult:
    """Run one configuration of any family; its RunResult holds the summary row (a dict), the
    series (the paper: per step; density: its event table) and, with `trajectories`, every body's
    trajectory. ConfigError for a configuration its family cannot run; SumoError if SUMO fails.
    Nothing is written (`v2v-sim run` writes the result into a folder)."""
    from scenarios.config import resolve
    from scenarios.families import family_of

    family = family_of(config.run.scenario)
    config = resolve(config)  # a RunConfig built by hand gets its family's default tables
    family.check(config)
    return family.run(config, cache_dir, backend=backend, trajectories=trajectories, **options)


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep: its summary (one row per run, as summary.csv), the failed runs' rows, the
    files written (summary, manifest, report, figures), and how many runs ran now and how many
    came from the store."""

    out_dir: Path
    summary: pd.DataFrame
    failures: list[dict[str, Any]]
    paths: list[Path] = field(default_factory=list)
    ran: int = 0
    reused: int = 0

    @property
    def ok(self) -> bool:
        """Whether every run finished without error."""
        return not self.failures

    def __repr__(self) -> str:
        failed = f"{len(self.failures)} FAILED" if self.failures else "0 failed"
        return f"SweepResult({self.out_dir}: {len(self.summary)} runs, {failed})"


class SweepFailed(RuntimeError):
    """Runs of a sweep failed (raised by `sweep` unless raise_on_failure=False): the message says how
    many and the first's error; `.result` is the SweepResult, whose outputs were written."""

    def __init__(self, result: SweepResult) -> None:
        self.result = result
        first = result.failures[0]
        super().__init__(
            f"{len(result.failures)} of {len(result.summary)} runs failed (tracebacks in"
            f" {result.out_dir}/store); the first, {first['run_id']}: {first['error']}"
        )


def sweep(
    spec: SweepSpec | str | Path,
    out_dir: Path | str,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    retries: int = 0,
    trajectories: bool = False,
    backend: str = "libsumo",
    run_timeout_s: float | None = None,
    max_runs: int | None = None,
    progress: SweepProgress | None = None,
    announce: Callable[[str], None] | None = None,
    raise_on_failure: bool = True,
) -> SweepResult:
    """Run a sweep (a SweepSpec, a shipped sweep's name or a sweep FILE.toml) into out_dir, resuming
    from its store, then write summary.csv, manifest.json, the family's outputs and the report:
    what `v2v-sim sweep` does. ConfigError (before anything runs) for a bad spec, folder or run.

    Runs run in worker processes that do not run the caller's `__main__` again (loky's; Dask's own
    subprocesses with scheduler="local"), so this works at module level of a plain script, from
    `python -`, `python -c` and a notebook alike. A sweep in which runs failed raises SweepFailed
    once its outputs are written (its `.result` holds them); with raise_on_failure=False it returns
    the result, and `result.ok` / `result.failures` say so.
    """
    from analysis.io import check_out_dir, write_manifest
    from analysis.store import consolidate
    from scenarios.sweeps.engine import RUN_TIMEOUT_S, SweepProgress, default_jobs, run_many
    from scenarios.sweeps.report import report
    from scenarios.sweeps.spec import MAX_RUNS, SweepSpec, resolve_sweep
    from v2v_controller.validation import ConfigError

    spec = spec if isinstance(spec, SweepSpec) else resolve_sweep(str(spec))
    out = Path(out_dir)
    timeout_s = RUN_TIMEOUT_S if run_timeout_s is None else run_timeout_s
    if timeout_s <= 0:
        raise ConfigError("run_timeout_s", timeout_s, "must be > 0")
    spec.require_size(MAX_RUNS if max_runs is None else max_runs)
    check_out_dir(out)
    configs = spec.configs(MAX_RUNS if max_runs is None else max_runs)
    for config in configs:
        check(config)
    jobs = jobs or default_jobs()
    if announce is not None:
        where = f"Dask ({scheduler}, {jobs} workers)" if scheduler == "local" else scheduler
        announce(f"sweep {spec.name}: {len(configs)} runs on {where or f'{jobs} processes'} -> {out}")
    progress = progress or SweepProgress(quiet=True)
    rows = run_many(
        configs,
        out,
        jobs,
        progress=progress,
        backend=backend,
        force=force,
        retries=retries,
        scheduler=scheduler,
        trajectories=trajectories,
        run_timeout_s=timeout_s,
    )
    summary = consolidate(out, rows)
    base = spec.base
    write_manifest(
        out,
        {
            "command": "sweep",
            "sweep": spec.name,
            "description": spec.description,
            "grid": spec.grid_table(),
            "replications": spec.replications,
            "seed": base.run.seed,
            "base_config": base.to_dict(),
            "runs": {config.run_id(): config.to_dict() for config in configs},
        },
    )
    paths = report(out, outputs=True) if any(not row.get("error") for row in rows) else _outputs(out)
    result = SweepResult(
        out_dir=out,
        summary=summary,
        failures=[row for row in rows if row.get("error")],
        paths=paths,
        ran=progress.done,
        reused=progress.skipped,
    )
    if result.failures and raise_on_failure:
        raise SweepFailed(result)
    return result


def _outputs(out: Path) -> list[Path]:
    """A sweep with no finished run: its family's outputs (the paper's Table 2 lists the failures)."""
    from scenarios.sweeps.report import family_outputs

    return family_outputs(out)


def report(root: Path | str, progress: Callable[[str], None] | None = None) -> list[Path]:
    """Rebuild the report of a sweep folder, or of a folder of sweep folders (`v2v-sim report`)."""
    from scenarios.sweeps.report import report as write

    return write(Path(root), progress)


__all__ = ("SweepFailed", "SweepResult", "check", "report", "run", "sweep")
