"""Rechecks of a stored run: its summary row recomputed from its own series, before a sweep trusts
the record on resume (an edited `collision = false` or `min_gap_m = -5` must not be used).

Each family's recheck (ScenarioFamily.recheck: given the run's configuration, its series as saved
and the record's row, the names of the columns that disagree) compares values with `same`.
"""

from __future__ import annotations

import math
from typing import Any


def same(a: Any, b: Any) -> bool:
    """Equal values, NaN (or JSON's null) equal to NaN, floats to 12 significant digits."""

    def missing(x: Any) -> bool:
        return x is None or (isinstance(x, float) and math.isnan(x))

    if missing(a) or missing(b):
        return missing(a) and missing(b)
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-12)
    return bool(a == b)
