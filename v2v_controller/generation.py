"""When an equipped vehicle sends a message, as ETSI specifies it (issue 14): the Collective
Perception Message (CPM, ETSI TS 103 324), the Cooperative Awareness Message (CAM, ETSI EN 302
637-2) as background load, and reactive Decentralized Congestion Control (DCC, ETSI TS 102 687),
which sets the shortest interval between a vehicle's messages from the channel busy ratio (CBR).

Each generator is a small state machine on plain numbers (no simulator): `decide` is asked at
every check instant and says whether a message goes out now and, for a CPM, which objects it
carries. Times in s, positions in m, speeds in m/s, headings in degrees.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from v2v_controller.validation import ConfigError, require_positive

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

CHECK_PERIOD_S = 0.1
"""Both services check every 100 ms whether to generate (CAM: T_CheckCamGen <= T_GenCamMin;
CPM: the generation event period), and ETSI measures the CBR over 100 ms."""


@dataclass(frozen=True)
class DccTable:
    """Reactive DCC: the CBR at which each state begins and that state's shortest interval between
    a vehicle's messages (T_off). Default: ETSI TS 102 687 V1.2.1, Table A.1 (packets up to 1 ms on
    air): relaxed from CBR 0 -> 100 ms, active 1 from 0.30 -> 200 ms, active 2 from 0.40 -> 400 ms,
    active 3 from 0.50 -> 500 ms, restrictive from 0.60 -> 1000 ms; DCC_TABLE_A2 is Table A.2 (up
    to 0.5 ms). Both as Vanetza's gradual state machine tabulates them, citing V1.2.1 (the standard's
    own text was not reachable here: [V-impl] in the project's notes). Implementations differ
    (ms-van3t starts its states at 0.20/0.30/0.40/0.50; V1.1.1's machine used 60-460 ms): the table
    is data, to set and to compare. T_off is applied start to start (Vanetza's minimum interval); the
    standard may mean the idle gap after a packet (not verified)."""

    cbr_from: tuple[float, ...] = (0.0, 0.30, 0.40, 0.50, 0.60)
    min_interval_s: tuple[float, ...] = (0.1, 0.2, 0.4, 0.5, 1.0)

    def __post_init__(self) -> None:
        if len(self.cbr_from) != len(self.min_interval_s) or not self.cbr_from:
            raise ConfigError("v2v.dcc", (self.cbr_from, self.min_interval_s), "needs one interval per state")
        if self.cbr_from[0] != 0.0 or list(self.cbr_from) != sorted(set(self.cbr_from)):
            raise ConfigError("v2v.dcc.cbr_from", self.cbr_from, "must start at 0 and rise")
        for value in self.min_interval_s:
            require_positive("v2v.dcc.min_interval_s", value)

    def state(self, cbr: float) -> int:
        """The state (0: relaxed) for a measured CBR: the last one whose threshold it reaches."""
        if not math.isfinite(cbr):
            raise ValueError(f"DCC: the measured CBR {cbr!r} is not a number")
        return max(0, bisect.bisect_right(self.cbr_from, cbr) - 1)

    def interval_s(self, cbr: float) -> float:
        """The shortest interval between a vehicle's messages at a measured CBR (s)."""
        return self.min_interval_s[self.state(cbr)]

    def step_towards(self, state: int, cbr: float) -> int:
        """The next state of a gradual machine (TS 102 687 V1.2.1: one state up or down per
        evaluation, towards the state the measured CBR calls for)."""
        target = self.state(cbr)
        return state + (target > state) - (target < state)


DCC_TABLE_A2 = DccTable(cbr_from=(0.0, 0.30, 0.40, 0.50, 0.65), min_interval_s=(0.05, 0.1, 0.2, 0.25, 1.0))
"""TS 102 687 V1.2.1 Table A.2, for packets up to 0.5 ms on air (as Vanetza tabulates it)."""

DCC_TABLE_A2_MAX_AIRTIME_S = 0.5e-3


DCC_TABLE_A1 = DccTable()
"""TS 102 687 V1.2.1 Table A.1, for packets up to 1 ms on air (DccTable's defaults)."""


def dcc_table_for(airtime_s: float) -> DccTable:
    """The reactive DCC table that governs a packet of this airtime (T_on): A.2 up to 0.5 ms, A.1
    beyond (both have the same five states)."""
    return DCC_TABLE_A2 if airtime_s <= DCC_TABLE_A2_MAX_AIRTIME_S else DCC_TABLE_A1


class Kinematics(NamedTuple):
    """What the triggering rules compare: position (m), speed (m/s), heading (deg)."""

    x_m: float
    y_m: float
    speed_mps: float
    heading_deg: float


def heading_change_deg(a_deg: float, b_deg: float) -> float:
    """The smaller angle between two headings (deg)."""
    diff = abs(a_deg - b_deg) % 360.0
    return min(diff, 360.0 - diff)


@dataclass(frozen=True)
class TriggerThresholds:
    """The dynamics that trigger a message (CAM) or an object's inclusion (CPM, type-B objects):
    moved more than 4 m, speed changed more than 0.5 m/s, heading changed more than 4 degrees
    (EN 302 637-2 section 6.1.3; TS 103 324 section 6.1.2.3)."""

    distance_m: float = 4.0
    speed_mps: float = 0.5
    heading_deg: float = 4.0

    def changed(self, now: Kinematics, then: Kinematics) -> bool:
        """Whether `now` differs from `then` by more than a threshold."""
        return (
            math.hypot(now.x_m - then.x_m, now.y_m - then.y_m) > self.distance_m
            or abs(now.speed_mps - then.speed_mps) > self.speed_mps
            or heading_change_deg(now.heading_deg, then.heading_deg) > self.heading_deg
        )


@dataclass
class CamGenerator:
    """A vehicle's CAM service (EN 302 637-2 section 6.1.3). At each check, a CAM goes out when
    (1) at least the DCC interval (and T_GenCamMin, 100 ms) has passed since the last and the
    vehicle's dynamics changed beyond a threshold, or (2) T_GenCam has passed. T_GenCam starts at
    T_GenCamMax (1 s); a CAM sent by condition 1 sets it to the interval just used, and after
    N_GenCam (3) CAMs in a row sent by condition 2 it returns to T_GenCamMax."""

    thresholds: TriggerThresholds = field(default_factory=TriggerThresholds)
    min_interval_s: float = 0.1
    max_interval_s: float = 1.0
    n_gen_cam: int = 3
    _last_s: float | None = None
    _last: Kinematics | None = None
    _gen_cam_s: float = math.nan
    _by_time: int = 0

    def __post_init__(self) -> None:
        self._gen_cam_s = self.max_interval_s  # T_GenCam starts at T_GenCamMax

    def decide(self, time_s: float, state: Kinematics, dcc_interval_s: float = 0.1) -> bool:
        """Whether a CAM goes out at this check (and, if so, remember what it carried). The DCC
        interval is bounded to [T_GenCamMin, T_GenCamMax], as T_GenCamDcc is."""
        dcc_interval_s = min(max(dcc_interval_s, self.min_interval_s), self.max_interval_s)
        if self._last_s is None or self._last is None:
            self._send(time_s, state)
            return True
        elapsed = time_s - self._last_s
        eps = 1e-9  # the checks' clock is a float sum
        if elapsed + eps >= max(self.min_interval_s, dcc_interval_s) and self.thresholds.changed(
            state, self._last
        ):
            self._gen_cam_s = min(max(elapsed, self.min_interval_s), self.max_interval_s)
            self._by_time = 0
            self._send(time_s, state)
            return True
        if elapsed + eps >= max(self._gen_cam_s, dcc_interval_s):
            self._by_time += 1
            if self._by_time >= self.n_gen_cam:
                self._gen_cam_s = self.max_interval_s
            self._send(time_s, state)
            return True
        return False

    def _send(self, time_s: float, state: Kinematics) -> None:
        self._last_s, self._last = time_s, state


class PerceivedObject(NamedTuple):
    """An object the vehicle's sensors track: its id, whether it is type-A (a person or an animal:
    pedestrians, cyclists) and its kinematics."""

    object_id: str
    type_a: bool
    state: Kinematics


@dataclass
class CpmGenerator:
    """A vehicle's CP service (TS 103 324 section 6.1). At each generation event (at least the DCC
    interval and T_GenCpmMin, 100 ms, after the last CPM) it selects objects:
    - type-A (persons): all of them when any is new or any was last included T_GenCpmMax / 2
      (500 ms) ago or more;
    - type-B (vehicles): each one that is new, moved more than 4 m, changed speed by more than
      0.5 m/s or heading by more than 4 degrees since it was last included, or was last included
      T_GenCpmMax (1 s) ago or more.
    A CPM goes out when it carries an object, or when T_GenCpmMax has passed since the last one
    (then with no object: its sensor information)."""

    thresholds: TriggerThresholds = field(default_factory=TriggerThresholds)
    min_interval_s: float = 0.1
    max_interval_s: float = 1.0
    _last_s: float | None = None
    _included: dict[str, tuple[float, Kinematics]] = field(default_factory=dict)

    def decide(
        self, time_s: float, objects: list[PerceivedObject], dcc_interval_s: float = 0.1
    ) -> tuple[str, ...] | None:
        """The ids of the objects a CPM sent now carries (in `objects`' order; possibly none), or
        None if no CPM goes out at this check. The DCC interval is bounded to [T_GenCpmMin,
        T_GenCpmMax]. Generation events: every check at least that interval after the last CPM
        sent (the standard's events are periodic at T_GenCpm; checking every 100 ms once the
        interval has passed sends a triggered object up to one DCC interval sooner)."""
        dcc_interval_s = min(max(dcc_interval_s, self.min_interval_s), self.max_interval_s)
        eps = 1e-9
        included = self._included
        seen = {o.object_id for o in objects}
        for object_id in [k for k in included if k not in seen]:
            del included[object_id]  # no longer tracked: new again if it returns
        if self._last_s is not None and time_s - self._last_s + eps < max(
            self.min_interval_s, dcc_interval_s
        ):
            return None
        persons = [o for o in objects if o.type_a]
        persons_due = any(
            o.object_id not in included
            or time_s - included[o.object_id][0] + eps >= self.max_interval_s / 2.0
            for o in persons
        )
        chosen = []
        for obj in objects:
            if obj.type_a:
                if persons_due:
                    chosen.append(obj)
                continue
            last = included.get(obj.object_id)
            if (
                last is None
                or time_s - last[0] + eps >= self.max_interval_s
                or self.thresholds.changed(obj.state, last[1])
            ):
                chosen.append(obj)
        if not chosen and self._last_s is not None and time_s - self._last_s + eps < self.max_interval_s:
            return None
        self._last_s = time_s
        for obj in chosen:
            included[obj.object_id] = (time_s, obj.state)
        return tuple(o.object_id for o in chosen)


_PAIR_SHIFT = 32  # a (sender, object) pair's key: sender code << 32 | object code


class CpmFleet:
    """The CP service of every vehicle at once: CpmGenerator's rules (same thresholds, the same
    decisions; tests/test_generation.py holds the two equal on random tracks), with the type-B
    objects as columns over (sender, object) pairs instead of one dict per vehicle. Senders and
    objects are integer codes (the caller's, stable over a run); type-A objects (persons, few)
    stay per sender."""

    def __init__(
        self,
        thresholds: TriggerThresholds | None = None,
        min_interval_s: float = 0.1,
        max_interval_s: float = 1.0,
    ) -> None:
        self.thresholds = thresholds or TriggerThresholds()
        self.min_interval_s = min_interval_s
        self.max_interval_s = max_interval_s
        self._keys = np.empty(0, dtype=np.int64)
        self._state = np.empty((0, 5))  # last included: time, x, y, speed, heading
        self._last_s: dict[int, float] = {}
        self._persons: dict[int, dict[str, float]] = {}

    def forget(self, sender: int) -> None:
        """A sender that left: its state goes (its pairs go at the next decide)."""
        self._last_s.pop(sender, None)
        self._persons.pop(sender, None)

    def decide(
        self,
        time_s: float,
        senders: IntArray,
        dcc_interval_s: FloatArray,
        persons: Sequence[Sequence[str]],
        pair_sender: IntArray,
        pair_object: IntArray,
        pair_state: FloatArray,
    ) -> list[tuple[tuple[str, ...], int] | None]:
        """For each sender (codes `senders`, at their DCC intervals): None if no CPM goes out now,
        else (the persons it carries, how many type-B objects). `persons[i]`: the ids of sender i's
        type-A objects; pairs: its type-B objects (pair_sender indexes `senders`, pair_object are
        object codes, pair_state rows x, y, speed, heading), each pair at most once. Senders not in
        this call are left as they were."""
        eps = 1e-9
        interval = np.minimum(np.maximum(dcc_interval_s, self.min_interval_s), self.max_interval_s)
        last = np.array([self._last_s.get(int(s), -np.inf) for s in senders])
        never = ~np.isfinite(last)
        event = never | (time_s - last + eps >= np.maximum(self.min_interval_s, interval))
        keys = (senders[pair_sender].astype(np.int64) << _PAIR_SHIFT) | pair_object.astype(np.int64)
        position = np.searchsorted(self._keys, keys)
        inside = position < len(self._keys)
        found = np.zeros(len(keys), dtype=bool)
        found[inside] = self._keys[position[inside]] == keys[inside]
        previous = self._state[np.where(found, position, 0)] if len(self._keys) else np.zeros((len(keys), 5))
        t = self.thresholds
        moved = np.hypot(pair_state[:, 0] - previous[:, 1], pair_state[:, 1] - previous[:, 2]) > t.distance_m
        sped = np.abs(pair_state[:, 2] - previous[:, 3]) > t.speed_mps
        turn = np.abs(pair_state[:, 3] - previous[:, 4]) % 360.0
        turned = np.minimum(turn, 360.0 - turn) > t.heading_deg
        stale = time_s - previous[:, 0] + eps >= self.max_interval_s
        included = event[pair_sender] & (~found | moved | sped | turned | stale)
        counts = np.bincount(pair_sender[included], minlength=len(senders))
        # Without persons: a CPM goes at an event if it carries a vehicle or T_GenCpmMax has passed.
        goes = event & ((counts > 0) | never | (time_s - last + eps >= self.max_interval_s))
        decisions: list[tuple[tuple[str, ...], int] | None] = [
            ((), int(counts[i])) if going else None for i, going in enumerate(goes.tolist())
        ]
        persons_at = [i for i, names in enumerate(persons) if names]
        persons_at += [
            i for i, code in enumerate(senders.tolist()) if self._persons.get(code) and not persons[i]
        ]
        for i in persons_at:
            code = int(senders[i])
            known = self._persons.setdefault(code, {})
            names = persons[i]
            for gone in [k for k in known if k not in set(names)]:
                del known[gone]  # no longer tracked: new again if it returns
            if not event[i]:
                continue
            due = any(n not in known or time_s - known[n] + eps >= self.max_interval_s / 2.0 for n in names)
            if due:
                decisions[i] = (tuple(names), int(counts[i]))
                for n in names:
                    known[n] = time_s
        for i, decision in enumerate(decisions):
            if decision is not None:
                self._last_s[int(senders[i])] = time_s
        # Every pair seen now stays: with its new state where included, its old one otherwise;
        # a pair neither known nor included is still new (not kept); pairs not seen are dropped.
        keep = found | included
        state = np.where(
            included[:, None], np.column_stack([np.full(len(keys), time_s), pair_state]), previous
        )
        # Pairs of senders not in this call keep what they had (each vehicle checks at its own time).
        others = ~np.isin(self._keys >> _PAIR_SHIFT, senders.astype(np.int64))
        merged_keys = np.concatenate([self._keys[others], keys[keep]])
        merged_state = np.concatenate([self._state[others], state[keep]])
        order = np.argsort(merged_keys, kind="stable")
        self._keys = merged_keys[order]
        self._state = merged_state[order]
        return decisions
