"""A stop that a signal asked for, kept until the sweep acts on it.

The CLI's SIGINT and SIGTERM handlers raise KeyboardInterrupt or Terminated in the main thread,
and also remember the request here. CPython can clear a handler's exception where C code checks
for signals (measured in this project for SIGALRM while the compiler ran: see
scenarios.sweeps.engine._time_limit), and a lost Ctrl-C would let a sweep run to its end. Every finished
run checks the request (raise_if_stopped), so such a sweep still stops at its next run.
Light on purpose: the CLI imports it at start.
"""

from __future__ import annotations

_requested: list[type[BaseException]] = []


def request_stop(kind: type[BaseException]) -> None:
    """Remember that a signal asked to stop with `kind` (KeyboardInterrupt, or the CLI's Terminated)."""
    _requested[:] = [kind]


def clear_stop() -> None:
    """Forget an earlier request (a command starts, or has ended)."""
    _requested.clear()


def raise_if_stopped() -> None:
    """Raise the requested stop's exception, if a stop was requested."""
    if _requested:
        raise _requested[0]()
