"""Random multilane traffic with pedestrians as a scenario family (scenarios.family)."""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from scenarios.density import measures
from scenarios.density.plan import DensityConfig
from scenarios.family import RunResult, ScenarioFamily

if TYPE_CHECKING:  # pragma: no cover - types only
    import pandas as pd

    from analysis.metrics import Metric
    from analysis.report import Section, SweepData
    from scenarios.run_config import RunConfig


class DensityFamily(ScenarioFamily):
    name = "density"
    replay_by_encounter = True
    measures_doc = "docs/traffic-experiments.md"
    description = "random multilane traffic, AVs and V2V-equipped vehicles, pedestrians at crossings"
    tables = MappingProxyType({"density": DensityConfig})

    @property
    def columns(self) -> tuple[str, ...]:  # type: ignore[override]
        return measures.all_columns()  # follows the declared measures (a plug-in may add one)

    @property
    def metrics(self) -> tuple[Metric, ...]:  # type: ignore[override]
        return measures.declared()

    def identity(self, config: RunConfig) -> dict[str, Any]:
        return measures.density_identity(config)

    def check(self, config: RunConfig) -> None:
        from scenarios.density.plan import density_of, require_insertable
        from scenarios.run_config import check_speeds

        check_speeds(config)
        require_insertable(density_of(config), config.scene.av_speed_mps)

    def figures(self, out_dir: Path) -> list[Path]:
        """series.parquet: every finished run's event table in one file (a few hundred kB for
        hundreds of runs), so the folder's report can be recomputed from it, runs/ not needed."""
        from analysis.io import read_summary, write_all_series
        from analysis.report import finished_runs

        return [write_all_series(out_dir, finished_runs(read_summary(out_dir))["run_id"])]

    def run(self, config: RunConfig, cache_dir: Path | None = None, **options: Any) -> RunResult:
        from scenarios.density.run import run_density

        return run_density(config, cache_dir, **options)

    def recheck(self, config: RunConfig, series: pd.DataFrame, row: dict[str, Any]) -> list[str]:
        from scenarios.density.summary import recheck_row

        return recheck_row(config, series, row)

    def report_section(self, sweep: SweepData, figures: Path) -> Section:
        from scenarios.density.report import section_for

        return section_for(sweep, figures)

    def across_sections(self, sweeps: list[SweepData], figures: Path) -> list[Section]:
        from scenarios.density.report.twins import twin_sections

        return twin_sections(sweeps)

    def run_line(self, row: dict[str, Any]) -> str:
        return (
            f"{row['run_id']}: {row['pedestrians']} pedestrians, {row['avs_seen']} AVs,"
            f" {row['encounters']} encounters, {row['collisions']} collisions,"
            f" {row['braking_avs']} braking AVs, {row['rear_end_conflicts']} rear-end conflicts"
        )

    def export(self, config: RunConfig, out_dir: Path, cache_dir: Path | None = None) -> list[Path]:
        from scenarios.density.export import export_density

        return export_density(config, out_dir, cache_dir)
