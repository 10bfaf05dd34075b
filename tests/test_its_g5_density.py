"""The its_g5 channel in real density runs (SUMO through libsumo): the radio layer's columns in the
summary, exact repetition, the read region changing nothing, and DCC throttling a loaded road."""

from __future__ import annotations

import json
import math

import pytest

from scenarios.config import RunConfig, apply_overrides
from scenarios.density.run import run_density
from v2v_controller.its_g5_channel import LINK_COLUMNS

pytestmark = pytest.mark.sumo


def _config(**v2v: object) -> RunConfig:
    return apply_overrides(
        RunConfig(),
        {
            "run": {"scenario": "density", "seed": 7, "strategy": "v2v"},
            "scene": {"av_speed_mph": 45.0},
            "road": {"length_m": 1200.0, "crossing_x_m": 400.0, "extra_crossings_x_m": [800.0]},
            "sensor": {"mount_height_m": 1.3},
            "density": {
                "duration_s": 25.0,
                "ped_rate_per_h": 480.0,
                "av_share": 0.2,
                "equipped_share": 1.0,
                "flow_veh_per_h_per_lane": 1800.0,
            },
            "v2v": {"model": "its_g5", **v2v},
        },
    )


@pytest.fixture(scope="module")
def loaded():
    return run_density(_config())


def _json(row: dict) -> str:
    return json.dumps(row, sort_keys=True, default=str)


@pytest.mark.slow
def test_the_summary_shows_the_radio_layer(loaded) -> None:
    row = loaded.summary
    assert row["error"] == "" and row["v2v_model"] == "its_g5"
    assert all(math.isfinite(float(row[c])) for c in LINK_COLUMNS)
    assert 0.05 < row["cbr_mean"] <= row["cbr_p95"] < 0.95
    assert 1.0 >= row["pdr_50m"] > row["pdr_100m"] > row["pdr_200m"] > 0.0
    assert row["cam_packets"] > 0 and row["cpm_packets"] > 0 and row["cpm_objects_mean"] > 1.0
    # Most packets go within ~1 ms; the few that wait at the DCC gate (up to T_off) lift the mean.
    assert row["latency_p95_ms"] > 0 and row["latency_mean_ms"] > 0
    # What reached the AVs: CPMs that carried pedestrians, drawn per AV (those still in flight at
    # the end are neither delivered nor lost).
    lost = row["messages_lost"] + row["messages_out_of_range"]
    assert row["messages_sent"] >= row["messages_delivered"] + lost
    assert 0 < row["messages_delivered"] < row["messages_sent"]
    assert row["messages_too_old"] == 0


@pytest.mark.slow
def test_it_repeats_exactly_and_the_read_region_changes_nothing(loaded) -> None:
    """Same seed, same summary; reading every vehicle every step (watch=False) gives the same run:
    the radio layer reads the whole fleet at its checks either way."""
    assert _json(run_density(_config()).summary) == _json(loaded.summary)
    assert _json(run_density(_config(), watch=False).summary) == _json(loaded.summary)


@pytest.mark.slow
def test_dcc_holds_the_cbr_below_what_the_road_would_load_without_it(loaded) -> None:
    free = run_density(_config(dcc="off")).summary
    held = loaded.summary
    assert free["dcc_interval_mean_s"] == 0.0 and free["dcc_dropped"] == 0
    assert held["dcc_interval_mean_s"] > 0.05
    assert held["cbr_p95"] <= free["cbr_p95"] + 1e-9
    assert held["cam_packets"] + held["cpm_packets"] < free["cam_packets"] + free["cpm_packets"]
    assert held["latency_mean_ms"] > free["latency_mean_ms"]  # the gate's wait is part of latency
