"""Units and body sizes, defined once: every module that converts or needs a default size imports
them from here (the pure core's lowest layer, so every package may)."""

from __future__ import annotations

MPH_TO_MPS = 0.44704
"""1 mph in m/s (exact: 1609.344 m / 3600 s)."""

FT_TO_M = 0.3048
"""1 ft in m (exact, international foot)."""

PED_LENGTH_M = 0.215
"""A pedestrian's body along its heading: SUMO's person default length."""

PED_WIDTH_M = 0.478
"""A pedestrian's body across its heading: SUMO's person default width."""
