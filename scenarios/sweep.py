"""Batch runs: a process-pool executor with fault isolation (sweep definitions: `sweep_spec`).

Each run is independent (its own SUMO, its own seeded Generator), so runs may execute in any order
on any worker and give the same rows; the summary is sorted before it is written.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from analysis.io import write_series
from analysis.summary import SUMMARY_COLUMNS
from scenarios.config import RunConfig
from v2v_controller.validation import ConfigError


def failed_row(config: RunConfig, error: BaseException) -> dict[str, Any]:
    """A summary row for a run that failed: its identity, NaN results and the error."""
    row: dict[str, Any] = dict.fromkeys(SUMMARY_COLUMNS, math.nan)
    row.update(
        run_id=config.run_id(),
        speed_mph=config.scene.av_speed_mph,
        strategy=config.run.strategy,
        latency_s=config.v2v.latency_s,
        latency_distribution=config.v2v.latency_distribution,
        loss_probability=config.v2v.loss_probability,
        seed=config.run.seed,
        collision=math.nan,
        error=f"{type(error).__name__}: {error}".replace("\n", " "),
    )
    return row


def execute_run(
    config: RunConfig, out_dir: Path, cache_dir: Path | None = None, **run_options: Any
) -> dict[str, Any]:
    """Run one configuration and write its series; never raises: a failure becomes its row.

    `run_options` go to `run_paper_scene` (backend, gui, observer).
    """
    # Imported here so that a worker process loads libsumo only when it runs.
    from scenarios.runner import run_paper_scene

    try:
        result = run_paper_scene(config, cache_dir, **run_options)
        write_series(out_dir, result.run_id, result.series)
        return result.summary
    except Exception as error:  # fault isolation: one bad run must not take the sweep down
        return failed_row(config, error)


def default_jobs() -> int:
    """The number of usable cores."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


ProgressCallback = Callable[[int, int, dict[str, Any], float], None]


def print_progress(done: int, total: int, row: dict[str, Any], elapsed_s: float) -> None:
    """One line per finished run on stderr, with the rate and an ETA."""
    status = (
        "FAILED " + str(row["error"])
        if row.get("error")
        else (f"collision={'yes' if row['collision'] else 'no'} first_ttc={row['first_ttc_s']:.3f}s")
    )
    rate = done / elapsed_s if elapsed_s > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else 0.0
    print(
        f"[{done}/{total}] {row['speed_mph']:g} mph {row['strategy']}: {status}"
        f"  ({elapsed_s:.1f} s, ETA {eta:.0f} s)",
        file=sys.stderr,
        flush=True,
    )


def run_many(
    configs: Sequence[RunConfig],
    out_dir: Path,
    jobs: int,
    cache_dir: Path | None = None,
    progress: ProgressCallback | None = None,
    backend: str = "libsumo",
) -> list[dict[str, Any]]:
    """Run every configuration (in `jobs` processes; in this process if jobs == 1) on `backend`."""
    if jobs < 1:
        raise ConfigError("--jobs", jobs, "must be an integer >= 1")
    ids = [c.run_id() for c in configs]
    if len(set(ids)) != len(ids):
        raise ConfigError("sweep", ids, "two runs have the same configuration")
    if configs:
        # Build the network once, before the workers start, so they do not all race to build it.
        from sumo_net import build_network

        build_network(configs[0].road, cache_dir)
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()
    if jobs == 1 or len(configs) <= 1:
        for config in configs:
            rows.append(execute_run(config, out_dir, cache_dir, backend=backend))
            if progress:
                progress(len(rows), len(configs), rows[-1], time.perf_counter() - start)
        return rows
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(configs)), mp_context=context) as pool:
        futures = {
            pool.submit(execute_run, config, out_dir, cache_dir, backend=backend): config
            for config in configs
        }
        for future in as_completed(futures):
            try:
                row = future.result()
            except Exception as error:  # the worker process itself died
                row = failed_row(futures[future], error)
            rows.append(row)
            if progress:
                progress(len(rows), len(configs), row, time.perf_counter() - start)
    return rows
