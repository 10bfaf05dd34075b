"""The scenario families: an explicit table, not names turned into code.

Adding a family is one folder (its class derived from scenarios.family.ScenarioFamily) and one line
here. `run.scenario` must name an entry; the registry is looked up at run time, so a test can add a
family of its own (`register`).
"""

from __future__ import annotations

from scenarios.density.family import DensityFamily
from scenarios.family import ScenarioFamily
from scenarios.paper.family import PaperFamily
from scenarios.sumocfg.family import SumocfgFamily
from v2v_controller.validation import ConfigError

FAMILIES: dict[str, ScenarioFamily] = {
    "paper": PaperFamily(),
    "density": DensityFamily(),
    "sumocfg": SumocfgFamily(),
}


def family_of(scenario: str, field: str = "run.scenario") -> ScenarioFamily:
    """The family named `scenario`; ConfigError naming `field` otherwise."""
    try:
        return FAMILIES[scenario]
    except KeyError:
        raise ConfigError(field, scenario, "must be one of " + ", ".join(FAMILIES)) from None


def register(family: ScenarioFamily) -> ScenarioFamily:
    """Add a family (a plug-in's, or a test's); ValueError if its name is taken."""
    if family.name in FAMILIES:
        raise ValueError(f"scenario family {family.name!r} is already registered")
    FAMILIES[family.name] = family
    return family
