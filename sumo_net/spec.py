"""A typed, validated description of the straight multilane road with midblock crossings.

Coordinates: x east along the road (m), y north (m). Eastbound lanes lie south of the centreline
(right-hand traffic). The main crossing's centreline is at x = `crossing_x_m`; longer roads for
traffic experiments may carry more crossings at `extra_crossings_x_m`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import asdict, dataclass

from v2v_controller.units import LANE_WIDTH_12FT_M, MPH_TO_MPS
from v2v_controller.validation import (
    ConfigError,
    require_bool,
    require_int,
    require_positive,
)


@dataclass(frozen=True)
class RoadSpec:
    """The road. Defaults follow the paper's case study where it gives a value.

    - 2 lanes per direction of 12 ft = 3.66 m (paper: "four-lane highway with a lane width of 12 feet").
    - No marked crosswalk (paper): the crossing is SUMO's non-priority crossing, where pedestrians have
      no right of way; vehicles still stop for a pedestrian already on it.
    - The crossing is 600 m downstream of the road's start so a 70 mph AV has a long run-up
      (the default AV start, 500 m before the crossing, is 16 s at 70 mph).
    - Speed limit 33.53 m/s = 75 mph, the paper's rural basic free-flow speed (BFFS), so no AV speed
      of the sweep (10-70 mph) is capped by the road.
    """

    length_m: float = 800.0
    crossing_x_m: float = 600.0
    lanes_per_direction: int = 2
    lane_width_m: float = LANE_WIDTH_12FT_M
    sidewalk_width_m: float = 2.0
    crossing_width_m: float = 4.0
    speed_limit_mps: float = 75 * MPH_TO_MPS
    crossing_priority: bool = False
    extra_crossings_x_m: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        require_positive("road.length_m", self.length_m)
        require_positive("road.crossing_x_m", self.crossing_x_m)
        require_int("road.lanes_per_direction", self.lanes_per_direction, 1)
        require_positive("road.lane_width_m", self.lane_width_m)
        require_positive("road.sidewalk_width_m", self.sidewalk_width_m)
        require_positive("road.crossing_width_m", self.crossing_width_m)
        require_positive("road.speed_limit_mps", self.speed_limit_mps)
        require_bool("road.crossing_priority", self.crossing_priority)
        margin_m = self.crossing_width_m + 10.0
        if not margin_m <= self.crossing_x_m <= self.length_m - margin_m:
            raise ConfigError(
                "road.crossing_x_m", self.crossing_x_m, f"must leave {margin_m:g} m of road on both sides"
            )
        extra = self.extra_crossings_x_m
        if not isinstance(extra, list | tuple):
            raise ConfigError("road.extra_crossings_x_m", extra, "must be a list of x positions (m)")
        object.__setattr__(self, "extra_crossings_x_m", tuple(extra))
        for x in extra:
            if (
                isinstance(x, bool)
                or not isinstance(x, int | float)
                or not margin_m <= x <= self.length_m - margin_m
            ):
                raise ConfigError(
                    "road.extra_crossings_x_m",
                    x,
                    f"each must be a number leaving {margin_m:g} m of road on both sides",
                )
        xs = sorted((self.crossing_x_m, *extra))
        if any(b - a < 2.0 * margin_m for a, b in itertools.pairwise(xs)):
            raise ConfigError(
                "road.extra_crossings_x_m",
                list(self.extra_crossings_x_m),
                f"crossings must be at least {2 * margin_m:g} m apart (and from road.crossing_x_m)",
            )

    def digest(self) -> str:
        """A stable hash of the spec: the cache key of the built network."""
        content = asdict(self)
        if not self.extra_crossings_x_m:
            del content["extra_crossings_x_m"]  # a one-crossing road keeps the hash it always had
        canonical = json.dumps(content, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]

    @property
    def half_carriageway_m(self) -> float:
        """Distance from the centreline to the kerb, m."""
        return self.lanes_per_direction * self.lane_width_m
