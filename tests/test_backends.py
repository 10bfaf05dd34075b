"""One co-simulation, two couplings: libsumo in-process and TraCI over a socket give the same run."""

from __future__ import annotations

import pandas as pd
import pytest

from scenarios.config import RunConfig, apply_overrides
from scenarios.paper.run import run_paper_scene
from scenarios.sumo.adapter import GuiOptions, SumoSession
from v2v_controller.validation import ConfigError

pytestmark = pytest.mark.sumo  # runs real SUMO


def test_libsumo_and_traci_give_identical_series_and_summary() -> None:
    # Random latency and loss, so that the seeded streams are exercised too.
    config = apply_overrides(
        RunConfig(),
        {
            "scene": {"av_speed_mph": 40},
            "run": {"strategy": "v2v", "seed": 11},
            "v2v": {"latency_distribution": "gamma", "latency_s": 0.2, "loss_probability": 0.3},
        },
    )
    in_process = run_paper_scene(config, backend="libsumo")
    over_socket = run_paper_scene(config, backend="traci")
    assert len(in_process.series) > 1000
    assert in_process.series["v2v_messages"].sum() > 0  # the channel carried messages
    pd.testing.assert_frame_equal(in_process.series, over_socket.series, check_exact=True)
    assert in_process.summary == over_socket.summary


def test_unknown_backend_and_gui_without_traci_are_config_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match="--backend"):
        SumoSession(tmp_path / "x.net.xml", "", None, backend="sumo")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="--gui"):
        SumoSession(tmp_path / "x.net.xml", "", None, backend="libsumo", gui=GuiOptions())  # type: ignore[arg-type]


def test_a_replication_seed_above_2_31_starts_sumo() -> None:
    # Replications derive 32-bit seeds; SUMO's --seed is a signed 32-bit integer.
    from scenarios.sumo.adapter import SumoOptions, SumoSession
    from sumo_net import RoadSpec, build_network

    options = SumoOptions(0.02, 3031610183)
    assert options.arguments()[options.arguments().index("--seed") + 1] == str(3031610183 - 2**31)
    with SumoSession(build_network(RoadSpec()), "<routes/>\n", options) as sim:
        assert sim.step() > 0.0
