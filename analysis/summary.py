"""The columns of a summary table made of rows that may come from more than one scenario family.

Each family declares its row's columns (scenarios.family.ScenarioFamily.columns) and its rows
carry them in that order; a table takes them as they come, so it needs no list of its own.
"""

from __future__ import annotations

from typing import Any

ERROR_COLUMN = "error"


def table_columns(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    """Every column of `rows`, in the order they first appear, "error" last: a table of one
    family's rows has exactly that family's columns."""
    seen: dict[str, None] = {}
    for row in rows:
        seen.update(dict.fromkeys(row))
    seen.pop(ERROR_COLUMN, None)
    return (*seen, ERROR_COLUMN)
