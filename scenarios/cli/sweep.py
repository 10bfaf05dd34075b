"""`v2v-sim sweep`: a shipped sweep or a definition file, run, stored, summarised and reported."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Any

from scenarios.cli.parsing import (
    EXIT_FAILED,
    EXIT_OK,
    RawEpilogFormatter,
    common,
    config_from,
    int_at_least,
    number,
)
from v2v_controller.validation import ConfigError

NAME = "sweep"


def add(commands: Any, argv: list[str]) -> None:
    """Add `sweep` to the command parsers."""
    sweep = commands.add_parser(
        "sweep",
        help="run a sweep: a shipped one by name (paper) or a definition file",
        # The shipped sweeps are read only when sweep's help is asked for.
        epilog="example: v2v-sim sweep paper --out results/paper --jobs 2"
        + ("\n\n" + shipped_sweeps_text() if {"-h", "--help"} & set(argv) else ""),
        formatter_class=RawEpilogFormatter,
    )
    sweep.add_argument("name", help="a shipped sweep (paper) or a sweep definition FILE.toml")
    sweep.add_argument(
        "--speeds",
        help="replace the grid's speeds (mph): start:stop:step (inclusive) or a list, e.g. 10:70:5",
    )
    sweep.add_argument(
        "-j", "--jobs", type=int_at_least("--jobs", 1), help="worker processes (default: cores)"
    )
    sweep.add_argument("--dry-run", action="store_true", help="list the runs and their count; run nothing")
    sweep.add_argument(
        "--max-runs",
        type=int_at_least("--max-runs", 1),
        default=None,
        help="refuse a sweep of more runs than this (default 1,000,000)",
    )
    sweep.add_argument(
        "--run-timeout-s",
        type=number("--run-timeout-s"),
        default=None,
        help="a run still going after this long is recorded as failed and its worker replaced"
        " (default 3600; the longest shipped run takes about a minute)",
    )
    sweep.add_argument(
        "--scheduler",
        help="run on Dask distributed: tcp://HOST:PORT of a running scheduler, or local (a LocalCluster"
        " of --jobs single-threaded workers)",
    )
    sweep.add_argument(
        "--force", action="store_true", help="run again the runs the output folder already holds"
    )
    sweep.add_argument(
        "--trajectories",
        action="store_true",
        help="also write every run's runs/<run_id>.trajectories.parquet (every body, every step)",
    )
    sweep.add_argument(
        "--retries",
        type=int_at_least("--retries", 0),
        default=0,
        help="run a failed run again up to N times",
    )
    common(sweep, out_required=False)


NOTICES_SHOWN = 10
"""A sweep names at most this many runs in which SUMO dropped or teleported bodies, then counts them."""


def shipped_sweeps_text() -> str:
    """The shipped sweeps and their descriptions, for `sweep --help`."""
    from scenarios.sweeps.spec import builtin_sweeps

    return "shipped sweeps:\n" + "\n".join(f"  {n:22s} {t}" for n, t in builtin_sweeps().items())


def parse_speeds(text: str, max_count: int = 1_000_000) -> list[float]:
    """'10:70:5' (start:stop:step, inclusive) or '10,25,45' -> speeds in mph; at most `max_count`
    of them (counted before they are listed).
    """
    from scenarios.cli.ranges import parse_values

    field = "--speeds"
    speeds = parse_values(text, field, "speeds", "mph", max_count)
    if not speeds or any(not math.isfinite(s) or s <= 0 for s in speeds):
        raise ConfigError(field, text, "speeds must be positive numbers")
    if len(set(speeds)) != len(speeds):
        raise ConfigError(field, text, "lists a speed twice")
    return speeds


# Command-line options and the configuration key each sets (a sweep's grid may set the same key).
_OPTION_KEYS = {"latency_s": "v2v.latency_s", "loss": "v2v.loss_probability", "seed": "run.seed"}


def _refuse_overridden(args: argparse.Namespace, spec: Any, tables: dict[str, Any] | None) -> None:
    """An option (or a key of --config's `tables`) that the sweep's grid sets would be silently
    ignored: refuse."""
    grid_keys = set(spec.grid_table())
    for option, key in _OPTION_KEYS.items():
        if getattr(args, option) is not None and key in grid_keys:
            flag = "--" + option.replace("_", "-")
            raise ConfigError(
                flag, getattr(args, option), f"the sweep's grid sets {key}; drop the option or edit the grid"
            )
    if tables is not None:
        for table, values in tables.items():
            for name in values if isinstance(values, dict) else ():
                if f"{table}.{name}" in grid_keys:
                    raise ConfigError(
                        "--config",
                        str(args.config),
                        f"sets {table}.{name}, which the sweep's grid sets; drop it or edit the grid",
                    )
    if args.jobs is not None and args.scheduler not in (None, "local"):
        raise ConfigError(
            "--jobs",
            args.jobs,
            f"the workers of {args.scheduler} are the scheduler's; --jobs applies to processes and"
            " --scheduler local",
        )


def _dry_run(spec: Any) -> int:
    """List the runs as they are made (the first lines come at once, whatever the size)."""
    count = 0
    try:
        for point, config in spec.iter_configs():
            values = "  ".join(f"{key}={value}" for key, value in point.items())
            print(f"{config.run_id()}  {values}  seed={config.run.seed}")
            count += 1
        print(f"{count} runs")
        sys.stdout.flush()
    except BrokenPipeError:  # `| head`: the reader has seen enough
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return EXIT_OK


def handle(args: argparse.Namespace) -> int:
    from scenarios.api import sweep
    from scenarios.config import read_toml
    from scenarios.sweeps.engine import SweepProgress, sumo_notice
    from scenarios.sweeps.spec import MAX_RUNS, resolve_sweep

    spec = resolve_sweep(args.name)
    tables = read_toml(args.config, "--config") if args.config is not None else None
    _refuse_overridden(args, spec, tables)
    max_runs = args.max_runs if args.max_runs is not None else MAX_RUNS
    # The definition's base, then --config, then the command line's options.
    spec = spec.with_base(config_from(args, spec.base, tables))
    if args.speeds is not None:
        spec = spec.with_values("scene.av_speed_mph", tuple(parse_speeds(args.speeds, max_runs)))
    spec.require_size(max_runs)
    if args.dry_run:
        return _dry_run(spec)
    if args.out is None:
        raise ConfigError("--out", None, "an output folder is required (or --dry-run)")
    if args.run_timeout_s is not None and args.run_timeout_s <= 0:
        raise ConfigError("--run-timeout-s", args.run_timeout_s, "must be > 0")
    started = time.perf_counter()
    progress = SweepProgress(quiet=args.quiet)
    result = sweep(
        spec,
        args.out,
        jobs=args.jobs,
        scheduler=args.scheduler,
        force=args.force,
        retries=args.retries,
        trajectories=args.trajectories,
        backend=args.backend or "libsumo",
        run_timeout_s=args.run_timeout_s,
        max_runs=max_runs,
        progress=progress,
        announce=None if args.quiet else lambda line: print(line, file=sys.stderr),
        raise_on_failure=False,  # said below, run by run, and in the exit code
    )
    failed = result.failures
    runs = len(result.summary)
    if not args.quiet:
        print(
            f"{runs} runs: {result.ran} run now, {result.reused} already in the store,"
            f" {len(failed)} failed, in {time.perf_counter() - started:.1f} s"
        )
        for path in result.paths:
            print(f"wrote {path}")
    notices = [n for row in result.summary.to_dict("records") if (n := sumo_notice(row))]
    for notice in notices[:NOTICES_SHOWN]:
        print(notice, file=sys.stderr)
    if len(notices) > NOTICES_SHOWN:
        print(
            f"v2v-sim: SUMO dropped or teleported bodies in {len(notices)} runs in all (summary.csv:"
            " sumo_dropped, sumo_teleported)",
            file=sys.stderr,
        )
    for row in failed:
        print(f"v2v-sim: run {row['run_id']} failed: {row['error']}", file=sys.stderr)
    if failed:
        print(
            f"v2v-sim: {len(failed)} of {runs} runs failed (tracebacks in {args.out}/store)",
            file=sys.stderr,
        )
    return EXIT_FAILED if failed else EXIT_OK
