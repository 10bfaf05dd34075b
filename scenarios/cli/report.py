"""`v2v-sim report`: the report of saved sweep folders (report.md, report.html, figures)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from scenarios.cli.parsing import (
    EXIT_OK,
)
from v2v_controller.validation import ConfigError

NAME = "report"


def add(commands: Any, argv: list[str]) -> None:
    """Add `report` to the command parsers."""
    report = commands.add_parser(
        "report",
        help="write report.md and report.html (figures embedded) with the findings of saved sweeps;"
        " for the paper's grid also table2.md and its figures",
        epilog="example: v2v-sim report results/paper",
    )
    report.add_argument(
        "dir", type=Path, help="an output folder of run or sweep, or a folder holding several sweep folders"
    )
    report.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


def handle(args: argparse.Namespace) -> int:
    from analysis.report import find_sweeps
    from scenarios.api import report

    if not args.dir.is_dir() or not find_sweeps(args.dir):
        raise ConfigError("dir", str(args.dir), "holds no summary.csv, neither itself nor in a subfolder")
    for path in report(args.dir, None if args.quiet else lambda line: print(line, file=sys.stderr)):
        print(f"wrote {path}")
    return EXIT_OK
