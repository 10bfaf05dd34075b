"""`v2v-sim size`: from a pilot density sweep, the replications its paired comparisons need."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from scenarios.cli.parsing import (
    EXIT_OK,
    number,
)
from v2v_controller.validation import ConfigError

NAME = "size"


def add(commands: Any, argv: list[str]) -> None:
    """Add `size` to the command parsers."""
    size = commands.add_parser(
        "size",
        help="from a pilot density sweep: the replications its paired comparisons need to be bounded",
        epilog="example: v2v-sim size results/density_power --width-pp 0.5",
    )
    size.add_argument("dir", type=Path, help="the pilot sweep's output folder (summary.csv, runs/)")
    size.add_argument(
        "--width-pp",
        type=number("--width-pp"),
        default=0.5,
        help="the widest valid 95 %% interval of a paired difference to accept (percentage points)",
    )


def handle(args: argparse.Namespace) -> int:
    from scenarios.density.sizing import format_sizes, plan_sizes

    if not (0.0 < args.width_pp < 100.0):
        raise ConfigError("--width-pp", str(args.width_pp), "must be in (0, 100) percentage points")
    if not (args.dir / "summary.csv").is_file():
        raise ConfigError("dir", str(args.dir), "holds no summary.csv")
    try:
        rows = plan_sizes(args.dir, args.width_pp / 100.0)
    except ValueError as error:
        raise ConfigError("dir", str(args.dir), str(error)) from None
    if not rows:
        raise ConfigError("dir", str(args.dir), "has no paired comparison (two strategies on shared seeds)")
    print(format_sizes(rows, args.width_pp / 100.0))
    return EXIT_OK
