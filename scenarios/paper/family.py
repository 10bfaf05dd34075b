"""The paper's case study as a scenario family (scenarios.family): one AV, one transmitter, one
pedestrian, placed by the timing rule of scenarios.paper.timeline."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from scenarios.family import RunResult, ScenarioFamily, identity
from scenarios.paper.measures import MEASURE_SET

if TYPE_CHECKING:  # pragma: no cover - types only
    import pandas as pd

    from analysis.metrics import Metric
    from analysis.report import Section, SweepData
    from scenarios.run_config import RunConfig


class PaperFamily(ScenarioFamily):
    name = "paper"
    description = "the paper's case study: one AV, one transmitter, one pedestrian crossing midblock"
    measures_doc = "docs/model.md"
    gui = True

    @property
    def columns(self) -> tuple[str, ...]:  # type: ignore[override]
        return MEASURE_SET.columns()  # follows the declared measures (a plug-in may add one)

    @property
    def metrics(self) -> tuple[Metric, ...]:  # type: ignore[override]
        return MEASURE_SET.declared()

    def identity(self, config: RunConfig) -> dict[str, Any]:
        return identity(config, with_scenario=False)

    def check(self, config: RunConfig) -> None:
        from scenarios.paper.timeline import paper_timeline
        from sumo_net import build_network, read_geometry

        paper_timeline(config, read_geometry(build_network(config.road)))  # checks speeds and placement

    def run(self, config: RunConfig, cache_dir: Path | None = None, **options: Any) -> RunResult:
        from scenarios.paper.run import run_paper_scene

        return run_paper_scene(config, cache_dir, **options)

    def recheck(self, config: RunConfig, series: pd.DataFrame, row: dict[str, Any]) -> list[str]:
        from scenarios.paper.summary import recheck_row

        return recheck_row(config, series, row)

    def report_section(self, sweep: SweepData, figures: Path) -> Section:
        from scenarios.paper.report import section_for

        return section_for(sweep, figures)

    def figures(self, out_dir: Path) -> list[Path]:
        from scenarios.paper.report.outputs import build_paper_outputs

        return build_paper_outputs(out_dir)

    def run_line(self, row: dict[str, Any]) -> str:
        return (
            f"{row['run_id']}: detected {row['detected_time_s']:.2f} s ({row['detected_source']}), "
            f"first TTC {row['first_ttc_s']:.3f} s, collision {'YES' if row['collision'] else 'NO'}, "
            f"peak pressure {row['max_pressure_bar']:.1f} bar"
        )

    def export(self, config: RunConfig, out_dir: Path, cache_dir: Path | None = None) -> list[Path]:
        from scenarios.paper.export import export_paper

        return export_paper(config, out_dir, cache_dir)
