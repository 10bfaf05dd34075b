"""Decision strategies, as an explicit registry (no strings turned into classes).

A strategy carries what it means (which information the AV may use, its braking law as behaviour)
and how it is shown (label, colour, line style, order in reports). Adding one is one entry in
STRATEGIES; reports, figures and the CLI iterate the registry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from v2v_controller.braking import brake_pressure_bar
from v2v_controller.validation import require_choice


class BrakingLaw(Protocol):
    """The brake pressure for a TTC: None for no brake decision (TTC above ttc_max_s)."""

    @property
    def name(self) -> str: ...

    def pressure_bar(self, ttc_s: float, ttc_max_s: float, p_max_bar: float) -> float | None: ...


@dataclass(frozen=True)
class ProportionalBraking:
    """The paper's eq. 18: P = P_max (1 - TTC / TTC_max) at or under TTC_max."""

    name: str = "proportional"

    def pressure_bar(self, ttc_s: float, ttc_max_s: float, p_max_bar: float) -> float | None:
        return brake_pressure_bar(ttc_s, ttc_max_s, p_max_bar)


@dataclass(frozen=True)
class FullBraking:
    """P_max at once at the first brake decision (the decision of eq. 18), as an AEB would."""

    name: str = "full"

    def pressure_bar(self, ttc_s: float, ttc_max_s: float, p_max_bar: float) -> float | None:
        return p_max_bar if brake_pressure_bar(ttc_s, ttc_max_s, p_max_bar) is not None else None


PROPORTIONAL = ProportionalBraking()
FULL = FullBraking()


@dataclass(frozen=True)
class Strategy:
    """What information the AV may use and how it brakes once it has a brake decision (TTC at or
    under braking.ttc_max_s), and how reports show it: `label` in legends and prose, `colour` and
    `line_style` (matplotlib) in figures, `order` among strategies in tables and figures.
    """

    name: str
    use_v2v: bool
    description: str
    braking_law: BrakingLaw = PROPORTIONAL
    label: str = ""
    colour: str = "tab:gray"
    line_style: str = "-."
    order: int = 100

    @property
    def shown_as(self) -> str:
        """Its label, or its name when it has none."""
        return self.label or self.name


STRATEGIES: dict[str, Strategy] = {
    "v2v": Strategy(
        "v2v", True, "own sensor and V2V messages, whichever has the pedestrian (the paper's)",
        label="with V2V", colour="tab:blue", line_style="-", order=1,
    ),
    "no_v2v": Strategy(
        "no_v2v", False, "own sensor only (the paper's base scenario)",
        label="without V2V", colour="tab:orange", line_style="--", order=0,
    ),
    "v2v_full_brake": Strategy(
        "v2v_full_brake", True, "as v2v, but full pressure at the first brake decision (an AEB's law)", FULL,
        label="with V2V, full braking", colour="tab:green", line_style=":", order=2,
    ),
}  # fmt: skip


def register_strategy(strategy: Strategy) -> Strategy:
    """Add a strategy (a plug-in's, or a test's); ValueError if its name is taken."""
    if strategy.name in STRATEGIES:
        raise ValueError(f"strategy {strategy.name!r} is already registered")
    STRATEGIES[strategy.name] = strategy
    return strategy


def get_strategy(name: str, field: str = "strategy") -> Strategy:
    """The registered strategy called `name`; ConfigError naming `field` otherwise."""
    return STRATEGIES[require_choice(field, name, STRATEGIES)]


def uses_v2v(name: str) -> bool:
    """Whether the strategy called `name` uses V2V information (False for a name no entry has: a
    report then claims nothing about V2V for it)."""
    strategy = STRATEGIES.get(name)
    return strategy is not None and strategy.use_v2v


def ordered(names: set[str] | list[str] | tuple[str, ...]) -> list[str]:
    """`names` in report order: registered strategies by their `order`, then any other name sorted."""
    present = set(names)
    known = sorted((s for s in STRATEGIES.values() if s.name in present), key=lambda s: (s.order, s.name))
    return [s.name for s in known] + sorted(present - set(STRATEGIES))
