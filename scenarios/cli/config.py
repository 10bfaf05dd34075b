"""`v2v-sim config show`: the resolved configuration as TOML that --config reads back."""

from __future__ import annotations

import argparse
from typing import Any

from scenarios.cli.parsing import (
    EXIT_OK,
    config_from,
    configuration,
    number,
    version,
)
from v2v_controller.strategy import STRATEGIES

NAME = "config"


def add(commands: Any, argv: list[str]) -> None:
    """Add `config` to the command parsers."""
    show = commands.add_parser(
        "config",
        help="print the resolved configuration as TOML (that --config reads back unchanged)",
        epilog="example: v2v-sim config show --config examples/realistic_brake.toml --speed-mph 60",
    )
    show.add_argument("action", choices=("show",), help="show: print it")
    show.add_argument("--speed-mph", type=number("--speed-mph"), help="AV speed (mph)")
    show.add_argument("--strategy", help="one of: " + ", ".join(STRATEGIES))
    configuration(show)


def handle(args: argparse.Namespace) -> int:
    config = config_from(args)
    print(f"# v2v-sim {version()}: run id {config.run_id()}")
    print(config.to_toml(), end="")
    return EXIT_OK
