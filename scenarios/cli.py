"""`v2v-sim`: run one scenario, sweep speeds, rebuild reports.

Every invalid input exits with code 2 and one line naming the field and the value. A run that fails
inside SUMO is reported with its error; a sweep finishes its other runs and exits 1.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from v2v_controller.strategy import STRATEGIES
from v2v_controller.validation import ConfigError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of a usage block."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _number(field: str) -> Any:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must be a number)") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must be a finite number)")
        return value

    return parse


def _int_at_least(field: str, minimum: int) -> Any:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{field}: invalid value {text!r} (must be an integer)"
            ) from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must be >= {minimum})")
        return value

    return parse


def parse_speeds(text: str) -> list[float]:
    """'10:70:5' (start:stop:step, inclusive) or '10,25,45' -> speeds in mph."""
    field = "--speeds"
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if step <= 0 or stop < start:
                raise ConfigError(field, text, "needs start <= stop and step > 0")
            count = math.floor((stop - start) / step + 1e-9) + 1
            speeds = [round(start + i * step, 9) for i in range(count)]
        else:
            speeds = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ConfigError(field, text, "must be start:stop:step or a comma-separated list of mph") from None
    if not speeds or any(not math.isfinite(s) or s <= 0 for s in speeds):
        raise ConfigError(field, text, "speeds must be positive numbers")
    if len(set(speeds)) != len(speeds):
        raise ConfigError(field, text, "lists a speed twice")
    return speeds


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="v2v-sim", description=__doc__.splitlines()[0] if __doc__ else None)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(sub: argparse.ArgumentParser, out_required: bool = True) -> None:
        sub.add_argument("--config", type=Path, help="TOML file with [run], [scene], [v2v], ... tables")
        sub.add_argument("--latency-s", type=_number("--latency-s"), help="V2V latency (s)")
        sub.add_argument("--loss", type=_number("--loss"), help="V2V message loss probability [0, 1]")
        sub.add_argument("--seed", type=_number("--seed"), help="seed of the run's random generator")
        sub.add_argument("--out", type=Path, required=out_required, help="output folder")
        sub.add_argument("--quiet", action="store_true", help="no progress lines")
        sub.add_argument(
            "--backend",
            choices=("libsumo", "traci"),
            help="libsumo (default: SUMO in this process) or traci (SUMO over a socket); same results",
        )

    run = commands.add_parser("run", help="run one scenario")
    run.add_argument("--speed-mph", type=_number("--speed-mph"), required=True, help="AV speed (mph)")
    run.add_argument("--strategy", required=True, help="one of: " + ", ".join(STRATEGIES))
    run.add_argument(
        "--gui", action="store_true", help="watch the run in sumo-gui (TraCI) with what the AV knows drawn"
    )
    run.add_argument(
        "--gui-delay-ms", type=_number("--gui-delay-ms"), default=20.0, help="sumo-gui delay per step (ms)"
    )
    run.add_argument(
        "--no-trajectories",
        action="store_true",
        help="do not write runs/<run_id>.trajectories.parquet (every body, every step)",
    )
    common(run)

    sweep = commands.add_parser(
        "sweep", help="run a sweep: a shipped one by name (paper) or a definition file"
    )
    sweep.add_argument("name", help="a shipped sweep (paper) or a sweep definition FILE.toml")
    sweep.add_argument(
        "--speeds",
        help="replace the grid's speeds (mph): start:stop:step (inclusive) or a list, e.g. 10:70:5",
    )
    sweep.add_argument("--jobs", type=_int_at_least("--jobs", 1), help="worker processes (default: cores)")
    sweep.add_argument("--dry-run", action="store_true", help="list the runs and their count; run nothing")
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
        type=_int_at_least("--retries", 0),
        default=0,
        help="run a failed run again up to N times",
    )
    common(sweep, out_required=False)

    report = commands.add_parser(
        "report",
        help="write report.md and report.html (figures embedded) with the findings of saved sweeps;"
        " for the paper's grid also table2.md and its figures",
    )
    report.add_argument(
        "dir", type=Path, help="an output folder of run or sweep, or a folder holding several sweep folders"
    )
    report.add_argument("--quiet", action="store_true", help="no progress lines")

    bench = commands.add_parser(
        "bench", help="measure steps/s against bare SUMO and TraCI, the scaling series and the sweep"
    )
    bench.add_argument("--json", type=Path, help="also write the measurements to this JSON file")
    bench.add_argument("--quick", action="store_true", help="a few-second smoke check (numbers mean little)")
    bench.add_argument("--quiet", action="store_true", help="no progress lines")

    animate = commands.add_parser(
        "animate",
        help="a top-down replay of one saved run (GIF or MP4), or of one encounter of a density run",
    )
    animate.add_argument("dir", type=Path, help="an output folder of run or sweep")
    animate.add_argument("run_id", help="the run's id (summary.csv, column run_id)")
    animate.add_argument(
        "--encounter",
        help="a density run's encounter, AV_ID:PEDESTRIAN_ID (its event table's encounter rows); needs the"
        " run's trajectories",
    )
    animate.add_argument("--out", type=Path, help="output file, .gif or .mp4 (default: DIR/<run_id>.gif)")
    animate.add_argument("--start-s", type=_number("--start-s"), help="first instant shown (s)")
    animate.add_argument("--end-s", type=_number("--end-s"), help="last instant shown (s)")
    animate.add_argument("--fps", type=_int_at_least("--fps", 1), default=25, help="frames per second")
    animate.add_argument(
        "--frame-step", type=_int_at_least("--frame-step", 1), default=2, help="simulation steps per frame"
    )
    animate.add_argument("--quiet", action="store_true", help="no progress lines")
    return parser


def _config_from(args: argparse.Namespace, base: Any = None) -> Any:
    from scenarios.config import RunConfig, apply_overrides, load_config

    base = base if base is not None else RunConfig()
    config = load_config(args.config, base) if args.config is not None else base
    overrides: dict[str, dict[str, Any]] = {}
    if args.latency_s is not None:
        overrides.setdefault("v2v", {})["latency_s"] = args.latency_s
    if args.loss is not None:
        overrides.setdefault("v2v", {})["loss_probability"] = args.loss
    if args.seed is not None:
        if not float(args.seed).is_integer():
            raise ConfigError("--seed", args.seed, "must be an integer >= 0")
        overrides.setdefault("run", {})["seed"] = int(args.seed)
    if getattr(args, "speed_mph", None) is not None:
        overrides.setdefault("scene", {})["av_speed_mph"] = args.speed_mph
    if getattr(args, "strategy", None) is not None:
        overrides.setdefault("run", {})["strategy"] = args.strategy
    return apply_overrides(config, overrides, "command line")


def _run(args: argparse.Namespace) -> int:
    from analysis.io import write_manifest, write_summary
    from scenarios.sweep import execute_run

    config = _config_from(args)
    # Validate the scene before starting SUMO, so a bad combination is a usage error.
    _check_scene(config)
    if args.gui_delay_ms < 0:
        raise ConfigError("--gui-delay-ms", args.gui_delay_ms, "must be >= 0")
    if args.gui and args.backend == "libsumo":
        raise ConfigError(
            "--backend", "libsumo", "sumo-gui runs only through TraCI: drop --backend or use traci"
        )
    if args.gui and config.run.scenario != "paper":
        raise ConfigError("--gui", config.run.scenario, "sumo-gui draws the paper scene only (run.scenario)")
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
    if not args.quiet and config.run.scenario == "density":
        print(
            f"{row['run_id']}: {row['pedestrians']} pedestrians, {row['avs_seen']} AVs,"
            f" {row['encounters']} encounters, {row['collisions']} collisions,"
            f" {row['braking_avs']} braking AVs, {row['rear_end_conflicts']} rear-end conflicts"
            f" ({time.perf_counter() - started:.1f} s)"
        )
        print(f"wrote {args.out}")
    elif not args.quiet:
        print(
            f"{row['run_id']}: detected {row['detected_time_s']:.2f} s ({row['detected_source']}), "
            f"first TTC {row['first_ttc_s']:.3f} s, collision {'YES' if row['collision'] else 'NO'}, "
            f"peak pressure {row['max_pressure_bar']:.1f} bar ({time.perf_counter() - started:.1f} s)"
        )
        print(f"wrote {args.out}")
    return EXIT_OK


def _gui_options(args: argparse.Namespace) -> dict[str, Any]:
    """Backend, sumo-gui settings and the overlay that draws what the AV knows."""
    from scenarios.gui_overlay import GuiOverlay
    from scenarios.sumo_adapter import GuiOptions, require_display

    require_display()
    return {"backend": "traci", "gui": GuiOptions(delay_ms=args.gui_delay_ms), "observer": GuiOverlay()}


def _check_scene(config: Any) -> None:
    from scenarios.paper import paper_timeline
    from sumo_net import build_network, read_geometry

    fastest_mps = config.scene.av_speed_mps * max(1.0, config.scene.transmitter_speed_factor)
    if fastest_mps > config.road.speed_limit_mps + 1e-9:
        raise ConfigError(
            "scene.av_speed_mph",
            config.scene.av_speed_mph,
            f"cars would exceed road.speed_limit_mps = {config.road.speed_limit_mps:g}; SUMO refuses",
        )
    if config.run.scenario == "paper":
        paper_timeline(config, read_geometry(build_network(config.road)))
    else:
        from scenarios.density import require_insertable

        require_insertable(config.density, config.scene.av_speed_mps)


def _sweep(args: argparse.Namespace) -> int:
    from analysis.io import write_manifest
    from analysis.report import build_report
    from analysis.store import consolidate
    from scenarios.sweep import SweepProgress, default_jobs, run_many
    from scenarios.sweep_spec import resolve_sweep

    spec = resolve_sweep(args.name)
    # The definition's base, then --config, then the command line's options.
    spec = spec.with_base(_config_from(args, spec.base))
    if args.speeds:
        spec = spec.with_values("scene.av_speed_mph", tuple(parse_speeds(args.speeds)))
    configs = spec.configs()
    if args.dry_run:
        for point, config in zip(spec.points(), configs, strict=True):
            values = "  ".join(f"{key}={value}" for key, value in point.items())
            print(f"{config.run_id()}  {values}  seed={config.run.seed}")
        print(f"{len(configs)} runs")
        return EXIT_OK
    if args.out is None:
        raise ConfigError("--out", None, "an output folder is required (or --dry-run)")
    for config in configs:
        _check_scene(config)
    base = spec.base
    jobs = args.jobs or default_jobs()
    started = time.perf_counter()
    if not args.quiet:
        where = f"Dask ({args.scheduler}, {jobs} workers)" if args.scheduler == "local" else args.scheduler
        where = where or f"{jobs} processes"
        print(f"sweep {spec.name}: {len(configs)} runs on {where} -> {args.out}", file=sys.stderr)
    progress = SweepProgress(quiet=args.quiet)
    rows = run_many(
        configs,
        args.out,
        jobs,
        progress=progress,
        backend=args.backend or "libsumo",
        force=args.force,
        retries=args.retries,
        scheduler=args.scheduler,
        trajectories=args.trajectories,
    )
    consolidate(args.out, rows)
    write_manifest(
        args.out,
        {
            "command": "sweep",
            "sweep": spec.name,
            "description": spec.description,
            "grid": {key: list(values) for key, values in spec.grid},
            "replications": spec.replications,
            "seed": base.run.seed,
            "base_config": base.to_dict(),
            "runs": {config.run_id(): config.to_dict() for config in configs},
        },
    )
    written = build_report(args.out)
    if any(not row.get("error") for row in rows):
        from analysis.findings import write_findings

        written += write_findings(args.out)
    failed = [row for row in rows if row.get("error")]
    if not args.quiet:
        print(
            f"{len(rows)} runs: {progress.done} run now, {progress.skipped} already in the store,"
            f" {len(failed)} failed, in {time.perf_counter() - started:.1f} s"
        )
        for path in written:
            print(f"wrote {path}")
    for row in failed:
        print(f"v2v-sim: run {row['run_id']} failed: {row['error']}", file=sys.stderr)
    if failed:
        print(
            f"v2v-sim: {len(failed)} of {len(rows)} runs failed (tracebacks in {args.out}/store)",
            file=sys.stderr,
        )
    return EXIT_FAILED if failed else EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from analysis.findings import find_sweeps, write_findings
    from analysis.report import build_report

    if not args.dir.is_dir() or not find_sweeps(args.dir):
        raise ConfigError("dir", str(args.dir), "holds no summary.csv, neither itself nor in a subfolder")
    written = build_report(args.dir) if (args.dir / "summary.csv").is_file() else []
    written += write_findings(args.dir, None if args.quiet else lambda line: print(line, file=sys.stderr))
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


def _bench(args: argparse.Namespace) -> int:
    from analysis.io import write_text_atomic
    from scenarios.bench import BenchPlan, format_table, run_bench, to_json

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


def _animate(args: argparse.Namespace) -> int:
    from analysis.animation import animate_run
    from analysis.encounter_replay import animate_encounter, run_scenario

    def progress(done: int, total: int) -> None:
        if not args.quiet and (done == total or done % 50 == 0):
            print(f"frame {done}/{total}", file=sys.stderr, flush=True)

    options: dict[str, Any] = dict(
        fps=args.fps, start_s=args.start_s, end_s=args.end_s, frame_step=args.frame_step, progress=progress
    )
    if args.encounter is not None or run_scenario(args.dir, args.run_id) == "density":
        name = (
            f"{args.run_id}_{args.encounter.replace(':', '_')}.gif"
            if args.encounter
            else f"{args.run_id}.gif"
        )
        out = args.out if args.out is not None else args.dir / name
        path = animate_encounter(args.dir, args.run_id, args.encounter, out, **options)
    else:
        out = args.out if args.out is not None else args.dir / f"{args.run_id}.gif"
        path = animate_run(args.dir, args.run_id, out, **options)
    print(f"wrote {path}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `v2v-sim` console script; returns the exit code."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        return int(exit_.code) if isinstance(exit_.code, int) else EXIT_USAGE
    handlers = {"run": _run, "sweep": _sweep, "report": _report, "bench": _bench, "animate": _animate}
    try:
        return handlers[args.command](args)
    except ConfigError as error:
        print(f"v2v-sim: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("v2v-sim: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a last guard: one line, never a traceback
        print(f"v2v-sim: failed: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    raise SystemExit(main())
