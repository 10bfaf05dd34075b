"""`v2v-sim bench`: the benchmark (scenarios.bench.measure) as a table and JSON."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from scenarios.cli.parsing import (
    EXIT_OK,
)
from v2v_controller.validation import ConfigError

NAME = "bench"


def add(commands: Any, argv: list[str]) -> None:
    """Add `bench` to the command parsers."""
    bench = commands.add_parser(
        "bench",
        help="measure steps/s against bare SUMO and TraCI, the scaling series and the sweep",
        epilog="example: v2v-sim bench --json bench.json",
    )
    bench.add_argument("--json", type=Path, help="also write the measurements to this JSON file")
    bench.add_argument(
        "--quick",
        action="store_true",
        help="a smoke check of every measurement, each cut short: about a minute on 2 cores"
        " (numbers mean little)",
    )
    bench.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


def handle(args: argparse.Namespace) -> int:
    from analysis.io import write_text_atomic
    from scenarios.bench.measure import BenchPlan, format_table, run_bench, to_json

    if args.json is not None and not args.json.parent.is_dir():
        raise ConfigError("--json", str(args.json), "its folder does not exist")
    plan = BenchPlan.quick() if args.quick else BenchPlan()
    started = time.perf_counter()

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"[{time.perf_counter() - started:6.1f} s] {message}", file=sys.stderr, flush=True)

    result = run_bench(plan, progress)
    print(format_table(result))
    if args.json is not None:
        write_text_atomic(args.json, to_json(result))
        print(f"wrote {args.json}")
    return EXIT_OK
