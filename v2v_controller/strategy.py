"""Decision strategies, as an explicit registry (no strings turned into classes)."""

from __future__ import annotations

from dataclasses import dataclass

from v2v_controller.validation import require_choice


@dataclass(frozen=True)
class Strategy:
    """What information the AV may use. The braking law is the same for every strategy."""

    name: str
    use_v2v: bool
    description: str


STRATEGIES: dict[str, Strategy] = {
    "v2v": Strategy("v2v", True, "own sensor and V2V messages, whichever has the pedestrian (the paper's)"),
    "no_v2v": Strategy("no_v2v", False, "own sensor only (the paper's base scenario)"),
}


def get_strategy(name: str, field: str = "strategy") -> Strategy:
    """The registered strategy called `name`; ConfigError naming `field` otherwise."""
    return STRATEGIES[require_choice(field, name, STRATEGIES)]
