"""The published density findings recomputed from the run-level data shipped beside them
(docs/report/<folder>/<sweep>/summary.csv and series.parquet), with code written apart from the
report's: the discordant pairs and paired units each paired headline states, and the pooled
collision counts. The files are the repository's own, so this runs on a clean checkout."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

REPORTS = Path(__file__).resolve().parents[1] / "docs" / "report"
PUBLISHED = REPORTS / "density_power_channels"
SWEEPS = ("density_power", "density_power_its_g5")
CELL = ["seed", "equipped_share", "flow_veh_per_h_per_lane"]
"""What matches two strategies' runs: the seed and the grid cell (the runs' traffic)."""


def _runs(sweep: str | Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    folder = sweep if isinstance(sweep, Path) else PUBLISHED / sweep
    summary = pd.read_csv(folder / "summary.csv")
    series = pd.read_parquet(folder / "series.parquet")
    failed = summary["error"].notna() & (summary["error"].astype(str) != "")
    return summary[~failed], series


def _discordant(
    summary: pd.DataFrame, series: pd.DataFrame, a: str, b: str, kind: str
) -> tuple[int, int, int]:
    """(units, event under a only, event under b only) over runs matched by seed and penetration.
    Encounters pair on (AV, pedestrian); braking episodes on (AV, its k-th episode by time), a
    trial when followed on either side. A unit one side lacks counts as no event there."""
    keyed = summary[["run_id", "strategy", *CELL]]
    rows = series[series["kind"] == kind].merge(keyed, on="run_id")
    if kind == "encounter":
        rows = rows.assign(unit=rows["other_id"], hit=rows["collision_s"].notna(), trial=True)
    else:
        rows = rows.sort_values(["run_id", "t_s"], kind="stable")
        rows = rows.assign(
            unit=rows.groupby(["run_id", "av_id"]).cumcount(),
            hit=rows["rear_end_conflict"].astype(bool),
            trial=rows["samples"].astype(float) > 0,
        )
    key = [*CELL, "av_id", "unit"]
    side_a = rows[rows["strategy"] == a][[*key, "hit", "trial"]]
    side_b = rows[rows["strategy"] == b][[*key, "hit", "trial"]]
    both = side_a.merge(side_b, on=key, how="outer", suffixes=("_a", "_b"))
    flags = {
        c: both[c].astype("boolean").fillna(False).astype(bool)
        for c in ("hit_a", "hit_b", "trial_a", "trial_b")
    }
    trial = flags["trial_a"] | flags["trial_b"]
    both, hit_a, hit_b = both[trial], flags["hit_a"][trial], flags["hit_b"][trial]
    return len(both), int((hit_a & ~hit_b).sum()), int((~hit_a & hit_b).sum())


def _findings(root: Path = PUBLISHED) -> list[str]:
    text = (root / "report.md").read_text()
    block = text.split("## Findings\n\n", 1)[1].split("\n\n## ", 1)[0]
    return [line[2:] for line in block.splitlines() if line.startswith("- ")]


@pytest.mark.parametrize("sweep", SWEEPS)
@pytest.mark.parametrize(
    ("a", "b", "kind", "noun", "verb"),
    [
        ("v2v", "no_v2v", "encounter", "encounters", "collided"),
        ("v2v", "v2v_full_brake", "episode", "followed episodes", "had a rear-end conflict"),
    ],
)
def test_each_paired_headline_recomputes_from_the_shipped_files(sweep, a, b, kind, noun, verb) -> None:
    n, only_a, only_b = _discordant(*_runs(sweep), a, b, kind)
    name = sweep.replace("_", "\\_")
    (sentence,) = [
        f for f in _findings() if f.startswith(f"{name}: ") and f"`{a}` minus `{b}`" in f and "paired on" in f
    ]
    stated = re.search(rf"(\d+) {verb} only with `{a}` and (\d+) only with `{b}` of (\d+) {noun}", sentence)
    assert stated is not None, sentence
    assert tuple(map(int, stated.groups())) == (only_a, only_b, n)


@pytest.mark.parametrize("sweep", SWEEPS)
def test_the_pooled_collision_counts_recompute(sweep) -> None:
    """Per strategy and penetration, the collisions among the encounters of the event tables, as
    the sweep states them: in a finding (the ideal link's sweep) or its section's table (its_g5's,
    whose findings speak of the channel)."""
    summary, series = _runs(sweep)
    encounters = series[series["kind"] == "encounter"].merge(
        summary[["run_id", "strategy", "equipped_share"]]
    )
    name = sweep.replace("_", "\\_")
    text = (PUBLISHED / "report.md").read_text()
    section = text.split(f"\n## {name}: ", 1)[1].split("\n## ", 1)[0]
    findings = [f for f in _findings() if f.startswith(f"{name}, 45 mph, `")]
    for (strategy, share), part in encounters.groupby(["strategy", "equipped_share"]):
        counted = f"({int(part['collision_s'].notna().sum())}/{len(part)})"
        if findings:
            (sentence,) = [f for f in findings if f.startswith(f"{name}, 45 mph, `{strategy}`: collisions")]
            assert f"{counted} with a penetration of {share:.0%}" in sentence, (counted, sentence)
        else:
            rows = [
                line
                for line in section.splitlines()
                if line.startswith(f"| {share:g} |") or f"| {strategy} |" in line
            ]
            assert any(f"| {strategy} |" in r and f"| {share:g} |" in r and counted in r for r in rows), (
                counted
            )


@pytest.mark.slow
def test_the_published_folder_rebuilds_its_report(tmp_path) -> None:
    """`v2v-sim report` on a copy of the published folder (summaries and series.parquet, no runs/)
    writes the same findings and sections."""
    import shutil

    from scenarios.sweeps.report import report

    copy = tmp_path / "published"
    shutil.copytree(PUBLISHED, copy, ignore=shutil.ignore_patterns("report.md", "figures"))
    report(copy)
    ours, theirs = (copy / "report.md").read_text(), (PUBLISHED / "report.md").read_text()
    assert ours.split("## Findings", 1)[1] == theirs.split("## Findings", 1)[1]


def test_density_channels_paired_headline_recomputes_from_its_files() -> None:
    """docs/report/density_channel (one sweep, its files beside its report): the V2V headline's
    discordant pairs over runs matched by seed, penetration and flow."""
    folder = REPORTS / "density_channel"
    n, only_a, only_b = _discordant(*_runs(folder), "v2v", "no_v2v", "encounter")
    (sentence,) = [f for f in _findings(folder) if "`v2v` minus `no_v2v`" in f and "paired on" in f]
    stated = re.search(
        r"(\d+) collided only with `v2v` and (\d+) only with `no_v2v` of (\d+) encounters", sentence
    )
    assert stated is not None, sentence
    assert tuple(map(int, stated.groups())) == (only_a, only_b, n)
