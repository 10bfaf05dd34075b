"""Every concept that grows has a room: a scenario family, a channel model, a strategy and a
measure are each one class (or one declaration) plus one registry line. Each test here registers a
test-only one, runs it end to end through a sweep (scenarios.sweep, as `v2v-sim sweep` does) and
finds it in the report, with a known answer computed another way."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import pandas as pd
import pytest

import scenarios
from analysis.metrics import Metric
from scenarios.density import measures
from scenarios.families import FAMILIES, register
from scenarios.family import RunResult, ScenarioFamily
from v2v_controller import channels as channel_models
from v2v_controller import strategy as strategies
from v2v_controller.channel import ChannelStats, Message
from v2v_controller.units import MPH_TO_MPS

pytestmark = pytest.mark.sumo


def _sweep_file(folder: Path, text: str) -> Path:
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def _report(out: Path) -> str:
    return (out / "report.md").read_text()


# A toy family -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ApproachTable:
    """[toy_approach]: the family's own table, declared by the family alone."""

    distance_m: float = 500.0


class ApproachFamily(ScenarioFamily):
    """A test's family: when an unbraked AV reaches the crossing, in closed form (no SUMO)."""

    name = "toy_approach"
    description = "an unbraked AV's arrival at the crossing"
    tables = MappingProxyType({"toy_approach": ApproachTable})
    columns = (
        "run_id", "scenario", "speed_mph", "strategy", "latency_s", "latency_distribution",
        "loss_probability", "seed", "arrival_s", "error",
    )  # fmt: skip
    metrics = (Metric("arrival_s", "s", "mean", "time for an unbraked AV to reach the crossing"),)

    def run(self, config: Any, cache_dir: Path | None = None, **options: Any) -> RunResult:
        distance_m = config.table("toy_approach").distance_m
        arrival_s = distance_m / config.scene.av_speed_mps
        series = pd.DataFrame({"t_s": [0.0, arrival_s], "av_x_m": [0.0, distance_m]})
        row = {**self.identity(config), "arrival_s": arrival_s, "error": ""}
        return RunResult(config.run_id(), config, series, row)

    def recheck(self, config: Any, series: pd.DataFrame, row: dict[str, Any]) -> list[str]:
        return [] if math.isclose(series["t_s"].iloc[-1], row["arrival_s"]) else ["arrival_s"]


@pytest.fixture
def toy_family() -> Iterator[ScenarioFamily]:
    family = register(ApproachFamily())
    yield family
    del FAMILIES[family.name]


def test_a_toy_family_runs_through_a_sweep_and_into_the_report(tmp_path, toy_family) -> None:
    spec = _sweep_file(
        tmp_path,
        'name = "toy"\ndescription = "a toy family"\n[base.run]\nscenario = "toy_approach"\n'
        "[base.toy_approach]\ndistance_m = 250\n[grid.scene]\nav_speed_mph = [20, 40]\n",
    )
    result = scenarios.sweep(spec, tmp_path / "out", jobs=1)
    assert result.ok and list(result.summary.columns) == list(toy_family.columns)
    arrivals = dict(zip(result.summary["speed_mph"], result.summary["arrival_s"], strict=True))
    # Known answer: its own table's 250 m at 20 mph (8.9408 m/s) and at 40 mph.
    assert arrivals[20.0] == pytest.approx(250.0 / (20 * 0.44704)) and arrivals[40.0] == pytest.approx(
        13.98, abs=0.01
    )
    assert all(run_id.startswith("toy_approach_") for run_id in result.summary["run_id"])
    report = _report(tmp_path / "out")
    assert "toy: a toy family" in report and "arrival_s" in report and "27.96" in report
    again = scenarios.sweep(spec, tmp_path / "out", jobs=1)  # resumed: every record trusted
    assert again.ran == 0 and again.reused == 2


# A toy channel model ------------------------------------------------------------------------------


class InstantChannel:
    """A test's channel model: every message arrives at once, is never lost, at any range."""

    def __init__(self, config: Any, rng: Any) -> None:
        self.config = config
        self.stats = ChannelStats()
        self._held: dict[str, list[Message]] = {}

    def broadcast_many(self, sends: list, receivers: list, time_s: float) -> None:
        for sender, detections in sends:
            for receiver in receivers:
                if receiver.vehicle_id == sender.vehicle_id:
                    continue
                for detection in detections:
                    self.stats.sent += 1
                    message = Message(
                        sender.vehicle_id, receiver.vehicle_id, time_s, time_s, self.stats.sent, detection
                    )
                    self._held.setdefault(receiver.vehicle_id, []).append(message)

    def deliver(self, receiver_id: str, time_s: float) -> list[Message]:
        got = self._held.pop(receiver_id, [])
        self.stats.delivered += len(got)
        return got


@pytest.fixture
def instant_channel() -> Iterator[str]:
    channel_models.register_channel_model("toy_instant", InstantChannel)
    yield "toy_instant"
    del channel_models.CHANNEL_MODELS["toy_instant"]


def test_a_toy_channel_model_runs_through_a_sweep_and_into_the_report(tmp_path, instant_channel) -> None:
    spec = _sweep_file(
        tmp_path,
        'name = "channels"\ndescription = "two channel models"\n[base.scene]\nav_speed_mph = 60\n'
        '[base.run]\nstrategy = "v2v"\n[base.v2v]\nlatency_s = 0.5\n'
        '[grid.v2v]\nmodel = ["abstract", "toy_instant"]\n',
    )
    result = scenarios.sweep(spec, tmp_path / "out", jobs=1)
    assert result.ok and len(result.summary) == 2
    manifest_runs = pd.read_json(tmp_path / "out" / "manifest.json", typ="series")["runs"]
    model_of = {run_id: config["v2v"]["model"] for run_id, config in manifest_runs.items()}
    first = {
        model_of[r]: t
        for r, t in zip(result.summary["run_id"], result.summary["v2v_first_arrival_s"], strict=True)
    }
    # Known answer: the same first broadcast, 0.5 s later through the abstract link than at once.
    assert first["abstract"] - first["toy_instant"] == pytest.approx(0.5, abs=1e-9)
    report = _report(tmp_path / "out")
    assert "v2v.model" in report and "toy\\_instant" in report


def test_a_toy_channel_model_gridded_in_traffic_reaches_the_report(tmp_path, instant_channel) -> None:
    # A text-valued grid key in a density sweep: the report tables it (it cannot draw a rate
    # against it), it does not fail.
    sweep = DENSITY_SWEEP.replace(
        '[grid.run]\nstrategy = ["v2v"]\n', '[grid.v2v]\nmodel = ["abstract", "toy_instant"]\n'
    )
    result = scenarios.sweep(_sweep_file(tmp_path, sweep), tmp_path / "out", jobs=1)
    assert result.ok and len(result.summary) == 2
    lost = dict(zip(result.summary["run_id"], result.summary["messages_out_of_range"], strict=True))
    assert sorted(lost.values())[0] == 0  # the toy model has no range limit, and counts none
    report = _report(tmp_path / "out")
    assert "v2v.model" in report and "toy\\_instant" in report


# A toy strategy -----------------------------------------------------------------------------------


class HalfBraking:
    """A test's braking law: half of P_max at once at the first brake decision."""

    name = "half"

    def pressure_bar(self, ttc_s: float, ttc_max_s: float, p_max_bar: float) -> float | None:
        full = strategies.FULL.pressure_bar(ttc_s, ttc_max_s, p_max_bar)
        return None if full is None else 0.5 * full


@pytest.fixture
def half_brake() -> Iterator[strategies.Strategy]:
    strategy = strategies.register_strategy(
        strategies.Strategy(
            "toy_half_brake",
            True,
            "V2V, half pressure at once",
            HalfBraking(),
            label="with V2V, half pressure",
            colour="tab:red",
            line_style="-.",
            order=3,
        )
    )
    yield strategy
    del strategies.STRATEGIES[strategy.name]


def test_a_toy_strategy_runs_through_a_sweep_and_into_the_report(tmp_path, half_brake) -> None:
    spec = _sweep_file(
        tmp_path,
        'name = "strategies"\ndescription = "a toy strategy"\n[grid.scene]\nav_speed_mph = [45]\n'
        '[grid.run]\nstrategy = ["no_v2v", "v2v", "toy_half_brake"]\n',
    )
    result = scenarios.sweep(spec, tmp_path / "out", jobs=1)
    row = result.summary.set_index("strategy").loc["toy_half_brake"]
    # Known answer: its law's only pressure is half of braking.p_max_bar (200 bar).
    assert row["max_pressure_bar"] == pytest.approx(100.0)
    assert "`toy_half_brake`, paper scene: no collision" in _report(tmp_path / "out")


# A toy measure ------------------------------------------------------------------------------------


@pytest.fixture
def doubled_measure() -> Iterator[Metric]:
    metric = measures.register_measure(
        Metric(
            "toy_avs_seen_doubled",
            "1",
            "mean",
            "twice the AVs seen (a test's)",
            compute=lambda m: 2 * len(m.avs),
        )
    )
    yield metric
    measures.EXTRA.remove(metric)


DENSITY_SWEEP = """name = "measure"
description = "a toy measure"
[base.run]
scenario = "density"
[base.road]
length_m = 600.0
crossing_x_m = 300.0
[base.density]
duration_s = 20.0
ped_rate_per_h = 600.0
av_share = 0.5
[grid.scene]
av_speed_mph = [30]
[grid.run]
strategy = ["v2v"]
"""


def test_a_toy_measure_runs_through_a_sweep_and_into_the_report(tmp_path, doubled_measure) -> None:
    result = scenarios.sweep(_sweep_file(tmp_path, DENSITY_SWEEP), tmp_path / "out", jobs=1)
    row = result.summary.iloc[0]
    assert list(result.summary.columns)[-2:] == ["toy_avs_seen_doubled", "error"]
    # Known answer: another column of the same row.
    assert row["avs_seen"] > 0 and row["toy_avs_seen_doubled"] == 2 * row["avs_seen"]
    report = _report(tmp_path / "out")
    assert "Measures added to the density family" in report
    assert f"| v2v | 30 | 1 | {2 * row['avs_seen']:.2f} |" in report  # the table shows the known answer


@pytest.fixture
def paper_measure() -> Iterator[Metric]:
    from scenarios.paper import measures as paper_measures

    metric = paper_measures.register_measure(
        Metric(
            "toy_steps_doubled", "1", "mean", "twice the run's steps (a test's)", compute=lambda s: 2 * len(s)
        )
    )
    yield metric
    paper_measures.MEASURE_SET.extra.remove(metric)


def test_a_toy_measure_of_the_paper_family_runs_through_a_sweep_and_into_the_report(
    tmp_path, paper_measure
) -> None:
    spec = _sweep_file(
        tmp_path,
        'name = "paper_measure"\n[grid.scene]\nav_speed_mph = [45]\n[grid.run]\nstrategy = ["v2v"]\n',
    )
    result = scenarios.sweep(spec, tmp_path / "out", jobs=1)
    row = result.summary.iloc[0]
    assert list(result.summary.columns)[-2:] == ["toy_steps_doubled", "error"]
    assert row["toy_steps_doubled"] == 2 * row["steps"]  # known answer: another column
    assert "Measures added to the paper family" in _report(tmp_path / "out")
    again = scenarios.sweep(spec, tmp_path / "out", jobs=1)  # its recheck recomputes the measure too
    assert again.reused == 1


def test_speed_units_are_defined_once() -> None:
    assert MPH_TO_MPS == 0.44704
