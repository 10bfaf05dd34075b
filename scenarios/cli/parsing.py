"""What every `v2v-sim` command shares: the parser with one-line errors (exit 2), the option
types that name their option, the configuration options and how they build a RunConfig.

Each command is one module of this package (scenarios.cli.COMMANDS lists them) with `add(commands,
argv)`, which adds its parser, and `handle(args) -> int`, which runs it.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, NoReturn

from v2v_controller.validation import SEED_MAX, ConfigError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class Formatter(argparse.HelpFormatter):
    """Help that shows an option's default where it has a real one (not None, not a flag's False)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "default" not in text:
            text += " (default: %(default)s)"
        return text


class RawEpilogFormatter(Formatter):
    """Keeps the epilog's lines (the list of shipped sweeps)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "".join(indent + line for line in text.splitlines(keepends=True))


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of a usage block."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", Formatter)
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


def version() -> str:
    """The installed package's version (what `--version` and `config show` print)."""
    from analysis.version import package_version

    return package_version()


def number(field: str) -> Any:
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


def int_at_least(field: str, minimum: int, maximum: int | None = None) -> Any:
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


def folder(field: str) -> Any:
    def parse(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{field}: invalid value {text!r} (must name a folder)")
        return Path(text)

    return parse


def join_signed_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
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


def configuration(sub: argparse.ArgumentParser) -> None:
    """The options config_from reads (besides a command's own --speed-mph and --strategy)."""
    sub.add_argument("--config", type=Path, help="TOML file with [run], [scene], [v2v], ... tables")
    sub.add_argument("--latency-s", type=number("--latency-s"), help="V2V latency (s)")
    sub.add_argument("--loss", type=number("--loss"), help="V2V message loss probability [0, 1]")
    sub.add_argument(
        "--seed",
        type=int_at_least("--seed", 0, SEED_MAX),
        help="seed of the run's random generator: an integer in [0, 2^63 - 1]",
    )


def common(sub: argparse.ArgumentParser, out_required: bool = True) -> None:
    """The configuration options, the output folder, --quiet and --backend (run, sweep)."""
    configuration(sub)
    sub.add_argument("-o", "--out", type=folder("--out"), required=out_required, help="output folder")
    sub.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    sub.add_argument(
        "--backend",
        choices=("libsumo", "traci"),
        help="libsumo (default: SUMO in this process) or traci (SUMO over a socket); same results",
    )


def config_from(args: argparse.Namespace, base: Any = None, tables: dict[str, Any] | None = None) -> Any:
    """The configuration: `base` (defaults if None), then --config's `tables` (read here if not
    given), then the options."""
    from scenarios.config import RunConfig, apply_overrides, read_toml

    base = base if base is not None else RunConfig()
    if args.config is not None and tables is None:
        tables = read_toml(args.config, "--config")
    config = (
        apply_overrides(base, tables, str(args.config), args.config.parent) if tables is not None else base
    )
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


def check_run_id(run_id: str) -> None:
    """ConfigError unless `run_id` can name a run's files (no path is built from anything else)."""
    from analysis.io import SAFE_TOKEN

    if not SAFE_TOKEN.fullmatch(run_id):
        raise ConfigError("run_id", run_id, "a run id is letters, digits, '.', '_' and '-'")
