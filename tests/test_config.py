"""Run configuration: defaults, overrides, coercion, digests, TOML loading and error messages."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from scenarios.config import MPH_TO_MPS, RunConfig, apply_overrides, from_dict, from_toml, load_config
from v2v_controller.ttc import AV_RADIUS_M
from v2v_controller.validation import ConfigError

# --------------------------------------------------------------------------------------------------
# Defaults, digest, run id


def test_defaults() -> None:
    config = RunConfig()
    assert config.run.strategy == "v2v"
    assert config.run.seed == 0
    assert config.run.step_length_s == 0.02
    assert config.scene.av_speed_mph == 45.0
    assert config.scene.av_speed_mps == pytest.approx(45.0 * 0.44704)
    assert MPH_TO_MPS == 0.44704
    assert config.scene.av_length_m == pytest.approx(2.0 * AV_RADIUS_M)
    assert config.road.lanes_per_direction == 2
    assert config.road.lane_width_m == pytest.approx(3.6576)
    assert config.braking.ttc_max_s == 10.0
    assert config.braking.p_max_bar == 200.0
    assert config.v2v.latency_s == 0.1
    assert config.v2v.loss_probability == 0.0
    assert config.ttc.overlap == "tau_plus"
    assert config.sensor.detection_latency_s == 0.1


def test_to_dict_has_every_table_of_its_family() -> None:
    core = {"run", "scene", "road", "sensor", "v2v", "braking", "ttc"}
    tables = RunConfig().to_dict()
    assert set(tables) == core  # the paper scene reads no family table
    assert tables["scene"]["av_speed_mph"] == 45.0
    density = from_dict({"run": {"scenario": "density"}})
    assert list(density.to_dict()) == [*sorted(core, key=list(tables).index), "density"]
    assert density.table("density") == from_dict({"run": {"scenario": "density"}, "density": {}}).table(
        "density"
    )


def test_a_family_table_of_another_family_is_checked_then_left_out() -> None:
    # A paper run reads no [density] table: it is validated (a typo still fails) and not held.
    paper = from_dict({"density": {"av_share": 0.5}})
    assert "density" not in paper.to_dict() and paper.run_id() == RunConfig().run_id()
    with pytest.raises(ConfigError) as info:
        from_dict({"density": {"av_shar": 0.5}})
    assert info.value.field == "density.av_shar" and "av_share" in str(info.value)
    with pytest.raises(ConfigError) as info:
        RunConfig().table("density")
    assert info.value.field == "density"


def test_a_hand_built_config_runs_with_its_familys_default_tables() -> None:
    from scenarios.config import resolve
    from scenarios.run_config import RunSettings

    by_hand = RunConfig(run=RunSettings(scenario="density"))
    assert by_hand.family_tables == ()
    assert resolve(by_hand) == from_dict({"run": {"scenario": "density"}})
    with pytest.raises(ConfigError) as info:
        resolve(RunConfig(run=RunSettings(scenario="densty")))
    assert info.value.field == "run.scenario"


def test_the_run_configuration_knows_no_family() -> None:
    # The next family must not edit the run configuration: it imports no family and no registry.
    import ast

    import scenarios.run_config as module

    tree = ast.parse(Path(module.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert not {m for m in imported if m.startswith("scenarios")}


def test_digest_is_stable_and_short() -> None:
    assert RunConfig().digest() == RunConfig().digest()
    assert re.fullmatch(r"[0-9a-f]{12}", RunConfig().digest())


def test_run_id_format() -> None:
    config = RunConfig()
    assert config.run_id() == f"45mph_v2v_{config.digest()[:8]}"


def test_override_changes_speed_digest_and_run_id() -> None:
    base = RunConfig()
    changed = apply_overrides(base, {"scene": {"av_speed_mph": 30}})
    assert changed.scene.av_speed_mph == 30.0
    assert changed.digest() != base.digest()
    assert changed.run_id() != base.run_id()
    assert changed.run_id().startswith("30mph_v2v_")
    assert base.scene.av_speed_mph == 45.0  # the base is untouched
    # Other values of the table are kept.
    assert changed.scene.av_start_distance_m == base.scene.av_start_distance_m


def test_int_is_coerced_to_float() -> None:
    as_int = apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 30}})
    as_float = apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 30.0}})
    assert isinstance(as_int.scene.av_speed_mph, float)
    assert as_int.digest() == as_float.digest()
    assert as_int.run_id() == as_float.run_id()


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("v2v", "latency_s", 0),
        ("braking", "dead_time_s", 0),
        ("road", "lane_width_m", 4),
        ("sensor", "range_m", 200),
    ],
)
def test_int_coercion_in_other_tables(table, key, value) -> None:
    a = apply_overrides(RunConfig(), {table: {key: value}})
    b = apply_overrides(RunConfig(), {table: {key: float(value)}})
    assert isinstance(getattr(getattr(a, table), key), float)
    assert a.digest() == b.digest()


def test_int_fields_stay_int() -> None:
    config = apply_overrides(RunConfig(), {"run": {"seed": 7}, "road": {"lanes_per_direction": 3}})
    assert config.run.seed == 7 and isinstance(config.run.seed, int)
    assert config.road.lanes_per_direction == 3


def test_override_equal_to_default_keeps_digest() -> None:
    assert apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 45}}).digest() == RunConfig().digest()
    assert apply_overrides(RunConfig(), {}).digest() == RunConfig().digest()


def test_strategy_override() -> None:
    config = apply_overrides(RunConfig(), {"run": {"strategy": "no_v2v"}})
    assert config.run.strategy == "no_v2v"
    assert config.run_id().startswith("45mph_no_v2v_")


# --------------------------------------------------------------------------------------------------
# Errors


def test_unknown_table() -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), {"bogus": {"x": 1}})
    assert info.value.field == "bogus"


def test_unknown_key() -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), {"scene": {"foo": 1}})
    assert info.value.field == "scene.foo"
    assert info.value.value == 1


def test_table_must_be_a_table() -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), {"scene": 5})
    assert info.value.field == "scene"


@pytest.mark.parametrize(
    "value",
    [
        pytest.param(0, id="zero"),
        pytest.param(-5, id="negative"),
        pytest.param("fast", id="string"),
        pytest.param(float("nan"), id="nan"),
        pytest.param(float("inf"), id="inf"),
        pytest.param(True, id="bool"),
    ],
)
def test_bad_speed(value) -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), {"scene": {"av_speed_mph": value}})
    assert info.value.field == "scene.av_speed_mph"


@pytest.mark.parametrize("strategy", ["V2V", "both", "", 1])
def test_strategy_must_be_known(strategy) -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), {"run": {"strategy": strategy}})
    assert info.value.field == "run.strategy"


@pytest.mark.parametrize("strategy", ["v2v", "no_v2v"])
def test_known_strategies(strategy) -> None:
    assert apply_overrides(RunConfig(), {"run": {"strategy": strategy}}).run.strategy == strategy


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"run": {"seed": -1}}, "run.seed"),
        ({"run": {"seed": 1.0}}, "run.seed"),
        ({"v2v": {"loss_probability": 1.5}}, "v2v.loss_probability"),
        ({"braking": {"no_brake_policy": "stop"}}, "braking.no_brake_policy"),
        ({"ttc": {"overlap": "half"}}, "ttc.overlap"),
        ({"road": {"crossing_x_m": 5.0}}, "road.crossing_x_m"),
        ({"sensor": {"fov_deg": 400}}, "sensor.fov_deg"),
    ],
)
def test_bad_values_in_other_tables(data, field) -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), data)
    assert info.value.field == field


@pytest.mark.parametrize(
    ("data", "field", "value_text"),
    [
        ({"scene": {"av_speed_mph": -5}}, "scene.av_speed_mph", "-5"),
        ({"scene": {"av_speed_mph": "fast"}}, "scene.av_speed_mph", "'fast'"),
        ({"scene": {"foo": 3}}, "scene.foo", "3"),
        ({"run": {"strategy": "both"}}, "run.strategy", "'both'"),
        ({"bogus": {"a": 1, "b": 2}}, "bogus", "{'a': 1, 'b': 2}"),
    ],
)
def test_error_message_is_one_line_with_field_and_value(data, field, value_text) -> None:
    with pytest.raises(ConfigError) as info:
        apply_overrides(RunConfig(), data)
    text = str(info.value)
    assert "\n" not in text
    assert field in text
    assert value_text in text
    assert text.startswith(field + ":")


# --------------------------------------------------------------------------------------------------
# TOML


def test_load_config(tmp_path: Path) -> None:
    path = tmp_path / "run.toml"
    path.write_text(
        '[run]\nstrategy = "no_v2v"\nseed = 3\n\n[scene]\nav_speed_mph = 30\n\n[v2v]\nlatency_s = 0\n'
    )
    config = load_config(path)
    assert config.run.strategy == "no_v2v"
    assert config.run.seed == 3
    assert config.scene.av_speed_mph == 30.0
    assert config.v2v.latency_s == 0.0
    expected = apply_overrides(
        RunConfig(),
        {
            "run": {"strategy": "no_v2v", "seed": 3},
            "scene": {"av_speed_mph": 30.0},
            "v2v": {"latency_s": 0.0},
        },
    )
    assert config.digest() == expected.digest()


def test_load_config_on_a_base(tmp_path: Path) -> None:
    path = tmp_path / "run.toml"
    path.write_text("[scene]\nav_speed_mph = 60\n")
    base = apply_overrides(RunConfig(), {"run": {"seed": 9}})
    config = load_config(path, base)
    assert config.run.seed == 9
    assert config.scene.av_speed_mph == 60.0


def test_load_empty_file_gives_defaults(tmp_path: Path) -> None:
    path = tmp_path / "empty.toml"
    path.write_text("")
    assert load_config(path).digest() == RunConfig().digest()


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.field == "--config"
    assert str(path) in str(info.value)


def test_directory_instead_of_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(tmp_path)
    assert info.value.field == "--config"


@pytest.mark.parametrize(
    "text",
    [
        pytest.param("[scene\nav_speed_mph = 30\n", id="unclosed-table"),
        pytest.param("[scene]\nav_speed_mph = \n", id="missing-value"),
        pytest.param("[scene]\nav_speed_mph = 30\nav_speed_mph = 40\n", id="duplicate-key"),
    ],
)
def test_malformed_toml(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.field == "--config"
    assert "malformed TOML" in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("name", "text", "field"),
    [
        ("nan.toml", "[scene]\nav_speed_mph = nan\n", "scene.av_speed_mph"),
        ("typo.toml", "[braking]\ndead_time = 0.1\n", "braking.dead_time"),
        # A top-level key is an unknown table.
        ("flat.toml", "seed = 1\n", "seed"),
    ],
    ids=["nan_speed", "unknown_key", "top_level_key"],
)
def test_toml_rejected_with_field(tmp_path: Path, name: str, text: str, field: str) -> None:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.field == field


@pytest.mark.parametrize(
    "data",
    [
        {},
        {"scene": {"av_speed_mph": 60}, "run": {"strategy": "no_v2v", "seed": 2**63 - 1}},
        {"run": {"scenario": "density"}, "sensor": {"mount_height_m": 1.3, "extra_units": []}},
        {"sensor": {"extra_units": [{"name": "corner", "mount_side": "right", "yaw_deg": -45}]}},
        {"road": {"extra_crossings_x_m": [200.0]}, "v2v": {"latency_distribution": "gamma"}},
        {"sensor": {"position_sigma_m": 1e-05, "velocity_sigma_mps": 0.1 + 0.2}},
    ],
)
def test_to_toml_reads_back_to_the_same_configuration(tmp_path, data) -> None:
    config = from_dict(data)
    path = tmp_path / "c.toml"
    path.write_text(config.to_toml())
    again = from_toml(path)
    assert again == config and again.run_id() == config.run_id()
    assert again.to_toml() == config.to_toml()


def test_the_shipped_examples_read_back_through_to_toml(tmp_path) -> None:
    for example in sorted((Path(__file__).parents[1] / "examples").glob("*.toml")):
        config = load_config(example)
        (tmp_path / example.name).write_text(config.to_toml())
        assert from_toml(tmp_path / example.name) == config


def test_docs_configuration_md_is_current() -> None:
    from scenarios.docgen.configuration import DOC_PATH, render

    assert DOC_PATH.read_text() == render(), "run: python -m scenarios.docgen.configuration"
