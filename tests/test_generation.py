"""ETSI message generation on scripted tracks: reactive DCC's steps, the CAM triggers (EN 302 637-2)
and the CPM's object inclusion (TS 103 324), each against the rule worked by hand."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from v2v_controller.generation import (
    CamGenerator,
    CpmGenerator,
    DccTable,
    Kinematics,
    PerceivedObject,
    heading_change_deg,
)
from v2v_controller.validation import ConfigError

DCC = DccTable()


@pytest.mark.parametrize(
    ("cbr", "interval_s"),
    [
        (0.0, 0.1),
        (0.2999, 0.1),
        (0.30, 0.2),
        (0.3999, 0.2),
        (0.40, 0.4),
        (0.50, 0.5),
        (0.5999, 0.5),
        (0.60, 1.0),
        (1.0, 1.0),
    ],
)
def test_dcc_steps_at_its_thresholds(cbr: float, interval_s: float) -> None:
    assert DCC.interval_s(cbr) == interval_s


def test_a_dcc_table_must_start_at_zero_and_rise() -> None:
    with pytest.raises(ConfigError, match="cbr_from"):
        DccTable(cbr_from=(0.1, 0.3), min_interval_s=(0.1, 0.2))
    with pytest.raises(ConfigError, match="one interval per state"):
        DccTable(cbr_from=(0.0, 0.3), min_interval_s=(0.1,))


def test_heading_change_wraps_around_north() -> None:
    assert heading_change_deg(358.0, 3.0) == pytest.approx(5.0)
    assert heading_change_deg(90.0, 270.0) == pytest.approx(180.0)


def _checks(seconds: float) -> list[float]:
    return [round(0.1 * k, 10) for k in range(round(seconds / 0.1) + 1)]


def test_a_cam_from_a_standing_vehicle_every_second() -> None:
    cam = CamGenerator()
    sent = [t for t in _checks(3.0) if cam.decide(t, Kinematics(0.0, 0.0, 0.0, 90.0))]
    assert sent == [0.0, 1.0, 2.0, 3.0]


def test_a_cam_every_4_m_at_speed_and_never_faster_than_dcc_allows() -> None:
    """At 20 m/s the vehicle moves 2 m per check: more than 4 m after 0.3 s (6 m), so a CAM every
    0.3 s; with DCC at 0.5 s (CBR 0.5) every 0.5 s."""
    for dcc_s, expected in ((0.1, 0.3), (0.5, 0.5)):
        cam = CamGenerator()
        sent = [t for t in _checks(3.0) if cam.decide(t, Kinematics(20.0 * t, 0.0, 20.0, 90.0), dcc_s)]
        gaps = {round(b - a, 6) for a, b in itertools.pairwise(sent)}
        assert gaps == {expected}


def test_after_a_dynamics_cam_the_interval_holds_for_three_cams_then_returns_to_one_second() -> None:
    """Moving 5 m at t = 0.2 s triggers a CAM by condition 1 (T_GenCam becomes 0.2 s); standing
    still afterwards, N_GenCam = 3 CAMs follow every 0.2 s (condition 2), then one per second."""
    cam = CamGenerator()
    sent = []
    for t in _checks(3.0):
        x = 5.0 if t >= 0.2 else 0.0
        if cam.decide(t, Kinematics(x, 0.0, 0.0, 90.0)):
            sent.append(t)
    assert sent == [0.0, 0.2, 0.4, 0.6, 0.8, 1.8, 2.8]


def _person(k: int, x: float = 0.0) -> PerceivedObject:
    return PerceivedObject(f"p{k}", True, Kinematics(x, 0.0, 1.2, 0.0))


def _car(k: int, x: float, speed: float = 0.0, heading: float = 90.0) -> PerceivedObject:
    return PerceivedObject(f"v{k}", False, Kinematics(x, 0.0, speed, heading))


def test_persons_are_included_together_when_one_is_new_or_every_half_second() -> None:
    cpm = CpmGenerator()
    log = {}
    for t in _checks(1.6):
        objects = [_person(0)] + ([_person(1)] if t >= 0.3 else [])
        log[t] = cpm.decide(t, objects)
    assert log[0.0] == ("p0",)
    assert log[0.1] is None and log[0.2] is None
    assert log[0.3] == ("p0", "p1")  # p1 is new: every person goes
    assert log[0.7] is None and log[0.8] == ("p0", "p1")  # 500 ms after their last inclusion
    assert log[1.3] == ("p0", "p1")


def test_vehicles_are_included_each_on_its_own_triggers() -> None:
    """v0 stands still (included when new, then every 1 s); v1 drives at 15 m/s (1.5 m per check:
    more than 4 m after 0.3 s); v2 turns 5 degrees at 0.5 s."""
    cpm = CpmGenerator()
    log = {}
    for t in _checks(2.0):
        heading = 95.0 if t >= 0.5 else 90.0
        log[t] = cpm.decide(t, [_car(0, 0.0), _car(1, 15.0 * t, 15.0), _car(2, 50.0, 0.0, heading)])
    assert log[0.0] == ("v0", "v1", "v2")
    assert log[0.3] == ("v1",)
    assert log[0.5] == ("v2",)
    assert log[0.6] == ("v1",)
    assert log[1.0] == ("v0",)
    assert log[0.1] is None and log[0.2] is None


def test_a_cpm_without_objects_every_second_and_dcc_spacing() -> None:
    cpm = CpmGenerator()
    empty = [t for t in _checks(2.5) if cpm.decide(t, []) is not None]
    assert empty == [0.0, 1.0, 2.0]
    cpm = CpmGenerator()
    # A new person every check, but DCC allows one CPM per 0.4 s.
    sent = [t for t in _checks(1.2) if cpm.decide(t, [_person(int(t * 10))], 0.4) is not None]
    assert sent == [0.0, 0.4, 0.8, 1.2]


def test_an_object_that_leaves_is_new_when_it_returns() -> None:
    cpm = CpmGenerator()
    assert cpm.decide(0.0, [_car(0, 0.0)]) == ("v0",)
    assert cpm.decide(0.1, []) is None
    assert cpm.decide(0.2, [_car(0, 0.0)]) == ("v0",)


def test_a_cams_longest_interval_follows_its_setting_and_bounds_dcc() -> None:
    """A reviewer's finds: T_GenCam started at 1 s whatever T_GenCamMax was, and a DCC interval
    above T_GenCamMax stretched the CAMs beyond it."""
    cam = CamGenerator(max_interval_s=0.5)
    assert [t for t in _checks(2.0) if cam.decide(t, Kinematics(0.0, 0.0, 0.0, 90.0))] == [
        0.0,
        0.5,
        1.0,
        1.5,
        2.0,
    ]
    cam = CamGenerator()
    sent = [t for t in _checks(3.0) if cam.decide(t, Kinematics(0.0, 0.0, 0.0, 90.0), 1.5)]
    assert sent == [0.0, 1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match="not a number"):
        DCC.interval_s(float("nan"))


def _one_generator(
    generator: CpmGenerator,
    t: float,
    persons: list[str],
    pair_object: list[int],
    pair_sender: list[int],
    i: int,
    state: np.ndarray,
    interval_s: float,
) -> tuple[tuple[str, ...] | None, tuple[tuple[str, ...], int] | None]:
    """What one vehicle's CpmGenerator decides on sender i's persons and vehicles, and that decision
    as CpmFleet words it (the persons carried, how many vehicles)."""
    objects = [PerceivedObject(n, True, Kinematics(0.0, 0.0, 0.0, 0.0)) for n in persons]
    objects += [
        PerceivedObject(f"v{o}", False, Kinematics(*state[o]))
        for o, s in zip(pair_object, pair_sender, strict=True)
        if s == i
    ]
    chosen = generator.decide(t, objects, float(interval_s))
    if chosen is None:
        return None, None
    return chosen, (tuple(c for c in chosen if c.startswith("p")), sum(c.startswith("v") for c in chosen))


def test_the_fleet_cp_service_decides_as_one_generator_per_vehicle() -> None:
    """CpmFleet (columns over sender-object pairs) against a CpmGenerator per sender on random
    tracks: objects appear, vanish, drift, turn and change speed; DCC intervals vary; every
    decision (whether a CPM goes, which persons, how many vehicles) is the same at each check."""
    from v2v_controller.generation import CpmFleet

    rng = np.random.default_rng(5)
    senders = np.arange(6, dtype=np.int64)
    fleet = CpmFleet()
    scalar = {int(s): CpmGenerator() for s in senders}
    state = rng.uniform(-50, 50, (40, 4))
    state[:, 2] = rng.uniform(0, 20, 40)
    state[:, 3] = rng.uniform(0, 360, 40)
    compared = 0
    for k in range(300):
        t = round(0.1 * k, 10)
        step = rng.normal(0, [1.5, 1.5, 0.3, 2.5], (40, 4))
        state = state + step
        state[:, 3] %= 360.0
        intervals = rng.choice([0.1, 0.2, 0.4, 0.5, 1.0], len(senders))
        pair_sender, pair_object, persons = [], [], []
        for i in range(len(senders)):
            seen = np.flatnonzero(rng.random(40) < 0.3)
            pair_sender += [i] * len(seen)
            pair_object += seen.tolist()
            persons.append([f"p{j}" for j in range(5) if rng.random() < 0.4])
        pair_sender_a, pair_object_a = (
            np.array(pair_sender, dtype=np.int64),
            np.array(pair_object, dtype=np.int64),
        )
        got = fleet.decide(t, senders, intervals, persons, pair_sender_a, pair_object_a, state[pair_object_a])
        for i, code in enumerate(senders.tolist()):
            chosen, expected = _one_generator(
                scalar[code], t, persons[i], pair_object, pair_sender, i, state, intervals[i]
            )
            assert got[i] == expected, (t, i)
            compared += chosen is not None
    assert compared > 300  # many CPMs went out, with and without objects


def test_the_fleet_cp_service_with_senders_checking_at_their_own_times() -> None:
    """As above, but each check asks only some of the senders (each vehicle runs its services at its
    own phase): a sender left out keeps its state, and every decision still equals its generator's."""
    from v2v_controller.generation import CpmFleet

    rng = np.random.default_rng(8)
    fleet = CpmFleet()
    scalar = {s: CpmGenerator() for s in range(5)}
    state = rng.uniform(-40, 40, (30, 4))
    state[:, 3] = rng.uniform(0, 360, 30)
    asked = 0
    for k in range(400):
        t = round(0.02 * k, 10)
        state = state + rng.normal(0, [0.6, 0.6, 0.1, 1.0], (30, 4))
        state[:, 3] %= 360.0
        present = [s for s in range(5) if rng.random() < 0.3]
        if not present:
            continue
        senders = np.array(present, dtype=np.int64)
        intervals = rng.choice([0.1, 0.2, 0.5], len(present))
        pair_sender, pair_object, persons = [], [], []
        for i, _ in enumerate(present):
            seen = np.flatnonzero(rng.random(30) < 0.4)
            pair_sender += [i] * len(seen)
            pair_object += seen.tolist()
            persons.append([f"p{j}" for j in range(3) if rng.random() < 0.5])
        ps, po = np.array(pair_sender, dtype=np.int64), np.array(pair_object, dtype=np.int64)
        got = fleet.decide(t, senders, intervals, persons, ps, po, state[po])
        for i, code in enumerate(present):
            _, expected = _one_generator(
                scalar[code], t, persons[i], pair_object, pair_sender, i, state, intervals[i]
            )
            assert got[i] == expected, (t, code)
            asked += 1
    assert asked > 500
