"""`v2v-sim bench --quick` runs every part on real SUMO and writes the documented JSON (times unasserted)."""

from __future__ import annotations

import json

import pytest

from scenarios.bench.crowd import CrowdSpec, run_crowd
from scenarios.bench.measure import scaling_exponent
from scenarios.bench.targets import TARGETS, evaluate
from scenarios.cli import main

pytestmark = pytest.mark.sumo  # runs real SUMO


@pytest.mark.slow
def test_bench_quick_writes_every_documented_field(tmp_path, capsys) -> None:
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--quiet", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    paper = result["paper"]
    for key in ("bare_libsumo_steps_per_s", "cosim_libsumo_steps_per_s", "cosim_traci_steps_per_s"):
        assert paper[key] > 0
    assert result["scaling"] and {"vehicles", "sumo_ms_per_step", "controller_ms_per_step"} <= set(
        result["scaling"][0]
    )
    # Simulated seconds per wall second: one 0.02 s step (the paper's) over the loop's median step.
    for row in result["scaling"] + result["density"]:
        assert row["sim_s_per_wall_s"] == pytest.approx(0.02 / (1e-3 * row["cosim_loop_ms_per_step"]))
    profile = result["density"][-1]["profile_ms_per_step"]
    assert profile["whole loop"] > 0 and profile["SUMO step"] > 0
    parts = sum(value for label, value in profile.items() if label != "whole loop")
    assert parts == pytest.approx(profile["whole loop"])  # the rest is what the named parts leave
    assert result["sweep_paper_wall_s"] > 0 and result["sweep_paper_runs"] == 2
    shown = capsys.readouterr().out
    assert "co-simulation, TraCI" in shown and "where a density step goes" in shown
    assert "simulated seconds per wall second" in shown
    # Every target of the issue, judged: value, target, unit, met (a script reads these).
    assert set(result["targets"]) == {t.name for t in TARGETS}
    for entry in result["targets"].values():
        assert {"value", "target", "unit", "met"} <= set(entry)
        if entry["value"] is not None:
            assert entry["met"] == (
                entry["value"] <= entry["target"] if entry["at_most"] else entry["value"] >= entry["target"]
            )
    assert result["targets"]["paper_loop_us_per_step"]["value"] == pytest.approx(
        1e6 / paper["cosim_libsumo_steps_per_s"]
    )
    assert result["throughput"]["density_power_runs"] == 1 and result["throughput"]["paper_runs"] == 2
    density = result["density"][0]
    assert density["sim_s_per_cpu_s"] == pytest.approx(0.02 / (1e-3 * density["cosim_cpu_ms_per_step"]))
    assert "targets (quiet machine" in shown


def test_crowded_road_senses_sends_and_brakes() -> None:
    spec = CrowdSpec(vehicles=120, pedestrians=3, av_every=3)
    timing = run_crowd(spec, steps=100, warmup_steps=10)
    assert timing.pedestrians == 3 and timing.avs == 40
    # Only the AVs and the vehicles near a pedestrian are read (3 crossings 467 m apart, 161 m reach);
    # pedestrians are seen, messages flow and AVs brake for them.
    assert 0 < max(timing.vehicles_read) < spec.vehicles
    assert timing.detections > 0 and timing.messages_delivered > 0 and timing.brake_decisions > 0
    assert len(timing.sumo_step_s) == len(timing.loop_step_s) == 100


def test_reading_only_vehicles_near_pedestrians_changes_nothing() -> None:
    """The context-subscription cull is exact: the same detections, messages and brake commands."""
    spec = CrowdSpec(vehicles=120, pedestrians=3, av_every=3)
    culled = run_crowd(spec, steps=80, warmup_steps=0)
    full = run_crowd(spec, steps=80, warmup_steps=0, watch=False)
    assert max(culled.vehicles_read) < max(full.vehicles_read)
    assert (culled.detections, culled.messages_delivered) == (full.detections, full.messages_delivered)
    assert culled.decisions == full.decisions and culled.decisions


def test_the_scaling_exponent_and_the_targets_have_known_answers() -> None:
    """A planted power law (cost = 0.003 vehicles^1.3) gives exponent 1.3; a planted result is
    judged entry by entry, and a figure not measured is None, neither met nor missed."""
    rows = [{"max_vehicles": v, "controller_cpu_ms_per_step": 0.003 * v**1.3} for v in (250, 500, 1000, 2000)]
    assert scaling_exponent(rows) == pytest.approx(1.3)
    assert scaling_exponent(rows[:1]) is None
    planted = {
        "density": [{"vehicles_target": 1000, "controller_cpu_over_sumo": 1.5, "sim_s_per_cpu_s": 0.5}],
        "density_scaling_exponent": 1.3,
        "paper": {"cosim_loop_us_per_step": 49.0},
        "throughput": {"density_power_runs_per_cpu_hour": 2500.0},
        "scaling": [],
    }
    judged = evaluate(planted)
    assert [judged[n]["met"] for n in (t.name for t in TARGETS)] == [True, False, False, True, True, None]
    assert judged["crowd_controller_over_sumo_1000"]["value"] is None
