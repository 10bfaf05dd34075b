"""Known-answer tests of the report: stores with planted outcomes, and every headline sentence the
report writes for them asserted word for word (analysis.findings)."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

from analysis.aggregate import count_ci, identical, mean_ci, poisson_ci
from analysis.io import write_summary
from analysis.report import find_sweeps, safe_slug
from scenarios.density.measures import declared
from scenarios.families import FAMILIES
from scenarios.sweeps.report import report as write_findings


def _headlines(root: Path) -> list[str]:
    """The report's findings, as written under '## Findings'."""
    text = (root / "report.md").read_text()
    block = text.split("## Findings\n\n", 1)[1].split("\n\n## ", 1)[0]
    return [line[2:] for line in block.splitlines() if line.startswith("- ")]


def _paired_row(root: Path, a: str, b: str, cell: str = "all") -> dict[str, str]:
    """A paired comparison's table row (its pooled one by default), read from report.md: the
    numbers behind its one-sentence finding."""
    text = (root / "report.md").read_text()
    block = text.split(f"Paired comparison, `{a}` against `{b}`", 1)[1].split("\n\n", 2)[1]
    lines = [line.strip("|").split(" | ") for line in block.splitlines() if line.startswith("|")]
    header, rows = [h.strip() for h in lines[0]], [[c.strip() for c in r] for r in lines[2:]]
    for row in rows:
        named = dict(zip(header, row, strict=True))
        if cell in row[: len(header) - 12] or (cell == "all" and len(header) == 12):
            return named
    raise AssertionError(f"no row {cell!r} in {block}")


def _manifest(folder: Path, name: str, grid: dict, replications: int) -> None:
    manifest = {"sweep": name, "description": "planted", "replications": replications, "grid": grid}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _paper_row(speed: float, strategy: str, seed: int, collided: bool, **values: object) -> dict:
    row = {
        "run_id": f"{speed:g}mph_{strategy}_{seed}_{values.get('latency_s', 0.1)}_{values.get('loss_probability', 0)}",
        "speed_mph": speed, "strategy": strategy, "latency_s": 0.1, "latency_distribution": "fixed",
        "loss_probability": 0.0, "seed": seed, "collision": collided,
        "impact_speed_mps": 12.5 if collided else math.nan, "min_gap_m": 0.0 if collided else 2.0,
        "v2v_first_arrival_s": 5.0, "detected_time_s": 14.0, "detected_source": "v2v",
        "first_ttc_s": 2.7, "max_pressure_bar": 150.0, "strike_time_s": 16.0, "error": "",
    }  # fmt: skip
    row.update(values)
    return row


def _readme_grid(folder: Path) -> None:
    """The README's example sweep: 30, 50, 70 mph x latency 0.1, 0.5, 1 s x v2v, no_v2v, 3 seeds.
    Planted: v2v collides at 70 mph with 1 s; no_v2v at 70 mph with every latency; the scene is
    deterministic (each point's three seeds give identical results).
    """
    rows = []
    for speed in (30.0, 50.0, 70.0):
        for latency in (0.1, 0.5, 1.0):
            for strategy in ("v2v", "no_v2v"):
                hit = speed == 70.0 and (strategy == "no_v2v" or latency == 1.0)
                for seed in (0, 11, 22):
                    rows.append(_paper_row(speed, strategy, seed, hit, latency_s=latency))
    folder.mkdir(parents=True)
    write_summary(folder, rows)
    grid = {
        "scene.av_speed_mph": [30, 50, 70],
        "v2v.latency_s": [0.1, 0.5, 1.0],
        "run.strategy": ["v2v", "no_v2v"],
    }
    _manifest(folder, "latency", grid, 3)


def test_the_readme_example_grid_states_each_strategys_tolerance_and_the_70_mph_failure(tmp_path) -> None:
    _readme_grid(tmp_path / "example")
    write_findings(tmp_path / "example")
    assert _headlines(tmp_path / "example") == [
        "`no_v2v`, paper scene, V2V latency (s) 0.1-1: no collision at any tested value at 30, 50 mph;"
        " at 70 mph a collision at every tested value: it tolerates none of them.",
        "`v2v`, paper scene, V2V latency (s) 0.1-1: no collision at any tested value at 30, 50 mph;"
        " at 70 mph no collision up to 0.5 s of latency, the first at 1 s of latency (3 identical runs, all"
        " collided: one deterministic outcome).",
    ]
    text = (tmp_path / "example" / "report.md").read_text()
    # Deterministic replications are one outcome: no interval anywhere in the tables.
    assert "3 identical runs, no collision" in text and "[0.0 %" not in text


def test_a_speed_that_tolerates_no_tested_value_is_said_so(tmp_path) -> None:
    rows = []
    for speed, latencies_hit in (
        (30.0, ()),
        (60.0, (0.5, 1.0)),
        (70.0, (0.25, 1.0)),
        (75.0, (0.25, 0.5, 1.0)),
    ):
        for latency in (0.25, 0.5, 1.0):
            rows.append(_paper_row(speed, "v2v", 0, latency in latencies_hit, latency_s=latency))
    folder = tmp_path / "lat"
    folder.mkdir()
    write_summary(folder, rows)
    _manifest(folder, "lat", {"scene.av_speed_mph": [30, 60, 70, 75], "v2v.latency_s": [0.25, 0.5, 1.0]}, 1)
    write_findings(folder)
    assert _headlines(folder) == [
        "`v2v`, paper scene, V2V latency (s) 0.25-1: no collision at any tested value at 30 mph;"
        " at 60 mph no collision up to 0.25 s of latency, the first at 0.5 s of latency (1 run, collided);"
        " at 70 mph a collision already at the smallest tested value, 0.25 s of latency (1 run, collided):"
        " it tolerates none of the tested values; at 75 mph a collision at every tested value: it tolerates"
        " none of them."
    ]


def test_random_replications_are_samples_with_intervals(tmp_path) -> None:
    # Loss draws random numbers: the seeds differ, and the counts get Wilson intervals.
    rows = []
    for loss in (0.0, 0.9):
        for seed in range(10):
            hit = loss == 0.9 and seed < 2
            rows.append(
                _paper_row(
                    70.0, "v2v", seed, hit, loss_probability=loss, min_gap_m=0.0 if hit else 1.0 + seed
                )
            )
    folder = tmp_path / "loss"
    folder.mkdir()
    write_summary(folder, rows)
    _manifest(folder, "loss", {"scene.av_speed_mph": [70], "v2v.loss_probability": [0.0, 0.9]}, 10)
    write_findings(folder)
    assert _headlines(folder) == [
        "`v2v`, paper scene, V2V loss probability 0-0.9: at 70 mph no collision up to a loss probability of 0,"
        " the first at a loss probability of 0.9 (2 of 10 runs collided)."
    ]
    text = (folder / "report.md").read_text()
    assert "[5.7 %, 51.0 %]" in text  # the Wilson interval of 2/10


def _table2_sweep(folder: Path, replications: int = 1) -> None:
    rows = []
    impacts = {60.0: 6.3, 65.0: 10.5, 70.0: 13.9}
    for speed in [float(s) for s in range(10, 75, 5)]:
        for strategy in ("v2v", "no_v2v"):
            hit = strategy == "no_v2v" and speed in impacts
            for seed in range(replications):
                rows.append(
                    _paper_row(
                        speed, strategy, seed, hit,
                        detected_time_s=100.0 / speed + (0.0 if strategy == "v2v" else 0.5 + speed / 100),
                        first_ttc_s=2.6 + speed / 1000 if strategy == "v2v" else 1.5 + 1 / speed,
                        max_pressure_bar=140.0 + speed / 5 if strategy == "v2v" else 160.0 + speed / 2,
                        impact_speed_mps=impacts.get(speed, math.nan) if hit else math.nan,
                    )
                )  # fmt: skip
    folder.mkdir(parents=True)
    write_summary(folder, rows)
    grid = {"scene.av_speed_mph": list(range(10, 75, 5)), "run.strategy": ["v2v", "no_v2v"]}
    _manifest(folder, "paper", grid, replications)


@pytest.mark.parametrize("replications", [1, 3])
def test_the_paper_grid_states_table_2s_findings(tmp_path, replications) -> None:
    _table2_sweep(tmp_path / "paper", replications)
    write_findings(tmp_path / "paper")
    assert _headlines(tmp_path / "paper") == [
        "paper, `no_v2v`, paper scene: a collision at 60-70 mph (impact speeds 6.3, 10.5, 13.9 m/s), none at 10-55 mph;"
        " peak brake pressure 165-195 bar.",
        "paper, `v2v`, paper scene: no collision at any of the 13 tested speeds (10-70 mph); peak brake pressure 142-154 bar.",
        "paper: V2V gives the AV a valid TTC 0.60-1.20 s before its own sensor does at every tested speed; the first"
        " valid TTC is 2.61-2.67 s with V2V and 1.51-1.60 s without.",
    ]
    text = (tmp_path / "paper" / "report.md").read_text()
    assert "No findings" not in text
    assert "| 45 | 2.22 / 7.82 |" in text  # our Table 2 beside the paper's, formatted
    assert "nan" not in text.lower()
    assert ("replications gave identical results" in text) == (replications > 1)


def test_a_report_without_finished_runs_says_so(tmp_path) -> None:
    folder = tmp_path / "failed"
    folder.mkdir()
    write_summary(folder, [_paper_row(45.0, "v2v", 0, False, error="SumoError: boom")])
    write_findings(folder)
    assert _headlines(folder) == ["No findings: no finished runs."]


def _density_row(
    speed: float, strategy: str, seed: int, collisions: int, encounters: int, **values: object
) -> dict:
    row: dict = dict.fromkeys(FAMILIES["density"].columns, math.nan)  # a real row has every column
    row |= {
        "run_id": f"density_{speed:g}_{strategy}_{seed}", "scenario": "density", "speed_mph": speed,
        "strategy": strategy, "seed": seed, "collisions": collisions, "encounters": encounters,
        "conflicts": 1, "standstill_contacts": 0, "rear_end_conflicts": 0, "followed_episodes": 2,
        "messages_sent": 100, "error": "",
    }  # fmt: skip
    row.update(values)
    return row


def test_density_strategies_are_compared_speed_by_speed(tmp_path) -> None:
    rows = []
    for seed in range(4):
        rows.append(_density_row(20.0, "no_v2v", seed, 0, 20))
        rows.append(_density_row(20.0, "v2v", seed, 0, 20))
        rows.append(_density_row(50.0, "no_v2v", seed, 5, 10))
        rows.append(_density_row(50.0, "v2v", seed, 0, 10))
    folder = tmp_path / "strategies"
    folder.mkdir()
    write_summary(folder, rows)
    _manifest(folder, "s", {"scene.av_speed_mph": [20, 50], "run.strategy": ["no_v2v", "v2v"]}, 4)
    write_findings(folder)
    headline, paired = _headlines(folder)
    # Worked by hand: Wilson 0/n has upper bound z^2 / (n + z^2) (4.6 % for 80, 8.8 % for 40, 3.1 %
    # for 120); 20/40 is [35.2 %, 64.8 %] (every run 5/10: no extra variance, design effect 1).
    # Pooled no_v2v, 20/120 over 8 runs whose residuals e - p t are -3.33 (x4) and +3.33 (x4):
    # clustered variance 8/7 x 88.9 / 120^2 = 0.00705 against the binomial 0.00116, design effect
    # 6.10, so Wilson on 120 / 6.10 = 19.7 trials: [6.1 %, 38.1 %].
    assert headline == (
        "Random traffic, AV-pedestrian collisions per encounter, `v2v` against `no_v2v`, speed by speed:"
        " 20 mph 0.0 % [0.0 %, 4.6 %] (0/80) against 0.0 % [0.0 %, 4.6 %] (0/80);"
        " 50 mph 0.0 % [0.0 %, 8.8 %] (0/40) against 50.0 % [35.2 %, 64.8 %] (20/40)."
        " Lower with `v2v` at 50 mph; at the other speeds the 95 % intervals overlap"
        " (all speeds pooled: 0.0 % [0.0 %, 3.1 %] (0/120) against 16.7 % [6.1 %, 38.1 %] (20/120))."
    )
    # Paired by seed: within each speed every seed is alike, so every resample (within speed) gives
    # 0/120 - 20/120 = -16.7 points exactly. Independent (Newcombe): Wilson 0/120 is [0, 3.11 %],
    # 20/120 is [11.07 %, 24.33 %]; low -16.67 - (24.33 - 16.67) = -24.3, high -16.67 +
    # sqrt(3.11^2 + 5.60^2) = -10.3.
    assert paired == (
        "Random traffic, AV-pedestrian collisions per encounter, paired on 8 runs matched by seed, `v2v` minus"
        " `no_v2v`, all speeds pooled: the rates differ by -16.7 points; not decided: the"
        " pairing by planned pedestrian and AV needs every matched run's event table."
    )
    row = _paired_row(folder, "v2v", "no_v2v")
    assert (row["paired bootstrap 95 % (pp)"], row["independent 95 % (pp)"]) == (
        "[-16.7, -16.7]",
        "[-24.3, -10.3]",
    )
    assert (
        row["discordant pairs"] == "n/a"
    )  # no run files: the encounters cannot pair, and the bootstrap alone does not decide (a reviewer
    # found one missing file turned 'not resolved' into 'resolved' by falling back to it)


def _three_encounters(hits: set[tuple[str, str]]) -> pd.DataFrame:
    """A planted run's event table: AVs a1-a3 meet pedestrians p1-p3, colliding at 30 s on the
    (AV, pedestrian) pairs in `hits`."""
    pairs = (("a1", "p1"), ("a2", "p2"), ("a3", "p3"))
    return pd.DataFrame(
        {"kind": "encounter", "av_id": [a for a, _ in pairs], "other_id": [p for _, p in pairs],
         "collision_s": [30.0 if pair in hits else math.nan for pair in pairs],
         "own_detection_s": 29.0, "v2v_first_s": 28.0, "impact_speed_mps": 5.0, "t_s": 29.0,
         "min_ttc_s": 0.5, "peak_decel_mps2": math.nan}
    )  # fmt: skip


def test_encounters_pair_by_planned_pedestrian_and_av_for_mcnemar(tmp_path) -> None:
    """Planted: 6 seeds at 30 mph, each run with the same 3 encounters (AVs a1-a3 meeting p1-p3).
    no_v2v collides on (a1, p1) in seeds 0-4; v2v collides on (a1, p1) in seed 0 only and on
    (a2, p2) in seed 5: discordant 1 (v2v only) against 4 (no_v2v only), exact McNemar
    p = 2 x (1 + 5) / 2^5 = 0.375."""
    folder = tmp_path / "paired"
    (folder / "runs").mkdir(parents=True)
    rows = []
    for seed in range(6):
        for strategy in ("no_v2v", "v2v"):
            hits = (
                {("a1", "p1")}
                if (strategy == "no_v2v" and seed < 5) or (strategy == "v2v" and seed == 0)
                else set()
            )
            if strategy == "v2v" and seed == 5:
                hits = {("a2", "p2")}
            table = _three_encounters(hits)
            row = _density_row(30.0, strategy, seed, len(hits), 3)
            table.to_parquet(folder / "runs" / f"{row['run_id']}.parquet")
            rows.append(row)
    write_summary(folder, rows)
    _manifest(folder, "p", {"scene.av_speed_mph": [30], "run.strategy": ["no_v2v", "v2v"]}, 6)
    write_findings(folder)
    paired = _headlines(folder)[1]
    # Exact paired interval: b / (b + c) = 1/5 has the Clopper-Pearson interval [0.00505, 0.71642];
    # x (b + c) / n = 5/18 x (2t - 1): [-27.50, +12.02] points around (1 - 4) / 18 = -16.67.
    # Detectable: k = 7.8489, 5 background pairs: (k + sqrt(k^2 + 20k)) / 2 / 18 = 62.87 points.
    # Valid bounds (scipy's beta quantiles, apart): 1/18 at 97.5 % is [0.0007, 0.3059], 4/18 is
    # [0.0521, 0.5098]: [0.0007 - 0.5098, 0.3059 - 0.0521] = [-50.91, +25.38] points.
    # Sign flips over the runs: seeds 1-4 each -1, seed 5 +1 (seed 0 both collide): |sum| >= 3 in
    # 12 of the 32 patterns, 0.375 (each run holds one discordant pair, so McNemar's p again).
    assert paired == (
        "Random traffic, AV-pedestrian collisions per encounter, paired on 6 runs matched by seed, `v2v` minus"
        " `no_v2v`, all speeds pooled: 1 collided only with `v2v` and 4 only with `no_v2v` of 18 encounters"
        " paired by planned pedestrian and AV, -16.67 points per paired unit (exact McNemar p = 0.375);"
        " not resolved: McNemar p >= 0.05; not bounded: the valid interval is wider than 0.5 points."
    )
    row = _paired_row(folder, "v2v", "no_v2v")
    assert row["rate difference (pp)"] == "-16.7"  # (2 - 5) / 18
    assert row["discordant pairs"] == "1 / 4 of 18" and row["McNemar p"] == "0.375"
    assert row["conditional exact 95 % (pp)"] == "[-27.50, +12.02]"
    assert row["valid 95 % (pp)"] == "[-50.91, +25.38]"
    assert row["seed sign-flip p"] == "0.375" and row["detectable (pp)"] == "62.87"


def test_counts_never_get_negative_intervals(tmp_path) -> None:
    # The case: a mean count with a t interval of [-15300, 52448]; counts get Poisson ones.
    sent = [100, 40000, 100, 100, 52000, 100]
    assert mean_ci(sent)[1] < 0
    mean, low, high, n = count_ci(sent)
    assert n == 6 and 0 < low < mean < high
    # Garwood's exact values; no dispersion: the plain Poisson interval of the total.
    assert poisson_ci(0) == pytest.approx((0.0, 3.6889), abs=1e-4)
    assert poisson_ci(10) == pytest.approx((4.7954, 18.3904), abs=1e-4)
    assert count_ci([10]) == pytest.approx((10.0, 4.7954, 18.3904, 1), abs=1e-4)
    assert count_ci([5, 5]) == pytest.approx((5.0, 4.7954 / 2, 18.3904 / 2, 2), abs=1e-4)
    rows = [_density_row(30.0, "v2v", seed, 0, 5, messages_sent=value) for seed, value in enumerate(sent)]
    folder = tmp_path / "counts"
    folder.mkdir()
    write_summary(folder, rows)
    _manifest(folder, "c", {"run.strategy": ["v2v"]}, 6)
    write_findings(folder)
    text = (folder / "report.md").read_text()
    found = re.search(r"sent (\d+) \[(-?\d+), (-?\d+)\]", text)
    assert found is not None and int(found.group(2)) > 0


def test_identical_means_every_outcome_column() -> None:
    a = pd.DataFrame(
        {"run_id": ["a", "b"], "seed": [0, 9], "collision": [True, True], "min_gap_m": [0.0, 0.0]}
    )
    assert identical(a)
    assert not identical(a.assign(min_gap_m=[0.0, 1e-9]))
    assert not identical(a.iloc[:1])


def test_figures_are_named_after_the_folder_never_a_files_name(tmp_path) -> None:
    # Two sweeps calling themselves the same, one of them with a name that climbs out of the folder.
    for folder, name in (("first", "../../escape"), ("second", "../../escape")):
        _readme_grid(tmp_path / "root" / folder)
        manifest = json.loads((tmp_path / "root" / folder / "manifest.json").read_text())
        (tmp_path / "root" / folder / "manifest.json").write_text(json.dumps({**manifest, "sweep": name}))
    written = write_findings(tmp_path / "root")
    figures = sorted(p.name for p in (tmp_path / "root" / "figures").iterdir())
    assert figures == sorted(
        f"{f}_{s}_{k}.png"
        for f in ("first", "second")
        for s in ("no_v2v", "v2v")
        for k in ("heatmap", "lines")
    )
    assert all(path.resolve().is_relative_to((tmp_path / "root").resolve()) for path in written)
    assert not (tmp_path / "escape").exists() and not any(tmp_path.glob("**/escape*"))
    assert [s.slug for s in find_sweeps(tmp_path / "root")] == ["first", "second"]
    assert safe_slug("../../x y") == "x_y" and safe_slug("..") == "sweep"


def test_shares_are_pooled_rates_and_non_negative_means_stay_non_negative() -> None:
    from analysis.metrics import aggregate

    # V2V first in 0 of 10 encounters in one run and 3 of 10 in the other: pooled 3/20, never below 0.
    summary = pd.DataFrame(
        {
            "speed_mph": [30.0, 30.0],
            "strategy": ["v2v", "v2v"],
            "encounters": [10, 10],
            "v2v_first_encounters": [0, 3],
            "follower_min_gap_m": [0.2, 9.0],  # a gap: its t interval would reach below 0
            "lead_time_mean_s": [-2.0, 3.0],  # a lead time can be negative
            "error": ["", ""],
        }
    )
    row = aggregate(summary, ["speed_mph", "strategy"], declared()).iloc[0]
    assert row["v2v_first_rate"] == pytest.approx(0.15) and row["v2v_first_rate_low"] >= 0.0
    assert (row["v2v_first_rate_events"], row["v2v_first_rate_trials"]) == (3, 20)
    assert mean_ci([0.2, 9.0])[1] < 0.0 and row["follower_min_gap_m_low"] == 0.0
    assert row["lead_time_mean_s_low"] == pytest.approx(mean_ci([-2.0, 3.0])[1])
    assert row["lead_time_mean_s_low"] < 0.0


def test_a_swept_scene_quantity_states_where_the_first_ttc_jumps_and_the_collisions(tmp_path) -> None:
    """Planted: 30 and 60 mph x an inset 0, 0.3, 0.6, 0.7; V2V's first TTC 2.5 s below 0.65 and 8 s
    above; no_v2v collides at 60 mph at every value and at 30 mph only at 0.7."""
    rows, runs = [], {}
    for speed in (30.0, 60.0):
        for inset in (0.0, 0.3, 0.6, 0.7):
            for strategy in ("v2v", "no_v2v"):
                hit = strategy == "no_v2v" and (speed == 60.0 or inset == 0.7)
                ttc = (8.0 if inset > 0.65 else 2.5) if strategy == "v2v" else 1.5
                row = _paper_row(speed, strategy, 0, hit, first_ttc_s=ttc, detected_time_s=20.0 - ttc)
                row["run_id"] = f"{speed:g}_{strategy}_{inset}"
                rows.append(row)
                runs[row["run_id"]] = {"scene": {"ped_wait_inset_m": inset}}
    folder = tmp_path / "knife"
    folder.mkdir()
    write_summary(folder, rows)
    grid = {
        "scene.av_speed_mph": [30, 60],
        "scene.ped_wait_inset_m": [0.0, 0.3, 0.6, 0.7],
        "run.strategy": ["v2v", "no_v2v"],
    }
    manifest = {"sweep": "knife", "description": "planted", "replications": 1, "grid": grid, "runs": runs}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    write_findings(folder)
    assert _headlines(folder) == [
        "knife, `v2v`, paper scene against ped_wait_inset_m: the first valid TTC changes most at 30 mph between 0.6 and 0.7 (2.50 -> 8.00 s); 60 mph between 0.6 and 0.7 (2.50 -> 8.00 s).",
        "knife, `no_v2v`, paper scene against ped_wait_inset_m: collisions at 30 mph for ped_wait_inset_m 0.7; 60 mph at every tested value. With V2V: 0 collisions in 8 points.",
    ]
    text = (folder / "report.md").read_text()
    assert "| 30 | 0.7 | 8.00 | 6.50 | 150 | 12.5 |" in text  # the lead: 18.5 - 12.0 s


def test_the_warning_time_map_states_each_speeds_bracket_against_full_braking(tmp_path) -> None:
    """Planted: 20 and 60 mph x confirmation latency 0.1, 1.0 s; warnings 1.8/0.9 s at 20 mph (no
    collision / collision) and 1.5/0.6 s at 60 mph (both collide); full braking at 9 m/s^2 needs
    v/2a: 0.50 s at 20 mph, 1.49 s at 60 mph."""
    rows, runs = [], {}
    for speed, warnings in ((20.0, (1.8, 0.9)), (60.0, (1.5, 0.6))):
        for latency, warning in zip((0.1, 1.0), warnings, strict=True):
            hit = speed == 60.0 or latency == 1.0
            row = _paper_row(speed, "no_v2v", 0, hit, detected_time_s=16.0 - warning)
            row["run_id"] = f"{speed:g}_{latency}"
            rows.append(row)
            runs[row["run_id"]] = {"sensor": {"detection_latency_s": latency}}
    folder = tmp_path / "map"
    folder.mkdir()
    write_summary(folder, rows)
    grid = {"scene.av_speed_mph": [20, 60], "sensor.detection_latency_s": [0.1, 1.0]}
    manifest = {"sweep": "map", "description": "planted", "replications": 1, "grid": grid, "runs": runs}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    write_findings(folder)
    assert _headlines(folder) == [
        "map, `no_v2v`, paper scene, the AV's own warning time (strike time minus its first valid TTC) against the outcome: 20 mph a collision up to 0.90 s, none from 1.80 s (full braking needs 0.50 s); 60 mph a collision up to 1.50 s, at every tested warning (full braking needs 1.49 s)."
    ]
    assert (folder / "figures" / "map_warning_map.png").is_file()


def test_the_worst_case_search_picks_the_least_warning_among_placements_that_strike(tmp_path) -> None:
    """Planted: 30 and 60 mph x strike_lateral_m -0.3, 0; each placement run as no_v2v, v2v and with
    braking off. At 30 mph the -0.3 placement leaves less warning (0.8 s) but its unbraked run
    touches the pedestrian only 0.5 s after the strike time (the pedestrian walked into its side),
    so the worst valid one is 0 (1.6 s, no collision); at 60 mph -0.3 strikes unbraked with the AV's
    front (at the strike time) and leaves 1.2 s (a collision at 9.5 m/s)."""
    rows, runs = [], {}
    warnings = {(30.0, -0.3): 0.8, (30.0, 0.0): 1.6, (60.0, -0.3): 1.2, (60.0, 0.0): 1.5}
    for (speed, lateral), warning in warnings.items():
        for strategy, braking in (("no_v2v", True), ("v2v", True), ("no_v2v", False)):
            if not braking:
                hit = True
                side = speed == 30.0 and lateral == -0.3
                values = {"collision_time_s": 16.5 if side else 16.0}
            elif strategy == "no_v2v":
                hit = speed == 60.0 and lateral == -0.3
                values = {"detected_time_s": 16.0 - warning, "impact_speed_mps": 9.5 if hit else math.nan}
            else:
                hit, values = False, {"detected_time_s": 12.0, "first_ttc_s": 4.0}
            row = _paper_row(speed, strategy, 0, hit, **values)
            row["run_id"] = f"{speed:g}_{lateral}_{strategy}_{braking}"
            rows.append(row)
            runs[row["run_id"]] = {"scene": {"strike_lateral_m": lateral}, "braking": {"enabled": braking}}
    folder = tmp_path / "worst"
    folder.mkdir()
    write_summary(folder, rows)
    grid = {"scene.av_speed_mph": [30, 60], "scene.strike_lateral_m": [-0.3, 0.0],
            "run.strategy": ["no_v2v", "v2v", "no_v2v"], "braking.enabled": [True, True, False]}  # fmt: skip
    manifest = {"sweep": "worst", "description": "planted", "replications": 1, "grid": grid, "runs": runs}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    write_findings(folder)
    assert _headlines(folder) == [
        "worst, `no_v2v`, paper scene, worst case of 2 placements searched per speed (those where an unbraked AV's front strikes: 1-2): the least own warning is 30 mph 1.60 s (no collision); 60 mph 1.20 s (a collision at 9.5 m/s); collisions at 60 mph.",
        "worst, `v2v`, paper scene, in each speed's worst placement: no collision at any speed; first valid TTC 4.00 s, lead over the AV's own sensor 2.40-2.80 s.",
    ]
    text = (folder / "report.md").read_text()
    assert (
        "| 60 | strike_lateral_m -0.3 | 1.20 | collision, 9.5 m/s | no collision | 4.00 | 2.80 | 2 of 2 |"
        in text
    )
    # The worst placements are drawn on the warning-time map of the valid placements.
    assert "figures/worst_worst_map.png" in text and (folder / "figures" / "worst_worst_map.png").is_file()


def test_a_range_whose_ends_round_alike_is_one_value() -> None:
    from analysis.report import span_text

    assert span_text(2.121, 2.124) == "2.12 s"
    assert span_text(0.36, 1.10) == "0.36-1.10 s"
    assert span_text(111.2, 118.4, 0, " bar") == "111-118 bar"


def _flow_sweep(
    folder: Path, name: str, seeds: int, hit: Callable[[float, int, str], bool], **values: object
) -> Path:
    """Planted: flow 200 and 1800 veh/h/lane x no_v2v, v2v x `seeds` at 30 mph, each run the same
    3 encounters (_three_encounters), colliding on (a1, p1) where hit(flow, seed, strategy);
    `values` set on every row."""
    (folder / "runs").mkdir(parents=True)
    rows = []
    for flow in (200.0, 1800.0):
        for seed in range(seeds):
            for strategy in ("no_v2v", "v2v"):
                collided = hit(flow, seed, strategy)
                table = _three_encounters({("a1", "p1")} if collided else set())
                row = _density_row(
                    30.0, strategy, seed, int(collided), 3, flow_veh_per_h_per_lane=flow, **values
                )
                row["run_id"] = f"density_{flow:g}_{strategy}_{seed}"
                table.to_parquet(folder / "runs" / f"{row['run_id']}.parquet")
                rows.append(row)
    write_summary(folder, rows)
    grid = {"density.flow_veh_per_h_per_lane": [200, 1800], "run.strategy": ["no_v2v", "v2v"]}
    _manifest(folder, name, grid, seeds)
    return folder


def test_a_swept_traffic_key_gets_its_paired_comparison(tmp_path) -> None:
    """Planted: flow 200 and 1800 veh/h/lane x no_v2v, v2v x 3 seeds at 30 mph, each run the same
    3 encounters; no_v2v collides on (a1, p1) in two of the 1800 runs, v2v never: discordant 0 / 2
    of 18 pairs, McNemar p = 2 x 0.5^2 = 0.50; exact: Clopper-Pearson 0/2 is [0, 0.8419], so
    2/18 x (2t - 1) gives [-11.11, +7.60] points around -11.11."""
    folder = _flow_sweep(
        tmp_path / "flow",
        "f",
        3,
        lambda flow, seed, strategy: strategy == "no_v2v" and flow == 1800.0 and seed < 2,
    )
    write_findings(folder)
    (paired,) = [h for h in _headlines(folder) if "paired on" in h]
    assert paired == (
        "f: Random traffic, AV-pedestrian collisions per encounter, paired on 6 runs matched by seed, `v2v` minus"
        " `no_v2v`, the whole sweep pooled: 0 collided only with `v2v` and 2 only with `no_v2v` of 18 encounters"
        " paired by planned pedestrian and AV, -11.11 points per paired unit (exact McNemar p = 0.500);"
        " not resolved by the seeds' sign-flip test (the cells share their seeds)."
    )
    text = (folder / "report.md").read_text()
    assert "runs matched by seed, per flow (veh/h/lane)." in text  # the bootstrap resamples within each
    row = _paired_row(folder, "v2v", "no_v2v")
    assert row["rate difference (pp)"] == "-11.1"  # (0 - 2) / 18
    assert row["conditional exact 95 % (pp)"] == "[-11.11, +7.60]" and row["McNemar p"] == "0.500"
    assert row["valid 95 % (pp)"] == "[-38.09, +20.66]" and row["seed sign-flip p"] == "0.500"


def test_braking_episodes_pair_by_av_and_order_for_the_rear_end_question(tmp_path) -> None:
    """Planted: 4 seeds at 30 mph; in each run AVs a1 and a2 each have one followed braking episode
    (and a3 one without a follower, which is not a unit). v2v has a rear-end conflict behind a1 in
    seeds 0-2; v2v_full_brake behind a1 in seed 0 and behind a2 in seed 3. Units 8; discordant 2
    (v2v only: seeds 1, 2) against 1 (full brake only: seed 3), exact McNemar p = 2 x 4/8 -> 1.00."""
    folder = tmp_path / "rear"
    (folder / "runs").mkdir(parents=True)
    rows = []
    for seed in range(4):
        for strategy in ("v2v", "v2v_full_brake"):
            if strategy == "v2v":
                hits = {"a1"} if seed < 3 else set()
            else:
                hits = {"a1"} if seed == 0 else ({"a2"} if seed == 3 else set())
            episodes = pd.DataFrame(
                {"kind": "episode", "av_id": ["a1", "a2", "a3"], "other_id": ["f1", "f2", ""],
                 "t_s": [20.0, 30.0, 40.0], "samples": [50.0, 50.0, 0.0],
                 "rear_end_conflict": [a in hits for a in ("a1", "a2", "a3")], "peak_decel_mps2": math.nan}
            )  # fmt: skip
            table = pd.concat([_three_encounters(set()), episodes], ignore_index=True)
            row = _density_row(30.0, strategy, seed, 0, 3, rear_end_conflicts=len(hits), followed_episodes=2)
            table.to_parquet(folder / "runs" / f"{row['run_id']}.parquet")
            rows.append(row)
    write_summary(folder, rows)
    _manifest(folder, "r", {"scene.av_speed_mph": [30], "run.strategy": ["v2v", "v2v_full_brake"]}, 4)
    write_findings(folder)
    (rear,) = [
        h
        for h in _headlines(folder)
        if h.startswith("Does proportional braking lower the risk behind?") and "paired on" in h
    ]
    # Valid bounds (scipy's beta quantiles, apart): 2/8 at 97.5 % is [0.0221, 0.6942], 1/8 is
    # [0.0016, 0.5755]: [0.0221 - 0.5755, 0.6942 - 0.0016] = [-55.34, +69.26] points.
    assert (
        ": 2 had a rear-end conflict only with `v2v` and 1 only with `v2v_full_brake` of 8 followed episodes"
        " paired by braking AV and its k-th braking episode, +12.50 points per paired unit (exact McNemar"
        " p = 1.000); not resolved: McNemar p >= 0.05; not bounded"
    ) in rear
    row = _paired_row(folder, "v2v", "v2v_full_brake")
    assert row["valid 95 % (pp)"] == "[-55.34, +69.26]"
    # Over the runs: seeds 1, 2 each +1, seed 3 -1: an odd sum of three +-1, |sum| >= 1 always.
    assert row["seed sign-flip p"] == "1.000"


def _no_discordance_sweep(tmp_path: Path) -> Path:
    """Planted: 20 seeds, 100 encounters a run, no collision under either strategy."""
    folder = tmp_path / "bounded"
    (folder / "runs").mkdir(parents=True)
    rows = []
    for seed in range(20):
        for strategy in ("no_v2v", "v2v"):
            table = pd.DataFrame(
                {"kind": "encounter", "av_id": [f"a{i}" for i in range(100)],
                 "other_id": [f"p{i}" for i in range(100)], "collision_s": math.nan, "t_s": 29.0,
                 "own_detection_s": 29.0, "v2v_first_s": 28.0, "impact_speed_mps": math.nan,
                 "min_ttc_s": 3.0, "peak_decel_mps2": math.nan}
            )  # fmt: skip
            row = _density_row(30.0, strategy, seed, 0, 100)
            table.to_parquet(folder / "runs" / f"{row['run_id']}.parquet")
            rows.append(row)
    write_summary(folder, rows)
    _manifest(folder, "b", {"scene.av_speed_mph": [30], "run.strategy": ["no_v2v", "v2v"]}, 20)
    return folder


def test_a_difference_is_bounded_when_the_valid_interval_is_narrow(tmp_path) -> None:
    """2,000 pairs and no discordant one: the valid interval is +-(1 - 0.0125^(1/2000)) = +-0.219
    points, within the 0.5-point bar: bounded, though not resolved."""
    folder = _no_discordance_sweep(tmp_path)
    write_findings(folder)
    (paired,) = [h for h in _headlines(folder) if "paired on" in h and "collisions" in h]
    assert paired.endswith(
        ": none of 2000 encounters paired by planned pedestrian and AV collided under one strategy only;"
        " not resolved: no discordant pair; bounded: the valid interval is at most 0.5 points wide."
    )
    assert _paired_row(folder, "v2v", "no_v2v")["valid 95 % (pp)"] == "[-0.22, +0.22]"


def test_a_pilot_sizes_the_replications(tmp_path) -> None:
    """The planted pilot as a pilot: 2,000 pairs, none discordant, so Jeffreys planning shares
    0.5 / 2001 each; from 2,545 pairs on the valid interval stays within 0.5 points (a brute-force
    scan with scipy's beta quantiles, apart), at 100 pairs a seed: 26 replications. (The command
    `v2v-sim size` on it: tests/test_cli.py.)"""
    from scenarios.density.sizing import plan_sizes

    folder = _no_discordance_sweep(tmp_path)
    (row,) = [r for r in plan_sizes(folder) if r.cell == "all"]
    assert (row.seeds, row.pairs, row.b, row.c, row.pairs_needed, row.replications_needed) == (
        20, 2000, 0, 0, 2545, 26,
    )  # fmt: skip


def test_cells_that_share_seeds_are_not_counted_twice(tmp_path) -> None:
    """Planted: two flows x 4 seeds, the same outcome in both cells (as `no_v2v` is alike at any
    penetration): no_v2v collides on (a1, p1) in every run, v2v never. Pooled, McNemar counts 0 / 8
    discordant (p = 2 / 2^8 = 0.0078), but the 8 are 4 seeds twice: summed per seed the sign-flip
    test has 4 clusters of -2, p = 2 / 2^4 = 0.125. Not resolved."""
    folder = _flow_sweep(tmp_path / "shared", "s", 4, lambda flow, seed, strategy: strategy == "no_v2v")
    write_findings(folder)
    (paired,) = [h for h in _headlines(folder) if "paired on" in h]
    assert "0 collided only with `v2v` and 8 only with `no_v2v`" in paired
    assert "(exact McNemar p = 0.008)" in paired
    assert paired.endswith("; not resolved by the seeds' sign-flip test (the cells share their seeds).")
    assert _paired_row(folder, "v2v", "no_v2v")["seed sign-flip p"] == "0.125"


def test_a_sweep_on_its_g5_states_its_channel_load_pdr_and_dcc(tmp_path) -> None:
    """Planted: 25 % and 100 % equipped x 600 and 1800 veh/h/lane x no_v2v, v2v x 2 seeds on its_g5,
    every run of a cell alike: mean CBR 0.10 / 0.30 / 0.20 / 0.40 (p95 0.1 more), PDR at 100 m 0.95
    / 0.90 / 0.92 / 0.85 and at 200 m 0.70 / 0.60 / 0.65 / 0.50; at the busiest cell a DCC interval
    of 0.2 s and 5 ms of latency. The sentences name the lowest and highest cells and the ranges."""
    cells = {
        (0.25, 600.0): (0.10, 0.95, 0.70),
        (0.25, 1800.0): (0.30, 0.90, 0.60),
        (1.0, 600.0): (0.20, 0.92, 0.65),
        (1.0, 1800.0): (0.40, 0.85, 0.50),
    }
    rows = []
    for (share, flow), (cbr, pdr100, pdr200) in cells.items():
        for seed in range(2):
            for strategy in ("no_v2v", "v2v"):
                row = _density_row(
                    45.0, strategy, seed, 0, 10, equipped_share=share, flow_veh_per_h_per_lane=flow,
                    v2v_model="its_g5", cbr_mean=cbr, cbr_p95=cbr + 0.1, load_mean=2 * cbr,
                    packet_bytes_mean=400.0, pdr_50m=0.97, pdr_100m=pdr100, pdr_200m=pdr200,
                    latency_mean_ms=5.0 if cbr == 0.40 else 1.0, dcc_interval_mean_s=0.2 if cbr == 0.40 else 0.1,
                )  # fmt: skip
                row["run_id"] = f"density_{share:g}_{flow:g}_{strategy}_{seed}"
                rows.append(row)
    folder = tmp_path / "channel"
    folder.mkdir()
    write_summary(folder, rows)
    grid = {
        "density.equipped_share": [0.25, 1.0],
        "density.flow_veh_per_h_per_lane": [600, 1800],
        "run.strategy": ["no_v2v", "v2v"],
    }
    _manifest(folder, "c", grid, 2)
    write_findings(folder)
    headlines = _headlines(folder)
    assert headlines[:3] == [
        "c: the mean channel busy ratio is lowest at 25 % equipped, 600 veh/h/lane (0.10) and highest at"
        " 100 % equipped, 1800 veh/h/lane (0.40); its 95th percentile reaches 0.50 at most.",
        "c: the link model's PDR at 100 m, at the loads the packets met, is 0.85-0.95 over the cells; at"
        " 200 m 0.50-0.70.",
        "c: where the load is highest, DCC's mean interval between a vehicle's messages is 0.200 s (relaxed:"
        " 0.1 s) and a packet's mean latency 5.00 ms.",
    ]
    assert any("paired on 8 runs matched by seed, `v2v` minus `no_v2v`" in h for h in headlines)
    figures = (
        list((folder / "figures").glob("*.png"))
        if (folder / "figures").exists()
        else list(folder.rglob("*.png"))
    )
    names = {p.name for p in figures}
    assert any(n.endswith("_cbr.png") for n in names) and any(n.endswith("_pdr.png") for n in names)


ITS_G5_ROW = {
    "v2v_model": "its_g5", "cbr_mean": 0.2, "cbr_p95": 0.3, "load_mean": 0.25, "packet_bytes_mean": 400.0,
    "pdr_50m": 0.97, "pdr_100m": 0.93, "pdr_200m": 0.7, "latency_mean_ms": 1.0, "dcc_interval_mean_s": 0.1,
}  # fmt: skip


def test_a_sweep_and_its_its_g5_twin_state_how_the_answer_changes(tmp_path) -> None:
    """Planted twins (flow 200 / 1800 x no_v2v, v2v, the same 3 encounters a run). Ideal link, 3
    seeds: no_v2v collides on (a1, p1) at 1800 in seeds 0 and 1: 0 / 2 discordant of 18, -2/18 =
    -11.11 points, McNemar p = 2 x 0.5^2 = 0.500. its_g5: also at 1800 in seed 2 and at 200 in seed
    0: 0 / 4 of 18, -22.22 points, p = 2 x 0.5^4 = 0.125; the cells share seeds, so the seed-level
    sign-flip decides: per-seed differences -2, -1, -1, p = 2 / 2^3 = 0.25: neither resolved.
    With 6 seeds, the ideal link colliding at 1800 in every seed: 0 / 6 of 36 (-16.67 points,
    p = 2 / 2^6 = 0.031, and the sign flip likewise): resolved; the twin at seeds 0 and 1 only is
    not: resolved on the ideal link only."""
    root = tmp_path / "a"
    _flow_sweep(root / "f", "f", 3, lambda flow, seed, s: s == "no_v2v" and flow == 1800.0 and seed < 2)
    _flow_sweep(
        root / "f_its_g5", "f_its_g5", 3,
        lambda flow, seed, s: s == "no_v2v" and ((flow == 1800.0) or seed == 0),
        **ITS_G5_ROW,
    )  # fmt: skip
    write_findings(root)
    (sentence,) = [h for h in _headlines(root) if h.startswith("f\\_its\\_g5 against f")]
    assert sentence == (
        "f\\_its\\_g5 against f, Random traffic, AV-pedestrian collisions per encounter, `v2v` minus `no_v2v`:"
        " on the ideal link -11.11 points per paired unit (0 / 2 discordant of 18, exact McNemar p = 0.500),"
        " not resolved; on its_g5 -22.22 points per paired unit (0 / 4 discordant of 18, exact McNemar"
        " p = 0.125), not resolved: the same verdict on both channels."
    )
    root = tmp_path / "b"
    _flow_sweep(root / "g", "g", 6, lambda flow, seed, s: s == "no_v2v" and flow == 1800.0)
    _flow_sweep(
        root / "g_its_g5", "g_its_g5", 6,
        lambda flow, seed, s: s == "no_v2v" and flow == 1800.0 and seed < 2,
        **ITS_G5_ROW,
    )  # fmt: skip
    write_findings(root)
    (sentence,) = [h for h in _headlines(root) if h.startswith("g\\_its\\_g5 against g")]
    assert sentence == (
        "g\\_its\\_g5 against g, Random traffic, AV-pedestrian collisions per encounter, `v2v` minus `no_v2v`:"
        " on the ideal link -16.67 points per paired unit (0 / 6 discordant of 36, exact McNemar p = 0.031),"
        " resolved; on its_g5 -5.56 points per paired unit (0 / 2 discordant of 36, exact McNemar"
        " p = 0.500), not resolved: resolved on the ideal link only."
    )


def test_a_published_folder_recomputes_its_findings_from_series_parquet(tmp_path) -> None:
    """The density family writes series.parquet (every finished run's event table, with its run_id)
    beside the summary; a folder holding that file and no runs/ gives the same findings, and the
    file holds each run's table as runs/ did."""
    import shutil

    from scenarios.families import FAMILIES

    folder = _no_discordance_sweep(tmp_path)
    write_findings(folder)
    before = _headlines(folder)
    assert any("bounded: the valid interval is at most 0.5 points wide" in h for h in before)
    (written,) = FAMILIES["density"].figures(folder)
    assert written == folder / "series.parquet"
    table = pd.read_parquet(written)
    assert len(table) == 40 * 100 and table["run_id"].nunique() == 40
    one = table["run_id"].iloc[0]
    pd.testing.assert_frame_equal(
        table[table["run_id"] == one].drop(columns="run_id").reset_index(drop=True),
        pd.read_parquet(folder / "runs" / f"{one}.parquet"),
    )
    shutil.rmtree(folder / "runs")
    write_findings(folder)
    assert _headlines(folder) == before
