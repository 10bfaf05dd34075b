"""`v2v-sim run`: one run of any family into a folder (its series, trajectories, summary row)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from scenarios.cli.parsing import (
    EXIT_FAILED,
    EXIT_OK,
    common,
    config_from,
    number,
)
from v2v_controller.strategy import STRATEGIES
from v2v_controller.validation import ConfigError

NAME = "run"


def add(commands: Any, argv: list[str]) -> None:
    """Add `run` to the command parsers."""
    run = commands.add_parser(
        "run",
        help="run one scenario and write its series, trajectories and summary row",
        epilog="example: v2v-sim run --speed-mph 60 --strategy no_v2v --out results/one",
    )
    run.add_argument("--speed-mph", type=number("--speed-mph"), required=True, help="AV speed (mph)")
    run.add_argument("--strategy", required=True, help="one of: " + ", ".join(STRATEGIES))
    run.add_argument(
        "--gui", action="store_true", help="watch the run in sumo-gui (TraCI) with what the AV knows drawn"
    )
    run.add_argument(
        "--gui-delay-ms", type=number("--gui-delay-ms"), default=20.0, help="sumo-gui delay per step (ms)"
    )
    run.add_argument(
        "--no-trajectories",
        action="store_true",
        help="do not write runs/<run_id>.trajectories.parquet (every body, every step)",
    )
    run.add_argument(
        "--force", action="store_true", help="replace a different run the output folder already holds"
    )
    common(run)


def _gui_options(args: argparse.Namespace) -> dict[str, Any]:
    """Backend, sumo-gui settings and the overlay that draws what the AV knows."""
    from scenarios.sumo.adapter import GuiOptions, require_display
    from scenarios.sumo.gui import GuiOverlay

    require_display()
    return {"backend": "traci", "gui": GuiOptions(delay_ms=args.gui_delay_ms), "observer": GuiOverlay()}


def _refuse_other_run(out_dir: Path, run_id: str, force: bool) -> None:
    """`run` keeps its folder consistent: one run, its summary row and its files in runs/. A folder
    holding another run is refused; with --force that run's files are removed first. A sweep's
    folder (store/) is always refused: its summary belongs to the sweep.
    """
    import csv

    from analysis.io import RUNS_DIR, SUMMARY_FILE
    from analysis.store import STORE_DIR

    if (out_dir / STORE_DIR).is_dir():
        raise ConfigError("--out", str(out_dir), "holds a sweep (store/); run into another folder")
    runs = out_dir / RUNS_DIR
    files = (
        sorted(p for p in runs.glob("*.parquet") if p.name.split(".", 1)[0] != run_id)
        if runs.is_dir()
        else []
    )
    listed: set[str] = set()
    if (out_dir / SUMMARY_FILE).is_file():
        with open(out_dir / SUMMARY_FILE, newline="", errors="replace") as file:
            listed = {row.get("run_id") or "" for row in csv.DictReader(file)} - {run_id}
    others = sorted({p.name.split(".", 1)[0] for p in files} | listed)
    if not others:
        return  # empty, or the same run again (it replaces itself)
    if not force:
        raise ConfigError(
            "--out",
            str(out_dir),
            f"holds another run ({others[0]}); use another folder, or --force to replace it",
        )
    for path in files:
        path.unlink()


def handle(args: argparse.Namespace) -> int:
    from analysis.io import check_out_dir, write_manifest, write_summary
    from scenarios.api import check
    from scenarios.families import family_of
    from scenarios.sweeps.engine import execute_run, sumo_notice

    config = config_from(args)
    # Validate the scene and the folder before starting SUMO, so a bad combination is a usage error.
    check(config)
    check_out_dir(args.out)
    _refuse_other_run(args.out, config.run_id(), args.force)
    if args.gui_delay_ms < 0:
        raise ConfigError("--gui-delay-ms", args.gui_delay_ms, "must be >= 0")
    if args.gui and args.backend == "libsumo":
        raise ConfigError(
            "--backend", "libsumo", "sumo-gui runs only through TraCI: drop --backend or use traci"
        )
    if args.gui and not family_of(config.run.scenario).gui:
        raise ConfigError(
            "--gui", config.run.scenario, "this scenario family is not drawn in sumo-gui (run.scenario)"
        )
    run_options: dict[str, Any] = {
        "backend": args.backend or "libsumo",
        "trajectories": not args.no_trajectories,
    }
    if args.gui:
        run_options.update(_gui_options(args))
    started = time.perf_counter()
    row = execute_run(config, args.out, **run_options)
    write_summary(args.out, [row])
    write_manifest(
        args.out, {"command": "run", "seed": config.run.seed, "runs": {row["run_id"]: config.to_dict()}}
    )
    if row.get("error"):
        print(f"v2v-sim: run {row['run_id']} failed: {row['error']}", file=sys.stderr)
        return EXIT_FAILED
    notice = sumo_notice(row)
    if notice:
        print(notice, file=sys.stderr)
    if not args.quiet:
        print(f"{family_of(config.run.scenario).run_line(row)} ({time.perf_counter() - started:.1f} s)")
        print(f"wrote {args.out}")
    return EXIT_OK
