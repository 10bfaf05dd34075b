"""The one run loop every scenario family steps through, with its hooks and hand-over policies.

Each step: the family prepares it (`before_step`, e.g. pedestrians placed for the coming step),
SUMO advances, the family reads what SUMO did (`after_step`) and the world (`snapshot`), the
controller side decides (CoSimulation.step), observers see the decisions (e.g. the sumo-gui
overlay; they must not change them), the hand-over policy gives the AVs their commands
(ControlHandover: take, hold, release), the family records the step (`record`) and says whether the
run is over (`done`). Timing is an observer too (`StepTimer`): no production loop carries a
benchmark flag.
"""

from __future__ import annotations

import gc
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Protocol

from scenarios.family import StepObserver
from scenarios.sumo.adapter import SumoSession
from v2v_controller.cosim import CoSimulation, StepOutcome
from v2v_controller.world import WorldSnapshot


class StepHooks(Protocol):
    """What a family does around each step of the loop."""

    def before_step(self, sim: SumoSession, next_time_s: float) -> None:
        """Before SUMO advances to `next_time_s`."""

    def after_step(self, sim: SumoSession, time_s: float) -> None:
        """Right after SUMO's step (departures, lane holds), before anything is read."""

    def snapshot(self, sim: SumoSession, time_s: float) -> WorldSnapshot | None:
        """The world the controller side sees; None ends the run (e.g. the AV has left)."""

    def record(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        """Record the step (after the hand-over has given its commands)."""

    def done(self, time_s: float) -> bool:
        """Whether the run ends after this step."""


class StepTimer(Protocol):
    """Sees each step's wall times: SUMO's step and the whole step (s), and what was read."""

    def __call__(self, sumo_s: float, total_s: float, snapshot: WorldSnapshot | None) -> None: ...


class ControlHandover(Protocol):
    """When the project's controller drives an AV, and when SUMO's driver model does."""

    def start(self, sim: SumoSession, time_s: float) -> None:
        """After SUMO's first step (its vehicles inserted)."""

    def apply(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        """After the step's decisions: take, command, hold or release each AV."""


@dataclass
class AlwaysInControl:
    """The paper scene's policy: the AVs are the controller's from the first step (every check of
    SUMO's off), every other listed vehicle keeps its lane; each step every AV gets its decision's
    speed. `require` are the vehicles that must be in SUMO after the first step."""

    av_ids: tuple[str, ...]
    lane_held_ids: tuple[str, ...] = ()
    require: tuple[str, ...] = ()

    def start(self, sim: SumoSession, time_s: float) -> None:
        missing = set(self.require) - set(sim.vehicle_ids())
        if missing:
            raise RuntimeError(f"SUMO did not insert {sorted(missing)} at t = {time_s:g} s")
        for av_id in self.av_ids:
            sim.take_control(av_id)
        for vehicle_id in self.lane_held_ids:
            sim.hold_lane(vehicle_id)

    def apply(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        for av_id in self.av_ids:
            sim.set_speed(av_id, outcome.decisions[av_id].cmd_speed_mps)


class NoHandover:
    """No vehicle changes hands: SUMO drives them all (SUMO alone, for benchmarks)."""

    def start(self, sim: SumoSession, time_s: float) -> None:
        pass

    def apply(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        pass


@dataclass
class Combined:
    """Several hand-over policies, each for its own vehicles, applied in order."""

    policies: tuple[ControlHandover, ...]

    def start(self, sim: SumoSession, time_s: float) -> None:
        for policy in self.policies:
            policy.start(sim, time_s)

    def apply(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        for policy in self.policies:
            policy.apply(sim, snapshot, outcome)


@dataclass
class ControlWhileBraking:
    """Traffic's policy: an AV drives by SUMO's model until its first brake decision; then the
    controller commands it (speed_mode: SUMO keeps only the safe speed behind a leader) until no
    pressure is applied, it may be released (collision.ContactMonitor's post-contact rule) and its
    path is clear `resume_clear_m` ahead; then SUMO drives it again. While commanded without a
    decision (a lagging brake, or holding at rest) it keeps getting the controller's speed. With
    lane changes on, a lane change SUMO still finishes moves a commanded AV sideways at most 0.1 x
    its speed. `on_take` / `on_release` are told (av_id, time_s)."""

    cosim: CoSimulation
    speed_mode: int
    lane_changes: bool
    resume_clear_m: float
    on_take: Callable[[str, float], None] = lambda av_id, time_s: None
    on_release: Callable[[str, float], None] = lambda av_id, time_s: None
    controlled: set[str] = field(default_factory=set)

    def start(self, sim: SumoSession, time_s: float) -> None:
        pass

    def _command(self, sim: SumoSession, av_id: str, speed_mps: float) -> None:
        sim.set_speed(av_id, speed_mps)
        if self.lane_changes:
            sim.cap_lateral_speed(av_id, 0.1 * speed_mps)

    def apply(self, sim: SumoSession, snapshot: WorldSnapshot, outcome: StepOutcome) -> None:
        time_s = snapshot.time_s
        for av_id, decision in outcome.decisions.items():
            if decision.brake_decision:
                if av_id not in self.controlled:
                    sim.take_control(av_id, self.speed_mode)
                    self.controlled.add(av_id)
                    self.on_take(av_id, time_s)
                self._command(sim, av_id, decision.cmd_speed_mps)
            elif av_id in self.controlled:
                controller = self.cosim.controllers[av_id]
                if (
                    decision.applied_pressure_bar == 0.0
                    and controller.may_release
                    and controller.path_clear(snapshot, self.resume_clear_m)
                ):
                    sim.release_control(av_id, self.lane_changes)
                    self.controlled.discard(av_id)
                    self.on_release(av_id, time_s)
                else:
                    self._command(sim, av_id, decision.cmd_speed_mps)


@dataclass(frozen=True)
class LoopResult:
    """How the loop ended: steps taken, the last step's time and the loop's wall time (s)."""

    steps: int
    time_s: float
    wall_s: float


YOUNG_COLLECTION_THRESHOLD = 10_000
"""Allocations (net of frees) between two collections of Python's youngest generation while a run
steps, in place of the interpreter's 700 (3.11, 3.12). A crowded step allocates thousands of small
objects that live a few steps (vehicle states, detections, V2V messages in flight for their latency),
and at 700 the collector ran ~2,800 times in a 500 s density run at ~1,000 vehicles, walking those
live objects each time: 1.3-1.5 ms of a ~21 ms step (6-7 %, thread CPU; py-spy puts it on whichever
line allocated, such as the V2V message's construction). At 10,000 it ran 15 times, 0.03 ms a step,
with the same peak memory (325 MB; 100,000 saved nothing more). Garbage with no cycle is freed at
once whatever the threshold, and nothing in a run depends on when the collector runs: results are
byte-identical. Restored when the last running loop ends (docs/performance.md)."""

_collections_lock = threading.Lock()
_collections_held: list[tuple[int, int, int]] = []


@contextmanager
def fewer_young_collections() -> Iterator[None]:
    """Raise the youngest generation's threshold to YOUNG_COLLECTION_THRESHOLD while inside, and put
    the caller's back when the last of the loops running at once (threads of one process) leaves
    (a threshold set meanwhile is replaced by it). A caller's higher threshold, or 0 (automatic
    collection off), is left as it is."""
    entered = False
    try:
        with _collections_lock:
            saved = gc.get_threshold()
            _collections_held.append(saved)
            entered = True
            # (0: the caller turned automatic collection off, and it stays off.)
            if len(_collections_held) == 1 and 0 < saved[0] < YOUNG_COLLECTION_THRESHOLD:
                gc.set_threshold(YOUNG_COLLECTION_THRESHOLD, saved[1], saved[2])
        yield
    finally:
        if entered:
            with _collections_lock:
                first = _collections_held[0]
                _collections_held.pop()
                if not _collections_held:
                    gc.set_threshold(*first)


def run_loop(
    sim: SumoSession,
    cosim: CoSimulation | None,
    hooks: StepHooks,
    handover: ControlHandover,
    *,
    step_s: float,
    until_s: float = math.inf,
    observers: Sequence[StepObserver] = (),
    timer: StepTimer | None = None,
) -> LoopResult:
    """Step `sim` until `hooks` end the run or the simulated time reaches `until_s`. Without a
    controller side (`cosim` None: SUMO alone, for benchmarks) nothing is read or decided. Python's
    young-generation collections are fewer while it steps (fewer_young_collections)."""
    with fewer_young_collections():
        started = time.perf_counter()
        time_s = sim.time_s
        steps = 0
        while time_s < until_s - 1e-9:
            hooks.before_step(sim, time_s + step_s)
            step_started = time.perf_counter()
            time_s = sim.step()
            stepped = time.perf_counter()
            steps += 1
            if steps == 1:
                handover.start(sim, time_s)
            hooks.after_step(sim, time_s)
            if cosim is None:
                if timer is not None:
                    timer(stepped - step_started, stepped - step_started, None)
                if hooks.done(time_s):
                    break
                continue
            snapshot = hooks.snapshot(sim, time_s)
            if snapshot is None:
                break
            outcome = cosim.step(snapshot)
            for observer in observers:
                observer(sim, snapshot, outcome, cosim)
            handover.apply(sim, snapshot, outcome)
            hooks.record(sim, snapshot, outcome)
            if timer is not None:
                timer(stepped - step_started, time.perf_counter() - step_started, snapshot)
            if hooks.done(time_s):
                break
        return LoopResult(steps, time_s, time.perf_counter() - started)
