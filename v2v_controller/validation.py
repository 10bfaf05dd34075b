"""Validation helpers shared by every configuration dataclass.

A configuration error names the field and the offending value in one line, so the CLI can print it
and exit with code 2 without a traceback.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

SEED_MAX = 2**63 - 1
"""Seeds are integers in [0, 2^63 - 1]: they fit the summary's 64-bit integer column and numpy's
SeedSequence takes them whole (a float seed would silently lose digits above 2^53)."""


class ConfigError(ValueError):
    """An invalid configuration value: `field` is the dotted key, `value` what was given."""

    def __init__(self, field: str, value: Any, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: invalid value {value!r} ({reason})")


class InputFileError(ConfigError):
    """A file given as input (a results folder's summary.csv or manifest.json) that cannot be used:
    the message names the file and what is wrong with it."""

    def __init__(self, path: Any, reason: str) -> None:
        super().__init__(str(path), None, reason)
        self.args = (f"{path}: {reason}",)

    def __str__(self) -> str:
        return str(self.args[0])


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def require_finite(field: str, value: Any) -> float:
    """Return `value` as float if it is a finite real number, else raise ConfigError."""
    if not _is_real(value) or not math.isfinite(value):
        raise ConfigError(field, value, "must be a finite number")
    return float(value)


def require_positive(field: str, value: Any) -> float:
    """A finite number > 0."""
    number = require_finite(field, value)
    if number <= 0.0:
        raise ConfigError(field, value, "must be > 0")
    return number


def require_non_negative(field: str, value: Any) -> float:
    """A finite number >= 0."""
    number = require_finite(field, value)
    if number < 0.0:
        raise ConfigError(field, value, "must be >= 0")
    return number


def require_in_range(field: str, value: Any, low: float, high: float) -> float:
    """A finite number in the closed interval [low, high]."""
    number = require_finite(field, value)
    if not low <= number <= high:
        raise ConfigError(field, value, f"must be in [{low:g}, {high:g}]")
    return number


def require_int(field: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """An integer >= minimum (and <= maximum, if given); bools are rejected."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(field, value, f"must be an integer >= {minimum}")
    if maximum is not None and value > maximum:
        raise ConfigError(field, value, f"must be an integer <= {maximum}")
    return value


def nearest(name: str, choices: Iterable[str]) -> str | None:
    """The one of `choices` close enough to `name` to be what was meant (difflib), if any."""
    import difflib

    near = difflib.get_close_matches(name, sorted(choices), n=1, cutoff=0.6)
    return near[0] if near else None


def unknown(what: str, name: str, choices: Iterable[str]) -> str:
    """The reason for an unknown key or table: the nearest name if one is close, else every name
    there is."""
    names = sorted(choices)
    near = nearest(name, names)
    if near is not None:
        return f"unknown {what}; did you mean {near!r}?"
    return f"unknown {what}; expected one of " + ", ".join(names)


def require_choice(field: str, value: Any, choices: Iterable[str]) -> str:
    """One of `choices` (a string)."""
    options = tuple(choices)
    if value not in options:
        raise ConfigError(field, value, "must be one of " + ", ".join(options))
    return str(value)


def require_bool(field: str, value: Any) -> bool:
    """A real boolean (TOML true/false), not a truthy string or number."""
    if not isinstance(value, bool):
        raise ConfigError(field, value, "must be true or false")
    return value
