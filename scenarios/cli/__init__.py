"""`v2v-sim`: run one scenario, sweep speeds, rebuild reports.

Every invalid input exits with code 2 and one line naming the field and the value. A run that fails
inside SUMO is reported with its error; a sweep finishes its other runs and exits 1.

One module per command (COMMANDS, in the order `v2v-sim --help` lists them), each with `add` (its
parser) and `handle` (its work); what they share is scenarios.cli.parsing.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from scenarios.cli import animate, bench, channel, config, export, fcd, report, run, size, sweep
from scenarios.cli.parsing import EXIT_FAILED, EXIT_OK, EXIT_USAGE, Parser, join_signed_values, version
from scenarios.cli.sweep import parse_speeds
from scenarios.sweeps.interrupts import clear_stop, request_stop
from v2v_controller.validation import ConfigError

__all__ = ["COMMANDS", "EXIT_FAILED", "EXIT_OK", "EXIT_USAGE", "Terminated", "main", "parse_speeds"]

COMMANDS: tuple[ModuleType, ...] = (run, sweep, report, size, config, export, bench, channel, animate, fcd)
"""The commands: a new one is one module with NAME, add and handle, and one entry here."""

EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM  # 130, 143: the shells' codes


class Terminated(BaseException):
    """SIGTERM arrived (timeout, a batch scheduler, kill): unwind like Ctrl-C, ending the workers."""


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
    parser = Parser(
        prog="v2v-sim",
        description=__doc__.splitlines()[0] if __doc__ else None,
        epilog="example: v2v-sim sweep paper --out results/paper; `v2v-sim COMMAND --help` for each"
        " command; also runs as `python -m scenarios`",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    parser.add_argument("--debug", action="store_true", help="print the traceback of an unexpected failure")
    commands = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")

    tokens = list(argv)
    for command in COMMANDS:
        command.add(commands, tokens)
    for listed in commands._choices_actions:  # each command's --help opens with its line in the list
        chosen = commands.choices[listed.dest]
        chosen.description = chosen.description or listed.help
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `v2v-sim` console script; returns the exit code."""
    tokens = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(tokens)
    try:
        args = parser.parse_args(join_signed_values(parser, tokens))
    except SystemExit as exit_:
        return int(exit_.code) if isinstance(exit_.code, int) else EXIT_USAGE
    if args.command is None:  # bare `v2v-sim`: what it can do
        parser.print_help()
        return EXIT_OK
    handlers = {command.NAME: command.handle for command in COMMANDS}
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
    # remembered, in case the exception is lost (scenarios.sweeps.interrupts).
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    request_stop(Terminated)
    raise Terminated


def _on_sigint(signum: int, frame: Any) -> None:
    # Python's own Ctrl-C (KeyboardInterrupt), remembered as SIGTERM's is.
    request_stop(KeyboardInterrupt)
    raise KeyboardInterrupt
