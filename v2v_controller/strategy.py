"""Decision strategies, as an explicit registry (no strings turned into classes)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from v2v_controller.validation import require_choice

BrakingLaw = Literal["proportional", "full"]


@dataclass(frozen=True)
class Strategy:
    """What information the AV may use and how it brakes once it has a brake decision (TTC at or
    under braking.ttc_max_s): "proportional" is the paper's eq. 18; "full" applies P_max at once,
    as an emergency brake would.
    """

    name: str
    use_v2v: bool
    description: str
    braking_law: BrakingLaw = "proportional"


STRATEGIES: dict[str, Strategy] = {
    "v2v": Strategy("v2v", True, "own sensor and V2V messages, whichever has the pedestrian (the paper's)"),
    "no_v2v": Strategy("no_v2v", False, "own sensor only (the paper's base scenario)"),
    "v2v_full_brake": Strategy(
        "v2v_full_brake", True, "as v2v, but full pressure at the first brake decision (an AEB's law)", "full"
    ),
}


def get_strategy(name: str, field: str = "strategy") -> Strategy:
    """The registered strategy called `name`; ConfigError naming `field` otherwise."""
    return STRATEGIES[require_choice(field, name, STRATEGIES)]
