"""SUMO's own voice: its warnings go to each run's log (runs/<run_id>.sumo.log) and their counts to
the summary, and a run in which SUMO dropped a body says so on the console. Planted: a route file
out of departure order, for which SUMO ignores the vehicle that departs earlier."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest

from scenarios.sumo.adapter import SumoLog, SumoOptions, SumoSession
from scenarios.sweeps.engine import sumo_notice
from sumo_net import build_network
from sumo_net.spec import RoadSpec

pytestmark = pytest.mark.sumo  # runs real SUMO


def _unsorted_routes(edge: str) -> str:
    return (
        f'<routes><vType id="car"/><route id="r" edges="{edge}"/>'
        '<vehicle id="late" type="car" route="r" depart="5"/>'
        '<vehicle id="early" type="car" route="r" depart="1"/></routes>'
    )


def test_a_route_file_out_of_order_is_in_the_log_not_on_the_console(capfd) -> None:
    import sumolib

    net = build_network(RoadSpec())
    edge = next(e.getID() for e in sumolib.net.readNet(str(net)).getEdges() if not e.isSpecial())
    with SumoSession(net, _unsorted_routes(edge), SumoOptions(0.02, 0)) as sim:
        for _ in range(400):
            sim.api.simulationStep()
    assert "ignoring 'early'" in sim.log.text
    assert sim.log.counts() == {"sumo_warnings": 1, "sumo_dropped": 1, "sumo_teleported": 0}
    assert "ignoring" not in capfd.readouterr().err  # SUMO's console stays quiet


def test_the_log_counts() -> None:
    log = SumoLog.of(
        "Warning: Person 'ped' was removed though being controlled by TraCI\n"  # the last run's
        "Warning: Teleporting vehicle 'a'; waited too long, lane='e_0', time=3.00.\n"
        "Warning: Vehicle 'b' collision with person 'p', lane=':mid_2_1', time=16.54, stage=move.\n"
        "Warning: Route file should be sorted by departure time, ignoring 'c'!\n"
        "Loading done.\n"
    )
    assert log.counts() == {"sumo_warnings": 3, "sumo_dropped": 1, "sumo_teleported": 1}
    assert "TraCI" not in log.text
    assert SumoLog().counts() == {"sumo_warnings": 0, "sumo_dropped": 0, "sumo_teleported": 0}
    row = {"run_id": "x", "sumo_dropped": 2, "sumo_teleported": 0}
    assert sumo_notice(row) == "v2v-sim: run x: SUMO dropped 2 bodies (runs/x.sumo.log)"
    assert sumo_notice({"run_id": "y", "sumo_dropped": 0, "sumo_teleported": float("nan")}) is None


def test_a_run_keeps_sumos_log_and_counts_it(tmp_path) -> None:
    out = tmp_path / "run"
    done = subprocess.run(
        [sys.executable, "-m", "scenarios.cli", "run", "--speed-mph", "70", "--strategy", "no_v2v",
         "--out", str(out), "--quiet"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    row = pd.read_csv(out / "summary.csv").iloc[0]
    (log,) = (out / "runs").glob("*.sumo.log")
    lines = [line for line in log.read_text().splitlines() if line.startswith("Warning:")]
    # SUMO reports the strike (collision.action = warn) and the AV's emergency braking.
    assert bool(row["collision"]) and row["sumo_warnings"] == len(lines) >= 1
    assert any("collision with person" in line for line in lines)
    assert row["sumo_dropped"] == 0 and row["sumo_teleported"] == 0
    assert "SUMO dropped" not in done.stderr
