"""The density family's report: one module per section, chosen by the sweep's grid (SECTIONS: the
first that applies, else a table per grid point), then the measures added to the family as a table
per grid point. A new kind of section is one module with `applies` and `section`, and one entry.

- channel: a sweep on the its_g5 channel (load, delivery, the findings per cell);
- strategies: the strategies compared speed by speed on the same random scenes;
- parameter: collisions against one swept numeric key;
- grid: otherwise, a table per grid point.

What they share: comparisons (the headline questions, as data), pairing (paired units on shared
seeds, exact McNemar, the valid intervals), anatomy (the event tables read for collisions and hard
braking), text (how rates and p-values are written); twins compares a sweep with its its_g5 twin.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from analysis.report import Section, SweepData, with_added_measures
from scenarios.density.measures import EXTRA
from scenarios.density.report import channel, grid, parameter, strategies

SECTIONS: tuple[ModuleType, ...] = (channel, strategies, parameter)
"""The section kinds in the order they are tried; grid is the fallback."""


def section_for(sweep: SweepData, figures: Path) -> Section:
    """The section of the first kind that applies to the sweep's grid; measures added to the family
    (not written about by hand here) follow as a table per grid point."""
    kind = next((k for k in SECTIONS if k.applies(sweep)), grid)
    return with_added_measures(kind.section(sweep, figures), sweep, EXTRA, "density")
