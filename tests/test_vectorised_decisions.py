"""The array code of a step's decisions equals the scalar reference bit for bit (issue 27 part 4):
the sphere TTC (ttc.time_to_collision_many against ttc.time_to_collision) on 20,000 random cases
built to hit every branch of eqs. 11-15, and controller.decide_all against AVController.decide
on many AVs over many steps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import ChannelConfig, Message
from v2v_controller.controller import AVController, AVDecision, TTCConfig, decide_all
from v2v_controller.sensor import Detection, SensorConfig
from v2v_controller.strategy import STRATEGIES
from v2v_controller.ttc import NO_TTC_S, time_to_collision, time_to_collision_many
from v2v_controller.world import VehicleState, WorldSnapshot

CASES = 20_000


def _cases(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Random pairs, a quarter each: on a collision course ahead (eq. 15), overlapping now (eq. 14),
    touching exactly (eq. 13: the pedestrian at R_r along x), anything (mostly eqs. 11-12), with
    some at no relative motion (a = 0) and some velocities on a coarse grid (exact ties)."""
    n = CASES
    kind = np.arange(n) % 4
    r_av = rng.uniform(0.5, 4.5, n)
    r_ped = rng.uniform(0.2, 2.0, n)
    r_r = r_av + r_ped
    x_av = rng.uniform(-500.0, 500.0, (n, 2))
    v_av = rng.normal(0.0, 12.0, (n, 2))
    v_ped = rng.normal(0.0, 1.5, (n, 2))
    offset = rng.uniform(-80.0, 80.0, (n, 2))
    ahead = kind == 0  # the pedestrian where the AV will be, within R_r of its path
    t = rng.uniform(0.1, 10.0, n)
    offset[ahead] = ((v_av - v_ped) * t[:, None])[ahead] + rng.uniform(-0.9, 0.9, (n, 2))[ahead] * r_r[
        ahead, None
    ]
    inside = kind == 1
    offset[inside] = rng.uniform(-0.7, 0.7, (n, 2))[inside] * r_r[inside, None]
    touching = kind == 2
    offset[touching] = np.column_stack([r_r, np.zeros(n)])[touching]
    still = rng.random(n) < 0.05
    v_ped[still] = v_av[still]
    grid = rng.random(n) < 0.1
    v_av[grid] = np.round(v_av[grid])
    v_ped[grid] = np.round(v_ped[grid])
    return x_av, v_av, x_av + offset, v_ped, r_av, r_ped


@pytest.mark.parametrize("overlap", ["tau_plus", "zero"])
def test_the_vectorised_sphere_ttc_equals_the_scalar_one_bit_for_bit(overlap: str) -> None:
    x_av, v_av, x_ped, v_ped, r_av, r_ped = _cases(np.random.default_rng(27))
    many = time_to_collision_many(x_av, v_av, x_ped, v_ped, r_av, r_ped, overlap)  # type: ignore[arg-type]
    one = np.array(
        [
            time_to_collision(x_av[i], v_av[i], x_ped[i], v_ped[i], r_av[i], r_ped[i], overlap)  # type: ignore[arg-type]
            for i in range(CASES)
        ]
    )
    assert np.array_equal(many.view(np.int64), one.view(np.int64))
    # Every branch was taken: no TTC, zero, and positive TTCs in numbers.
    assert (one == NO_TTC_S).sum() > 1000
    assert (one == 0.0).sum() > 500
    assert ((one > 0.0) & (one < NO_TTC_S)).sum() > 4000


def _controller(av_id: str, strategy: str, overlap: str) -> AVController:
    return AVController(
        av_id,
        STRATEGIES[strategy],
        BrakingConfig(),
        TTCConfig(overlap=overlap),  # type: ignore[arg-type]
        ChannelConfig(),
        SensorConfig(),
        15.0,
        0.02,
    )


def _detection(
    observer: str, ped: str, x_m: float, rng: np.random.Generator, measured_s: float, on_road: bool
) -> Detection:
    vy = float(rng.choice([-1.4, 0.0, 1.4]))
    return Detection(
        observer, ped, "pedestrian", float(x_m), float(rng.uniform(-8, 8)), 0.0, vy, measured_s, 1.0, on_road
    )


def _same(a: AVDecision, b: AVDecision) -> bool:
    return all(
        (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)) or x == y
        for x, y in zip(a, b, strict=True)
    )


@pytest.mark.parametrize("overlap", ["tau_plus", "zero"])
def test_decide_all_gives_each_av_the_decision_decide_gives(overlap: str) -> None:
    rng = np.random.default_rng(2027)
    avs = [f"av{k:03d}" for k in range(120)]
    strategies = ["v2v" if k % 3 else "no_v2v" for k in range(len(avs))]
    scalar = {av: _controller(av, s, overlap) for av, s in zip(avs, strategies, strict=True)}
    batched = {av: _controller(av, s, overlap) for av, s in zip(avs, strategies, strict=True)}
    x = rng.uniform(0.0, 2000.0, len(avs))
    lane_y = rng.choice([-5.4, -1.8, 1.8, 5.4], len(avs))
    speed = rng.uniform(0.0, 20.0, len(avs))
    peds = [f"p{k}" for k in range(12)]
    compared = braking = 0
    for step in range(150):
        time_s = round(step * 0.02, 10)
        vehicles = tuple(
            VehicleState(av, float(x[k]), float(lane_y[k]), 90.0, float(speed[k]), 0.0, 4.5, 1.8, 1.5)
            for k, av in enumerate(avs)
            if rng.random() > 0.02  # now and then an AV is away
        )
        # a third of the AVs on a bend: their TTCs follow the path (computed one by one)
        bend = np.column_stack([np.arange(0.0, 120.0, 2.0), 0.004 * np.arange(0.0, 120.0, 2.0) ** 2])
        paths = {v.vehicle_id: bend + np.array([v.x_m - 2.25, v.y_m]) for v in vehicles[::3]}
        snapshot = WorldSnapshot(time_s, vehicles, (), paths=paths)
        calls_s, calls_b = [], []
        for k, av in enumerate(avs):
            own = None
            messages: list[Message] = []
            if rng.random() < 0.3:
                own = [
                    _detection(av, p, x[k] + rng.uniform(-5, 60), rng, time_s, rng.random() < 0.9)
                    for p in rng.choice(peds, int(rng.integers(0, 4)), replace=False).tolist()
                ]
            for p in rng.choice(peds, int(rng.integers(0, 3)), replace=False).tolist():
                measured = time_s - float(rng.choice([0.0, 0.1, 0.5, 1.5]))
                payload = _detection("sender", p, x[k] + rng.uniform(-5, 80), rng, measured, True)
                messages.append(Message("sender", av, measured, time_s, 0, payload))
            touching = bool(rng.random() < 0.005)
            calls_s.append((scalar[av], own, messages, touching))
            calls_b.append((batched[av], own, messages, touching))
        expected = {}
        for controller, own, messages, touching in calls_s:
            decision = controller.decide(snapshot, own, messages, touching)
            if decision is not None:
                expected[controller.av_id] = decision
        got = decide_all(calls_b, snapshot)
        assert list(got) == list(expected)  # the same AVs, in the same order
        for av, decision in expected.items():
            assert _same(got[av], decision), (step, av, got[av], decision)
            compared += 1
            braking += decision.brake_decision
        # the AVs move on as commanded, so the actuators' histories matter too
        for k, av in enumerate(avs):
            if av in expected:
                speed[k] = expected[av].cmd_speed_mps
                x[k] += speed[k] * 0.02
    assert compared > 15_000
    assert braking > 500
