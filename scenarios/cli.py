"""`v2v-sim`: run one scenario, sweep speeds, rebuild reports.

Every invalid input exits with code 2 and one line naming the field and the value. A run that fails
inside SUMO is reported with its error; a sweep finishes its other runs and exits 1.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from scenarios.interrupts import clear_stop, request_stop
from v2v_controller.strategy import STRATEGIES
from v2v_controller.validation import SEED_MAX, ConfigError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
NOTICES_SHOWN = 10
"""A sweep names at most this many runs in which SUMO dropped or teleported bodies, then counts them."""
EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM  # 130, 143: the shells' codes


class Terminated(BaseException):
    """SIGTERM arrived (timeout, a batch scheduler, kill): unwind like Ctrl-C, ending the workers."""


class _Formatter(argparse.HelpFormatter):
    """Help that shows an option's default where it has a real one (not None, not a flag's False)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in text:
            text += " (default: %(default)s)"
        return text


class _RawEpilogFormatter(_Formatter):
    """Keeps the epilog's lines (the list of shipped sweeps)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "".join(indent + line for line in text.splitlines(keepends=True))


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of a usage block."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", _Formatter)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        self._given = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> NoReturn:
        # argparse names a missing required option before an unknown one: a mistyped option
        # (--stratgy) would read as "--strategy required". Name the mistyped one first.
        typo = self._mistyped() if message.startswith("the following arguments are required") else None
        print(f"{self.prog}: error: {typo or message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)

    def _mistyped(self) -> str | None:
        """'unrecognized argument --x' (with the nearest option, if one is close) for the first
        option given that this parser does not know."""
        from v2v_controller.validation import nearest

        known = [o for o in self._option_string_actions if o.startswith("--")]
        for token in getattr(self, "_given", []):
            name = token.split("=", 1)[0]
            if not name.startswith("--") or any(o.startswith(name) for o in known):
                continue
            near = nearest(name, known)
            return f"unrecognized argument {name}" + (f"; did you mean {near}?" if near else "")
        return None


def _shipped_sweeps_text() -> str:
    """The shipped sweeps and their descriptions, for `sweep --help`."""
    from scenarios.sweep_spec import builtin_sweeps

    return "shipped sweeps:\n" + "\n".join(f"  {n:22s} {t}" for n, t in builtin_sweeps().items())


def _version() -> str:
    from analysis.version import package_version

    return package_version()


def _number(field: str) -> Any:
    def parse(text: str) -> float:
        # (also checked by _join_signed_values: "-inf" after an option must reach this parser)
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must be a number)") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must be a finite number)")
        return value

    return parse


def _int_at_least(field: str, minimum: int, maximum: int | None = None) -> Any:
    def parse(text: str) -> int:
        # int(), never float(): a seed such as 9007199254740993 must not lose its last digit.
        try:
            value = int(text.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{field}: invalid value {text!r} (must be an integer)"
            ) from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must be >= {minimum})")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must be <= {maximum})")
        return value

    return parse


def _folder(field: str) -> Any:
    def parse(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must name a folder)")
        return Path(text)

    return parse


def _join_signed_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """`--speed-mph -inf` as `--speed-mph=-inf`: argparse takes a value that starts with '-' and is
    not a plain negative number for an option, and fails without naming it; joined, the option's
    own check names the value.
    """
    takes_value = set()
    stack = [parser]
    while stack:
        current = stack.pop()
        for action in current._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
            elif action.option_strings and action.nargs is None:
                takes_value.update(action.option_strings)
    joined: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        if token in takes_value and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            try:
                float(argv[i + 1])
            except ValueError:
                pass
            else:
                joined.append(f"{token}={argv[i + 1]}")
                i += 2
                continue
        joined.append(token)
        i += 1
    return joined


def parse_speeds(text: str, max_count: int = 1_000_000) -> list[float]:
    """'10:70:5' (start:stop:step, inclusive) or '10,25,45' -> speeds in mph; at most `max_count`
    of them (counted before they are listed).
    """
    from scenarios.ranges import parse_values

    field = "--speeds"
    speeds = parse_values(text, field, "speeds", "mph", max_count)
    if not speeds or any(not math.isfinite(s) or s <= 0 for s in speeds):
        raise ConfigError(field, text, "speeds must be positive numbers")
    if len(set(speeds)) != len(speeds):
        raise ConfigError(field, text, "lists a speed twice")
    return speeds


def _parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    parser = _Parser(
        prog="v2v-sim",
        description=__doc__.splitlines()[0] if __doc__ else None,
        epilog="example: v2v-sim sweep paper --out results/paper; `v2v-sim COMMAND --help` for each"
        " command; also runs as `python -m scenarios`",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true", help="print the traceback of an unexpected failure")
    commands = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    def configuration(sub: argparse.ArgumentParser) -> None:
        """The options _config_from reads (besides a command's own --speed-mph and --strategy)."""
        sub.add_argument("--config", type=Path, help="TOML file with [run], [scene], [v2v], ... tables")
        sub.add_argument("--latency-s", type=_number("--latency-s"), help="V2V latency (s)")
        sub.add_argument("--loss", type=_number("--loss"), help="V2V message loss probability [0, 1]")
        sub.add_argument(
            "--seed",
            type=_int_at_least("--seed", 0, SEED_MAX),
            help="seed of the run's random generator: an integer in [0, 2^63 - 1]",
        )

    def common(sub: argparse.ArgumentParser, out_required: bool = True) -> None:
        configuration(sub)
        sub.add_argument("-o", "--out", type=_folder("--out"), required=out_required, help="output folder")
        sub.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
        sub.add_argument(
            "--backend",
            choices=("libsumo", "traci"),
            help="libsumo (default: SUMO in this process) or traci (SUMO over a socket); same results",
        )

    run = commands.add_parser(
        "run",
        help="run one scenario and write its series, trajectories and summary row",
        epilog="example: v2v-sim run --speed-mph 60 --strategy no_v2v --out results/one",
    )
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
    run.add_argument(
        "--force", action="store_true", help="replace a different run the output folder already holds"
    )
    common(run)

    sweep = commands.add_parser(
        "sweep",
        help="run a sweep: a shipped one by name (paper) or a definition file",
        # The shipped sweeps are read only when sweep's help is asked for.
        epilog="example: v2v-sim sweep paper --out results/paper --jobs 2"
        + ("\n\n" + _shipped_sweeps_text() if {"-h", "--help"} & set(argv) else ""),
        formatter_class=_RawEpilogFormatter,
    )
    sweep.add_argument("name", help="a shipped sweep (paper) or a sweep definition FILE.toml")
    sweep.add_argument(
        "--speeds",
        help="replace the grid's speeds (mph): start:stop:step (inclusive) or a list, e.g. 10:70:5",
    )
    sweep.add_argument(
        "-j", "--jobs", type=_int_at_least("--jobs", 1), help="worker processes (default: cores)"
    )
    sweep.add_argument("--dry-run", action="store_true", help="list the runs and their count; run nothing")
    sweep.add_argument(
        "--max-runs",
        type=_int_at_least("--max-runs", 1),
        default=None,
        help="refuse a sweep of more runs than this (default 1,000,000)",
    )
    sweep.add_argument(
        "--run-timeout-s",
        type=_number("--run-timeout-s"),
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
        type=_int_at_least("--retries", 0),
        default=0,
        help="run a failed run again up to N times",
    )
    common(sweep, out_required=False)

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

    size = commands.add_parser(
        "size",
        help="from a pilot density sweep: the replications its paired comparisons need to be bounded",
        epilog="example: v2v-sim size results/density_power --width-pp 0.5",
    )
    size.add_argument("dir", type=Path, help="the pilot sweep's output folder (summary.csv, runs/)")
    size.add_argument(
        "--width-pp",
        type=_number("--width-pp"),
        default=0.5,
        help="the widest valid 95 %% interval of a paired difference to accept (percentage points)",
    )

    show = commands.add_parser(
        "config",
        help="print the resolved configuration as TOML (that --config reads back unchanged)",
        epilog="example: v2v-sim config show --config examples/realistic_brake.toml --speed-mph 60",
    )
    show.add_argument("action", choices=("show",), help="show: print it")
    show.add_argument("--speed-mph", type=_number("--speed-mph"), help="AV speed (mph)")
    show.add_argument("--strategy", help="one of: " + ", ".join(STRATEGIES))
    configuration(show)

    export = commands.add_parser(
        "export",
        help="write the scene as plain SUMO inputs (.net.xml, routes, persons, .sumocfg) for sumo-gui -c;"
        " the co-simulated control (TTC braking, sensing, V2V) is absent there",
        epilog="example: v2v-sim export --speed-mph 45 --out scene && sumo-gui -c scene/scene.sumocfg",
    )
    export.add_argument("--speed-mph", type=_number("--speed-mph"), help="AV speed (mph)")
    export.add_argument("--strategy", help="one of: " + ", ".join(STRATEGIES))
    configuration(export)
    export.add_argument("-o", "--out", type=_folder("--out"), required=True, help="output folder")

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

    channel = commands.add_parser(
        "channel",
        help="the ITS-G5 link model: packet delivery against distance, CBR and latency",
        description=(
            "ITS-G5 link of Sepulcre et al., IEEE TVT 2022, doi 10.1109/TVT.2021.3124708: PDR(d) = 1"
            " - losses below sensing, receiver busy, noise, collisions; CBR from the offered load;"
            " latency = MAC access delay + airtime."
        ),
        epilog="example: v2v-sim channel curve --density-veh-per-km 120 --rate-hz 10 --payload-bytes 190"
        " --json curve.json --png curve.png",
    )
    channel_commands = channel.add_subparsers(dest="channel_command", parser_class=_Parser, metavar="WHAT")
    channel_commands.required = True
    curve = channel_commands.add_parser(
        "curve",
        help="PDR and its four losses against distance on a uniform highway, with CBR and latency",
        description=_channel_help(),
        epilog="example: v2v-sim channel curve --density-veh-per-km 120 --rate-hz 10 --payload-bytes 190"
        " --distances 0:500:25 --json curve.json --png curve.png",
    )
    curve.add_argument(
        "--density-veh-per-km", type=_number("--density-veh-per-km"), required=True,
        help="vehicles per km, every one broadcasting",
    )  # fmt: skip
    curve.add_argument(
        "--rate-hz", type=_number("--rate-hz"), required=True, help="packets a second per vehicle"
    )
    curve.add_argument(
        "--payload-bytes", type=_number("--payload-bytes"), required=True, help="packet size (bytes)"
    )
    curve.add_argument("--power-dbm", type=_number("--power-dbm"), default=23.0, help="transmit power (dBm)")
    curve.add_argument(
        "--data-rate-mbps", type=_number("--data-rate-mbps"), default=6.0, help="PHY rate (Mb/s)"
    )
    curve.add_argument("--distances", default="0:500:25", help="start:stop:step or a list, metres")
    curve.add_argument("--json", type=Path, required=True, help="write the curve to this JSON file")
    curve.add_argument("--png", type=Path, help="also draw it (PDR and the four losses against distance)")

    animate = commands.add_parser(
        "animate",
        help="a top-down replay of one saved run (GIF or MP4), or of one encounter of a density run",
        epilog="example: v2v-sim animate results/one 60mph_no_v2v_XXXXXXXX (the run id in its summary.csv)",
    )
    animate.add_argument("dir", type=Path, help="an output folder of run or sweep")
    animate.add_argument("run_id", help="the run's id (summary.csv, column run_id)")
    animate.add_argument(
        "--encounter",
        help="a density run's encounter, AV_ID:PEDESTRIAN_ID (its event table's encounter rows); needs the"
        " run's trajectories",
    )
    animate.add_argument(
        "-o", "--out", type=Path, help="output file, .gif or .mp4 (default: DIR/<run_id>.gif)"
    )
    animate.add_argument("--start-s", type=_number("--start-s"), help="first instant shown (s)")
    animate.add_argument("--end-s", type=_number("--end-s"), help="last instant shown (s)")
    animate.add_argument("--fps", type=_int_at_least("--fps", 1), default=25, help="frames per second")
    animate.add_argument(
        "--frame-step", type=_int_at_least("--frame-step", 1), default=2, help="simulation steps per frame"
    )
    animate.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    fcd = commands.add_parser(
        "fcd",
        help="one saved run's trajectories as SUMO FCD XML (what sumo --fcd-output writes)",
        epilog="example: v2v-sim fcd results/one 60mph_no_v2v_XXXXXXXX --out fcd.xml",
    )
    fcd.add_argument("dir", type=Path, help="an output folder of run or sweep")
    fcd.add_argument("run_id", help="the run's id (summary.csv, column run_id); its trajectories are needed")
    fcd.add_argument("-o", "--out", type=Path, help="output file (default: DIR/<run_id>.fcd.xml)")
    for listed in commands._choices_actions:  # each command's --help opens with its line in the list
        chosen = commands.choices[listed.dest]
        chosen.description = chosen.description or listed.help
    return parser


def _config_from(args: argparse.Namespace, base: Any = None, tables: dict[str, Any] | None = None) -> Any:
    """The configuration: `base` (defaults if None), then --config's `tables` (read here if not
    given), then the options."""
    from scenarios.config import RunConfig, apply_overrides, read_toml

    base = base if base is not None else RunConfig()
    if args.config is not None and tables is None:
        tables = read_toml(args.config, "--config")
    config = apply_overrides(base, tables, str(args.config)) if tables is not None else base
    overrides: dict[str, dict[str, Any]] = {}
    if args.latency_s is not None:
        overrides.setdefault("v2v", {})["latency_s"] = args.latency_s
    if args.loss is not None:
        overrides.setdefault("v2v", {})["loss_probability"] = args.loss
    if args.seed is not None:
        overrides.setdefault("run", {})["seed"] = args.seed
    if getattr(args, "speed_mph", None) is not None:
        overrides.setdefault("scene", {})["av_speed_mph"] = args.speed_mph
    if getattr(args, "strategy", None) is not None:
        overrides.setdefault("run", {})["strategy"] = args.strategy
    return apply_overrides(config, overrides, "command line")


def _run(args: argparse.Namespace) -> int:
    from analysis.io import check_out_dir, write_manifest, write_summary
    from scenarios.api import check
    from scenarios.families import family_of
    from scenarios.sweep_engine import execute_run, sumo_notice

    config = _config_from(args)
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


def _gui_options(args: argparse.Namespace) -> dict[str, Any]:
    """Backend, sumo-gui settings and the overlay that draws what the AV knows."""
    from scenarios.gui_overlay import GuiOverlay
    from scenarios.sumo_adapter import GuiOptions, require_display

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


def _sweep(args: argparse.Namespace) -> int:
    from scenarios.api import sweep
    from scenarios.config import read_toml
    from scenarios.sweep_engine import SweepProgress, sumo_notice
    from scenarios.sweep_spec import MAX_RUNS, resolve_sweep

    spec = resolve_sweep(args.name)
    tables = read_toml(args.config, "--config") if args.config is not None else None
    _refuse_overridden(args, spec, tables)
    max_runs = args.max_runs if args.max_runs is not None else MAX_RUNS
    # The definition's base, then --config, then the command line's options.
    spec = spec.with_base(_config_from(args, spec.base, tables))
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


def _report(args: argparse.Namespace) -> int:
    from analysis.report import find_sweeps
    from scenarios.api import report

    if not args.dir.is_dir() or not find_sweeps(args.dir):
        raise ConfigError("dir", str(args.dir), "holds no summary.csv, neither itself nor in a subfolder")
    for path in report(args.dir, None if args.quiet else lambda line: print(line, file=sys.stderr)):
        print(f"wrote {path}")
    return EXIT_OK


def _size(args: argparse.Namespace) -> int:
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


def _config_show(args: argparse.Namespace) -> int:
    config = _config_from(args)
    print(f"# v2v-sim {_version()}: run id {config.run_id()}")
    print(config.to_toml(), end="")
    return EXIT_OK


def _export(args: argparse.Namespace) -> int:
    from scenarios.api import check
    from scenarios.families import family_of

    config = _config_from(args)
    check(config)
    for path in family_of(config.run.scenario).export(config, args.out):
        print(f"wrote {path}")
    print("plain SUMO: the AVs drive by SUMO's model there, without the co-simulated braking, sensing or V2V")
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


def _channel_help() -> str:
    from scenarios.channel_curve import HELP

    return HELP


def _channel(args: argparse.Namespace) -> int:
    from analysis.io import write_text_atomic
    from scenarios.channel_curve import curve_record, parse_distances, to_json

    for option, path in (("--json", args.json), ("--png", args.png)):
        if path is not None and not path.parent.is_dir():
            raise ConfigError(option, str(path), "its folder does not exist")
    distances = parse_distances(args.distances)
    record = curve_record(
        args.density_veh_per_km,
        args.rate_hz,
        args.payload_bytes,
        distances,
        args.power_dbm,
        args.data_rate_mbps,
    )
    write_text_atomic(args.json, to_json(record))
    print(f"CBR {record['cbr']:.3f}, latency {record['latency_ms']:.3f} ms; wrote {args.json}")
    if args.png is not None:
        from analysis.plots import channel_curve

        print(f"wrote {channel_curve(record, args.png)}")
    return EXIT_OK


def _check_run_id(run_id: str) -> None:
    """ConfigError unless `run_id` can name a run's files (no path is built from anything else)."""
    from analysis.io import SAFE_TOKEN

    if not SAFE_TOKEN.fullmatch(run_id):
        raise ConfigError("run_id", run_id, "a run id is letters, digits, '.', '_' and '-'")


def _animate(args: argparse.Namespace) -> int:
    from analysis.io import SAFE_TOKEN
    from scenarios.replay import animate_encounter, animate_run, is_encounter_run

    _check_run_id(args.run_id)
    if args.encounter is not None and not all(SAFE_TOKEN.fullmatch(p) for p in args.encounter.split(":", 1)):
        raise ConfigError("--encounter", args.encounter, "must be AV_ID:PEDESTRIAN_ID")

    def progress(done: int, total: int) -> None:
        if not args.quiet and (done == total or done % 50 == 0):
            print(f"frame {done}/{total}", file=sys.stderr, flush=True)

    options: dict[str, Any] = dict(
        fps=args.fps, start_s=args.start_s, end_s=args.end_s, frame_step=args.frame_step, progress=progress
    )
    if args.encounter is not None or is_encounter_run(args.dir, args.run_id):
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


def _fcd(args: argparse.Namespace) -> int:
    from analysis.io import trajectories_path, write_text_atomic
    from scenarios.trajectories import fcd_xml

    _check_run_id(args.run_id)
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


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `v2v-sim` console script; returns the exit code."""
    tokens = list(sys.argv[1:] if argv is None else argv)
    parser = _parser(tokens)
    try:
        args = parser.parse_args(_join_signed_values(parser, tokens))
    except SystemExit as exit_:
        return int(exit_.code) if isinstance(exit_.code, int) else EXIT_USAGE
    if args.command is None:  # bare `v2v-sim`: what it can do
        parser.print_help()
        return EXIT_OK
    handlers = {
        "run": _run, "sweep": _sweep, "report": _report, "bench": _bench, "animate": _animate, "size": _size,
        "config": _config_show, "export": _export, "channel": _channel, "fcd": _fcd,
    }  # fmt: skip
    previous = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    clear_stop()
    signal.signal(signal.SIGTERM, _on_sigterm)
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        return handlers[args.command](args)
    except ConfigError as error:
        print(f"v2v-sim: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("v2v-sim: interrupted; finished runs are kept, the others run on resume", file=sys.stderr)
        return EXIT_SIGINT
    except Terminated:
        print("v2v-sim: terminated; finished runs are kept, the others run on resume", file=sys.stderr)
        return EXIT_SIGTERM
    except Exception as error:  # a last guard: one line, never a traceback (unless --debug)
        if args.debug:
            import traceback

            traceback.print_exc()
        print(f"v2v-sim: failed: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        signal.signal(signal.SIGTERM, previous[0])
        signal.signal(signal.SIGINT, previous[1])
        clear_stop()


def _on_sigterm(signum: int, frame: Any) -> None:
    # Raised in the main thread wherever it is; run_many ends its workers on the way out. Also
    # remembered, in case the exception is lost (scenarios.interrupts).
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    request_stop(Terminated)
    raise Terminated


def _on_sigint(signum: int, frame: Any) -> None:
    # Python's own Ctrl-C (KeyboardInterrupt), remembered as SIGTERM's is.
    request_stop(KeyboardInterrupt)
    raise KeyboardInterrupt


if __name__ == "__main__":
    raise SystemExit(main())
