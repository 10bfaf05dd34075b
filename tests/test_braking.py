"""The TTC-proportional braking law (eqs. 16-18), the pressure-to-deceleration map and the brake actuator."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from v2v_controller.braking import BrakeActuator, BrakingConfig, brake_pressure_bar, pressure_to_decel_mps2
from v2v_controller.ttc import NO_TTC_S
from v2v_controller.validation import ConfigError

STEP_S = 0.02

# --------------------------------------------------------------------------------------------------
# Eq. 17-18


@pytest.mark.parametrize(
    ("ttc_s", "expected_bar"),
    [
        pytest.param(6.0, 80.0, id="paper-example-6s-80bar"),
        pytest.param(0.0, 200.0, id="ttc0-full-pressure"),
        pytest.param(10.0, 0.0, id="ttc-max-is-a-zero-bar-decision"),
        pytest.param(5.0, 100.0, id="half"),
        pytest.param(2.5, 150.0, id="quarter"),
        pytest.param(9.99, pytest.approx(0.2), id="just-inside"),
        pytest.param(-1.0, 200.0, id="negative-ttc-clamped-to-full"),
        pytest.param(10.000001, None, id="just-beyond-ttc-max"),
        pytest.param(NO_TTC_S, None, id="no-ttc"),
        pytest.param(math.inf, None, id="infinite"),
    ],
)
def test_brake_pressure_default_law(ttc_s, expected_bar) -> None:
    got = brake_pressure_bar(ttc_s)
    if expected_bar is None:
        assert got is None
    else:
        assert got is not None
        assert got == expected_bar


def test_ttc_max_gives_a_decision_not_none() -> None:
    got = brake_pressure_bar(10.0, 10.0, 200.0)
    assert got is not None and got == 0.0


def test_brake_pressure_custom_limits() -> None:
    assert brake_pressure_bar(1.0, ttc_max_s=5.0, p_max_bar=100.0) == pytest.approx(80.0)
    assert brake_pressure_bar(5.5, ttc_max_s=5.0, p_max_bar=100.0) is None


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 10.0), st.floats(0.0, 10.0))
def test_brake_pressure_is_bounded_and_monotone(t1, t2) -> None:
    p1, p2 = brake_pressure_bar(t1), brake_pressure_bar(t2)
    assert p1 is not None and p2 is not None
    assert 0.0 <= p1 <= 200.0 and 0.0 <= p2 <= 200.0
    if t1 <= t2:
        assert p1 >= p2
    assert p1 == pytest.approx((10.0 - t1) / 10.0 * 200.0)


@settings(max_examples=100, deadline=None)
@given(st.floats(10.0, 1e6, exclude_min=True))
def test_beyond_ttc_max_is_no_decision(ttc_s) -> None:
    assert brake_pressure_bar(ttc_s) is None


# --------------------------------------------------------------------------------------------------
# Pressure -> deceleration


@pytest.mark.parametrize(
    ("pressure_bar", "expected_mps2"),
    [
        pytest.param(200.0, 9.0, id="p-max-max-decel"),
        pytest.param(100.0, 4.5, id="half"),
        pytest.param(0.0, 0.0, id="zero"),
        pytest.param(80.0, 3.6, id="paper-example-80bar"),
        pytest.param(300.0, 9.0, id="clipped-above-p-max"),
    ],
)
def test_pressure_to_decel_default(pressure_bar, expected_mps2) -> None:
    assert pressure_to_decel_mps2(pressure_bar, BrakingConfig()) == pytest.approx(expected_mps2)


def test_default_max_decel_is_9() -> None:
    assert BrakingConfig().max_decel_mps2 == 9.0


def test_pressure_to_decel_custom_config() -> None:
    config = BrakingConfig(p_max_bar=100.0, max_decel_mps2=6.0)
    assert pressure_to_decel_mps2(50.0, config) == pytest.approx(3.0)
    assert pressure_to_decel_mps2(150.0, config) == pytest.approx(6.0)


def test_negative_pressure_raises() -> None:
    with pytest.raises(ConfigError) as info:
        pressure_to_decel_mps2(-1.0, BrakingConfig())
    assert info.value.field == "pressure_bar"


# --------------------------------------------------------------------------------------------------
# Brake actuator


def test_actuator_default_passes_pressure_through() -> None:
    actuator = BrakeActuator(BrakingConfig())
    commands = [0.0, 50.0, 200.0, 120.0, 0.0, 80.0, 80.0, 0.0]
    for k, command in enumerate(commands):
        assert actuator.update(k * STEP_S, command) == command
        assert actuator.pressure_bar == command


def test_actuator_starts_at_zero() -> None:
    assert BrakeActuator(BrakingConfig(dead_time_s=0.1, rise_time_s=0.2)).pressure_bar == 0.0


@pytest.mark.parametrize("accumulate", [False, True], ids=["t=k*dt", "t+=dt"])
def test_actuator_dead_time_delays_by_five_steps(accumulate) -> None:
    actuator = BrakeActuator(BrakingConfig(dead_time_s=0.1))
    commands = [10.0 * (k % 7) + 5.0 for k in range(30)]
    t = 0.0
    outputs = []
    for k, command in enumerate(commands):
        time_s = t if accumulate else k * STEP_S
        outputs.append(actuator.update(time_s, command))
        t += STEP_S
    assert outputs[:5] == [0.0] * 5  # nothing has come through the dead time yet
    for k in range(5, len(commands)):
        assert outputs[k] == commands[k - 5], k


def test_actuator_dead_time_release_is_also_delayed() -> None:
    actuator = BrakeActuator(BrakingConfig(dead_time_s=0.1))
    outputs = [actuator.update(k * STEP_S, 200.0 if k < 10 else 0.0) for k in range(20)]
    assert outputs[14] == 200.0
    assert outputs[15] == 0.0


def test_actuator_rise_time_limits_the_rate() -> None:
    actuator = BrakeActuator(BrakingConfig(rise_time_s=0.2))
    max_step_bar = 200.0 / 0.2 * STEP_S  # 20 bar per step
    outputs = [actuator.update(0.0, 0.0)]
    outputs += [actuator.update(k * STEP_S, 200.0) for k in range(1, 16)]
    for before, after in itertools.pairwise(outputs):
        assert after - before <= max_step_bar + 1e-9
        assert after >= before
    assert outputs[1] == pytest.approx(20.0)
    assert outputs[9] == pytest.approx(180.0)
    assert outputs[9] < 200.0
    assert outputs[10] == pytest.approx(200.0)
    assert outputs[15] == 200.0


def test_actuator_release_is_immediate() -> None:
    actuator = BrakeActuator(BrakingConfig(rise_time_s=0.2))
    actuator.update(0.0, 0.0)
    for k in range(1, 12):
        actuator.update(k * STEP_S, 200.0)
    assert actuator.pressure_bar == pytest.approx(200.0)
    assert actuator.update(12 * STEP_S, 50.0) == 50.0  # partial release: at once
    assert actuator.update(13 * STEP_S, 0.0) == 0.0  # full release: at once


def test_actuator_rise_below_target_follows_target() -> None:
    # A small command is reached within one step if the rate allows it.
    actuator = BrakeActuator(BrakingConfig(rise_time_s=0.2))
    actuator.update(0.0, 0.0)
    assert actuator.update(STEP_S, 15.0) == pytest.approx(15.0)


def test_actuator_dead_time_then_rise() -> None:
    actuator = BrakeActuator(BrakingConfig(dead_time_s=0.1, rise_time_s=0.2))
    outputs = [actuator.update(k * STEP_S, 200.0) for k in range(20)]
    assert outputs[:5] == [0.0] * 5
    assert outputs[5] == pytest.approx(20.0)
    assert outputs[13] == pytest.approx(180.0)
    assert outputs[14] == pytest.approx(200.0)


# --------------------------------------------------------------------------------------------------
# Config validation


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        pytest.param({"dead_time_s": -0.1}, "braking.dead_time_s", id="negative-dead-time"),
        pytest.param({"rise_time_s": -1.0}, "braking.rise_time_s", id="negative-rise-time"),
        pytest.param({"p_max_bar": 0.0}, "braking.p_max_bar", id="zero-p-max"),
        pytest.param({"ttc_max_s": 0.0}, "braking.ttc_max_s", id="zero-ttc-max"),
        pytest.param({"ttc_max_s": float("nan")}, "braking.ttc_max_s", id="nan-ttc-max"),
        pytest.param({"max_decel_mps2": -9.0}, "braking.max_decel_mps2", id="negative-decel"),
        pytest.param({"no_brake_policy": "stop"}, "braking.no_brake_policy", id="unknown-policy"),
        pytest.param({"resume_accel_mps2": 0.0}, "braking.resume_accel_mps2", id="zero-resume-accel"),
        pytest.param({"enabled": "yes"}, "braking.enabled", id="non-bool-enabled"),
        pytest.param({"dead_time_s": "0.1"}, "braking.dead_time_s", id="string-dead-time"),
    ],
)
def test_braking_config_rejects(kwargs, field) -> None:
    with pytest.raises(ConfigError) as info:
        BrakingConfig(**kwargs)
    assert info.value.field == field
    assert field in str(info.value)


def test_braking_config_defaults() -> None:
    config = BrakingConfig()
    assert (config.ttc_max_s, config.p_max_bar, config.dead_time_s, config.rise_time_s) == (
        10.0,
        200.0,
        0.0,
        0.0,
    )
    assert config.no_brake_policy == "hold"
    assert config.enabled is True
    assert BrakingConfig(no_brake_policy="resume").no_brake_policy == "resume"
