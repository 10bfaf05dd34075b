"""Units and body sizes, defined once: every module that converts or needs a default size imports
them from here (the pure core's lowest layer, so every package may)."""

from __future__ import annotations

MPH_TO_MPS = 0.44704
"""1 mph in m/s (exact: 1609.344 m / 3600 s)."""

FT_TO_M = 0.3048
"""1 ft in m (exact, international foot)."""

PED_SPEED_MPS = 4.0 * FT_TO_M
"""The paper's pedestrian speed, 4 ft/s = 1.2192 m/s."""

LANE_WIDTH_12FT_M = 12.0 * FT_TO_M
"""A 12 ft lane (3.6576 m), the paper's."""

PED_LENGTH_M = 0.215
"""A pedestrian's body along its heading: SUMO's person default length."""

PED_WIDTH_M = 0.478
"""A pedestrian's body across its heading: SUMO's person default width."""
