"""Sweep definitions: the grid's product and order, derived seeds, and one-line errors for bad files."""

from __future__ import annotations

import pandas as pd
import pytest

from scenarios.cli import main
from scenarios.config import RunConfig, apply_overrides
from scenarios.sweeps.spec import builtin_sweeps, parse_sweep, replication_seed, resolve_sweep
from v2v_controller.validation import ConfigError

pytestmark = pytest.mark.sumo  # runs real SUMO


def test_shipped_paper_sweep_is_the_papers_grid_with_single_run_ids() -> None:
    spec = resolve_sweep("paper")
    assert "paper" in builtin_sweeps() and spec.size == 26
    ids = [config.run_id() for config in spec.configs()]
    expected = [
        apply_overrides(
            RunConfig(), {"scene": {"av_speed_mph": speed}, "run": {"strategy": strategy}}
        ).run_id()
        for speed in range(10, 75, 5)
        for strategy in ("v2v", "no_v2v")
    ]
    assert ids == expected


def test_grid_is_a_product_in_file_order_with_replications_last() -> None:
    spec = parse_sweep(
        {
            "replications": 3,
            "base": {"run": {"seed": 7}},
            "grid": {"scene": {"av_speed_mph": [30, 50]}, "v2v": {"latency_s": [0.1, 0.5]}},
        },
        "t.toml",
    )
    configs = spec.configs()
    assert spec.size == len(configs) == 12
    cells = [(c.scene.av_speed_mph, c.v2v.latency_s) for c in configs]
    assert cells[:6] == [(30.0, 0.1)] * 3 + [(30.0, 0.5)] * 3
    seeds = [c.run.seed for c in configs[:3]]
    assert seeds[0] == 7 and len(set(seeds)) == 3  # replication 0 keeps the seed, others derive
    assert seeds[1:] == [replication_seed(7, 1), replication_seed(7, 2)]
    assert [c.run.seed for c in spec.configs()] == [c.run.seed for c in configs]  # deterministic
    assert len({c.run_id() for c in configs}) == 12


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"colour": "red"}, "colour"),
        ({"replications": 0}, "replications"),
        ({"grid": {"nope": {"x": [1]}}}, "grid.nope"),
        ({"grid": {"v2v": {"latency_s": []}}}, "grid.v2v.latency_s"),
        ({"grid": {"v2v": {"latency_s": [0.1, 0.1]}}}, "grid.v2v.latency_s"),
        ({"grid": {"scene": {"av_speed_mph": [45, 45.0]}}}, "grid.scene.av_speed_mph"),
        ({"grid": {"v2v": {"loss_probability": [0.5, 2.0]}}}, "v2v.loss_probability"),
        ({"grid": {"v2v": {"no_such_key": [1]}}}, "v2v.no_such_key"),
        ({"base": {"run": {"strategy": "brake_harder"}}}, "run.strategy"),
    ],
)
def test_malformed_definitions_name_the_key(data: dict, field: str) -> None:
    with pytest.raises(ConfigError) as error:
        parse_sweep(data, "bad.toml")
    assert error.value.field == field


def test_sweep_from_a_file_dry_run_then_run(tmp_path, capsys) -> None:
    definition = tmp_path / "latency.toml"
    definition.write_text(
        'name = "latency"\n[base.run]\nstrategy = "v2v"\n[grid.scene]\nav_speed_mph = [40]\n'
        "[grid.v2v]\nlatency_s = [0.1, 0.6]\n"
    )
    assert main(["sweep", str(definition), "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "2 runs" and "v2v.latency_s=0.6" in out[1]
    assert main(["sweep", str(definition), "--out", str(tmp_path / "out"), "--jobs", "1", "--quiet"]) == 0
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert sorted(summary["latency_s"]) == [0.1, 0.6] and (summary["strategy"] == "v2v").all()
    assert main(["sweep", str(tmp_path / "missing.toml"), "--dry-run"]) == 2


def test_a_linked_dimension_sets_its_keys_together() -> None:
    spec = parse_sweep(
        {
            "grid": {
                "scene": {"av_speed_mph": [30, 60]},
                "linked": {
                    "body": {
                        "scene.transmitter_length_m": [5.14, 8.5],
                        "scene.transmitter_width_m": [1.95, 2.5],
                    }
                },
            }
        },
        "linked.toml",
    )
    assert spec.size == 4
    bodies = [
        (c.scene.av_speed_mph, c.scene.transmitter_length_m, c.scene.transmitter_width_m)
        for c in spec.configs()
    ]
    assert bodies == [(30.0, 5.14, 1.95), (30.0, 8.5, 2.5), (60.0, 5.14, 1.95), (60.0, 8.5, 2.5)]
    assert spec.grid_table() == {
        "scene.av_speed_mph": [30, 60],
        "scene.transmitter_length_m": [5.14, 8.5],
        "scene.transmitter_width_m": [1.95, 2.5],
    }


@pytest.mark.parametrize(
    ("linked", "named"),
    [
        (
            {"body": {"scene.transmitter_length_m": [5.14, 8.5], "scene.transmitter_width_m": [1.95]}},
            "grid.linked.body",
        ),
        ({"body": {"nosuch.key": [1]}}, "grid.linked.body.nosuch.key"),
        ({"body": {"scene.transmitter_width_m": [-1.0]}}, "scene.transmitter_width_m"),
        ({"body": {"scene.transmitter_width_m": [2.0, 2.0]}}, "grid.linked.body"),
    ],
)
def test_a_bad_linked_dimension_is_named(linked: dict, named: str) -> None:
    with pytest.raises(ConfigError, match=named.replace(".", r"\.")):
        parse_sweep({"grid": {"linked": linked}}, "bad.toml")
