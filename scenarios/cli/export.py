"""`v2v-sim export`: a run's scene as plain SUMO inputs for `sumo-gui -c`."""

from __future__ import annotations

import argparse
from typing import Any

from scenarios.cli.parsing import (
    EXIT_OK,
    config_from,
    configuration,
    folder,
    number,
)
from v2v_controller.strategy import STRATEGIES

NAME = "export"


def add(commands: Any, argv: list[str]) -> None:
    """Add `export` to the command parsers."""
    export = commands.add_parser(
        "export",
        help="write the scene as plain SUMO inputs (.net.xml, routes, persons, .sumocfg) for sumo-gui -c;"
        " the co-simulated control (TTC braking, sensing, V2V) is absent there",
        epilog="example: v2v-sim export --speed-mph 45 --out scene && sumo-gui -c scene/scene.sumocfg",
    )
    export.add_argument("--speed-mph", type=number("--speed-mph"), help="AV speed (mph)")
    export.add_argument("--strategy", help="one of: " + ", ".join(STRATEGIES))
    configuration(export)
    export.add_argument("-o", "--out", type=folder("--out"), required=True, help="output folder")


def handle(args: argparse.Namespace) -> int:
    from scenarios.api import check
    from scenarios.families import family_of

    config = config_from(args)
    check(config)
    for path in family_of(config.run.scenario).export(config, args.out):
        print(f"wrote {path}")
    print("plain SUMO: the AVs drive by SUMO's model there, without the co-simulated braking, sensing or V2V")
    return EXIT_OK
