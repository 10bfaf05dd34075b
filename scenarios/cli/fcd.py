"""`v2v-sim fcd`: a saved run's trajectories as SUMO FCD XML."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from scenarios.cli.parsing import (
    EXIT_OK,
    check_run_id,
)
from v2v_controller.validation import ConfigError

NAME = "fcd"


def add(commands: Any, argv: list[str]) -> None:
    """Add `fcd` to the command parsers."""
    fcd = commands.add_parser(
        "fcd",
        help="one saved run's trajectories as SUMO FCD XML (what sumo --fcd-output writes)",
        epilog="example: v2v-sim fcd results/one 60mph_no_v2v_XXXXXXXX --out fcd.xml",
    )
    fcd.add_argument("dir", type=Path, help="an output folder of run or sweep")
    fcd.add_argument("run_id", help="the run's id (summary.csv, column run_id); its trajectories are needed")
    fcd.add_argument("-o", "--out", type=Path, help="output file (default: DIR/<run_id>.fcd.xml)")


def handle(args: argparse.Namespace) -> int:
    from analysis.io import trajectories_path, write_text_atomic
    from scenarios.trajectories import fcd_xml

    check_run_id(args.run_id)
    source = trajectories_path(args.dir, args.run_id)
    if not source.is_file():
        raise ConfigError(
            "run_id", args.run_id, f"has no trajectories in {args.dir} (run it with --trajectories)"
        )
    import pandas as pd

    out = args.out if args.out is not None else args.dir / f"{args.run_id}.fcd.xml"
    write_text_atomic(out, fcd_xml(pd.read_parquet(source)))
    print(f"wrote {out}")
    return EXIT_OK
