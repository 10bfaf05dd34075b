"""The paper family's report: one module per section, chosen by the sweep's grid (SECTIONS: the
first that applies, else a table per grid point), then the measures added to the family as a table
per grid point; and the Table 2 and figures a paper sweep writes into its folder (outputs). A new
kind of section is one module with `applies` and `section`, and one entry.

- sensitivity: collisions against one swept V2V latency or loss;
- worst_case: the worst valid placement, searched, with and without braking;
- warning_map: the outcome over speed x the AV's own warning;
- scene_param: V2V's lead against one swept scene key;
- table2: Table 2 beside the paper's;
- grid: otherwise, a table per grid point.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from analysis.report import Section, SweepData, with_added_measures
from scenarios.paper.measures import MEASURE_SET
from scenarios.paper.report import grid, scene_param, sensitivity, table2, warning_map, worst_case

SECTIONS: tuple[ModuleType, ...] = (sensitivity, worst_case, warning_map, scene_param, table2)
"""The section kinds in the order they are tried; grid is the fallback."""


def section_for(sweep: SweepData, figures: Path) -> Section:
    """The section of the first kind that applies to the sweep's grid; measures added to the family
    follow as a table per grid point."""
    kind = next((k for k in SECTIONS if k.applies(sweep)), grid)
    return with_added_measures(kind.section(sweep, figures), sweep, MEASURE_SET.extra, "paper")
