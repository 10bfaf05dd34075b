"""The one module that talks to SUMO: start it, read a WorldSnapshot, apply commands, report contacts.

SUMO runs only inside `with SumoSession(...) as sim:`; leaving the block closes it, even on error.
Two backends speak the same API: libsumo (SUMO in this process, the default) and TraCI (SUMO in a
child process over a socket, as Veins, Artery and OpenCDA couple it; the only way to drive sumo-gui).
Neither is imported at import time. State is read through variable subscriptions: one call a step
returns every vehicle's position, heading, speed and acceleration (one round trip over TraCI). On
crowded roads only the vehicles near a pedestrian matter: over TraCI a context subscription around
each pedestrian finds them (one round trip, where getters would cost one each); in libsumo, where
a getter is a function call, every vehicle's position is read with getters and culled with numpy,
which costs a third of what the context subscriptions add to SUMO's step and returns the same
vehicles (tests/test_adapter_cull.py; issue 27).
"""

from __future__ import annotations

import contextlib
import io
import math
import operator
import os
import re
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np

from v2v_controller.validation import ConfigError
from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot

# Speed mode 34 = bit 1 (respect max acceleration) + bit 5 (disregard right of way inside the
# junction); safe-speed, max-deceleration and right-of-way checks off: the controller alone brakes.
CONTROLLED_SPEED_MODE = 34
# Speed mode 35 = 34 + bit 0 (safe speed): the controller's command, but never faster than SUMO's
# car following allows behind the leader (traffic, where the AV also has a leader to mind).
FOLLOWING_SPEED_MODE = 35
_DEFAULT_SPEED_MODE, _DEFAULT_LANE_CHANGE_MODE = 31, 1621  # SUMO's defaults
# Speed mode 27 = SUMO's default 31 without bit 2 (respect max deceleration): a braking AV in a
# user's scenario keeps the safe speed behind its leader (bit 0), its acceleration limit (bit 1),
# right of way at intersections (bit 3) and red lights (bit 4); only how hard it may brake is the
# controller's (scenarios.sumocfg; docs/real-scenarios.md).
SIGNAL_KEEPING_SPEED_MODE = 27
# A pedestrian that ignores vehicles (scenarios.sumocfg's ped_ignore_vehicles_share): SUMO's
# junction-model parameters on a copy of its vType. On fokr_bs_demo (every crossing signalised),
# 600 s with every pedestrian so: jmDriveAfterRedTime alone gave 206 pedestrian collision steps
# with SUMO's drivers, the two jmIgnoreFoe* alone 0 (they act at unsignalised crossings), none 0.
IGNORING_SUFFIX = "@ignoring"
IGNORING_PARAMETERS: tuple[tuple[str, str], ...] = (
    ("junctionModel.jmDriveAfterRedTime", "86400"),  # a red light lit for less than a day is ignored
    ("junctionModel.jmIgnoreFoeProb", "1"),
    ("junctionModel.jmIgnoreFoeSpeed", "100"),  # every foe slower than 100 m/s: every vehicle
)
_STAGE_WALKING = 2  # TraCI's stage type of a person walking (waiting 1, driving 3)

Backend = Literal["libsumo", "traci"]
BACKENDS: tuple[Backend, ...] = ("libsumo", "traci")

# TraCI variable ids (traci.constants; libsumo uses the same numbers).
_VAR_SPEED, _VAR_POSITION, _VAR_ANGLE, _VAR_ACCELERATION = 0x40, 0x42, 0x43, 0x72
_VEHICLE_VARS = (_VAR_POSITION, _VAR_ANGLE, _VAR_SPEED, _VAR_ACCELERATION)
_PERSON_VARS = (_VAR_POSITION, _VAR_ANGLE)
_CMD_GET_VEHICLE_VARIABLE = 0xA4
# Around pedestrians, sensing needs only where vehicles are and which way they face; the AVs' own
# subscriptions carry their speed and acceleration (NaN for the others).
_CONTEXT_VARS = (_VAR_POSITION, _VAR_ANGLE)
_by_id = operator.itemgetter(0)  # VehicleState.vehicle_id


class SumoError(RuntimeError):
    """SUMO refused or failed a run (bad input it rejects, an aborted simulation)."""


SUMO_LOG_COLUMNS: tuple[str, ...] = ("sumo_warnings", "sumo_dropped", "sumo_teleported")
"""SumoLog.counts()'s keys, in the summary row's order (scenarios.family.sumo_log_measures)."""

_DROPPED = re.compile(
    r"ignoring '|discard|could not be inserted|will not (be able to )?depart|has no valid route|"
    r"removed|removing",
    re.IGNORECASE,
)
_TELEPORTED = re.compile(r"teleporting", re.IGNORECASE)
_TEARDOWN = re.compile(r"was removed though being controlled by TraCI")
"""What libsumo says of the previous simulation's TraCI-moved persons when a process starts its
next one: it lands in whichever run comes next in that worker, so it is no run's message (were it
kept, the logs and counts would depend on how the runs were scheduled)."""


@dataclass(frozen=True)
class SumoLog:
    """What SUMO wrote to its error log over a session (its warnings and errors; the console stays
    quiet), and the counts a run's summary carries: every warning; those saying SUMO dropped a body
    (not inserted, ignored, discarded or removed: e.g. "Route file should be sorted by departure
    time, ignoring 'x'!"); those saying it teleported one."""

    text: str = ""

    @classmethod
    def of(cls, text: str) -> SumoLog:
        """The log of SUMO's file, without the previous simulation's teardown messages."""
        return cls("".join(line for line in text.splitlines(keepends=True) if not _TEARDOWN.search(line)))

    @property
    def lines(self) -> list[str]:
        return [line for line in self.text.splitlines() if line.startswith(("Warning:", "Error:"))]

    def counts(self) -> dict[str, int]:
        """The summary's sumo_warnings, sumo_dropped and sumo_teleported."""
        lines = self.lines
        counts = (
            len(lines),
            sum(bool(_DROPPED.search(line)) for line in lines),
            sum(bool(_TELEPORTED.search(line)) for line in lines),
        )
        return dict(zip(SUMO_LOG_COLUMNS, counts, strict=True))


SUMO_SEED_MODULUS = 2**31
"""SUMO reads --seed as a signed 32-bit integer; the run's seed (any integer >= 0, e.g. a
replication's 32-bit derived seed) is taken modulo 2^31 for it. Seeds below 2^31 pass unchanged."""


@dataclass(frozen=True)
class SumoOptions:
    """Command-line options for SUMO that matter to the results."""

    step_length_s: float
    seed: int
    lane_change_duration_s: float = 0.0
    """0: SUMO's instantaneous lane changes (a vehicle moves one lane sideways in one step); above 0
    a lane change moves the vehicle sideways continuously over this time (--lanechange.duration)."""

    def arguments(self) -> list[str]:
        """SUMO arguments: ballistic updates (stopping distance = v^2/2d), vehicle-pedestrian
        collisions reported on crossings, no teleporting or removal after a collision, and lane
        changes over lane_change_duration_s if set.
        """
        continuous = (
            ["--lanechange.duration", f"{self.lane_change_duration_s}"]
            if self.lane_change_duration_s > 0
            else []
        )
        return [
            *continuous,
            "--step-length", f"{self.step_length_s}",
            "--step-method.ballistic", "true",
            "--seed", str(self.seed % SUMO_SEED_MODULUS),
            "--collision.check-junctions", "true",
            "--collision.action", "warn",
            "--intermodal-collision.action", "warn",
            "--collision.mingap-factor", "0",
            "--time-to-teleport", "-1",
            "--default.speeddev", "0",
            "--no-step-log", "true",
            # Warnings go to the session's log (SumoSession adds --error-log), not to the console:
            # --no-warnings silences only the console once an error log is set.
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]  # fmt: skip


@dataclass(frozen=True)
class ScenarioFileOptions:
    """SUMO options on top of a user's `.sumocfg` (scenarios.sumocfg.scenario.OVERRIDDEN): the
    step, the seed, the window and collision checks that warn; every other option is the file's.
    `extra`: more options (a test's tripinfo output)."""

    step_length_s: float
    seed: int
    begin_s: float
    end_s: float
    extra: tuple[str, ...] = ()

    def arguments(self) -> list[str]:
        return [
            "--step-length", f"{self.step_length_s}",
            "--seed", str(self.seed % SUMO_SEED_MODULUS),
            "--begin", f"{self.begin_s}",
            "--end", f"{self.end_s}",
            "--collision.check-junctions", "true",
            "--collision.action", "warn",
            "--intermodal-collision.action", "warn",
            "--no-step-log", "true",
            "--no-warnings", "true",  # the console only: the session's --error-log keeps them
            "--duration-log.disable", "true",
            *self.extra,
        ]  # fmt: skip


@dataclass(frozen=True)
class GuiOptions:
    """sumo-gui settings: `delay_ms` between steps (0 = as fast as it draws)."""

    delay_ms: float = 20.0


@dataclass(frozen=True, slots=True)
class ContactEvent:
    """A contact SUMO reported at `time_s` (end of the step in which it was found)."""

    time_s: float
    collider: str
    victim: str
    kind: str
    collider_speed_mps: float


def has_display() -> bool:
    """Whether an X display is reachable (sumo-gui is an X11 program; XWayland sets DISPLAY too).

    A local display (":N") must have its socket; a remote one ("host:N") is taken on trust.
    """
    display = os.environ.get("DISPLAY", "")
    local = re.fullmatch(r":(\d+)(\.\d+)?", display)
    if local:
        return Path(f"/tmp/.X11-unix/X{local.group(1)}").exists()
    return bool(display)


def require_display() -> None:
    """ConfigError (field --gui, exit 2) unless an X display is reachable."""
    if not has_display():
        raise ConfigError(
            "--gui",
            f"DISPLAY={os.environ.get('DISPLAY', '')}",
            "no X display found: set DISPLAY or run under xvfb-run",
        )


def _start_libsumo(command: list[str]) -> Any:
    try:
        import libsumo
    except ImportError as error:  # pragma: no cover - a hard dependency
        raise SumoError(f"libsumo is not installed: {error}") from error
    libsumo.start(command)
    return libsumo


def _start_traci(command: list[str], gui: GuiOptions | None) -> Any:
    import sumolib
    import traci

    binary = sumolib.checkBinary("sumo-gui" if gui is not None else "sumo")
    extra = (
        []
        if gui is None
        else ["--start", "--quit-on-end", "--delay", f"{gui.delay_ms:g}", "--window-size", "1280,800"]
    )
    label = f"v2v-sim-{os.getpid()}-{id(command)}"
    # A fixed port: if SUMO dies at start, traci gives up at once instead of relaunching it 60
    # times. traci prints "Retrying in 1 seconds" and warns while SUMO opens its port: not the
    # user's business.
    port = sumolib.miscutils.getFreeSocketPort()
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traci.start([binary, *command[1:], *extra], port=port, label=label, stdout=subprocess.DEVNULL)
    return traci.getConnection(label)


class SumoSession:
    """A running SUMO simulation. Keeps per-vehicle constants and the previous pedestrian positions
    (their velocity is the displacement over the last step, as a tracker estimates it).
    """

    def __init__(
        self,
        net_path: Path,
        routes_xml: str,
        options: SumoOptions | ScenarioFileOptions,
        backend: Backend = "libsumo",
        gui: GuiOptions | None = None,
        *,
        config_file: Path | None = None,
    ) -> None:
        if backend not in BACKENDS:
            raise ConfigError("--backend", backend, "must be one of " + ", ".join(BACKENDS))
        if gui is not None and backend != "traci":
            raise ConfigError("--gui", backend, "sumo-gui runs only with the traci backend")
        if gui is not None:
            require_display()
        self._net_path = net_path
        self._routes_xml = routes_xml
        self._config_file = config_file
        self._options = options
        self.backend = backend
        self.gui = gui
        self._sumo: Any = None
        self._workdir: Path | None = None
        self._time_s = 0.0
        self._sizes: dict[str, tuple[float, float, float]] = {}
        self._ped_sizes: dict[str, tuple[float, float]] = {}
        self._ped_heights: dict[str, float] = {}
        self._ignoring_types: set[str] = set()
        self._live_persons: set[str] = set()
        self._ped_previous: dict[str, tuple[float, float]] = {}
        self._placed: set[str] = set()
        self._subscribed_persons: set[str] = set()
        self._watch_radius_m: float | None = None
        self._watch_ids: frozenset[str] = frozenset()
        self._prune = False
        self._min_gaps: dict[str, float] = {}
        self.log = SumoLog()
        """What SUMO wrote to its error log, read when the session closes."""
        self.person_lanes: dict[str, str] = {}
        """The lane of each pedestrian the last scenario_snapshot read."""

    def __enter__(self) -> SumoSession:
        self._workdir = Path(tempfile.mkdtemp(prefix="v2v-sumo-"))
        if self._config_file is not None:
            command = ["sumo", "-c", str(self._config_file)]
        else:
            routes = self._workdir / "scene.rou.xml"
            routes.write_text(self._routes_xml)
            command = ["sumo", "--net-file", str(self._net_path), "--route-files", str(routes)]
        command += [*self._options.arguments(), "--error-log", str(self._workdir / "sumo.log")]
        try:
            if self.backend == "libsumo":
                self._sumo = _start_libsumo(command)
            else:
                self._sumo = _start_traci(command, self.gui)
            self._time_s = float(self._sumo.simulation.getTime())
        except Exception as error:
            self.__exit__(None, None, None)
            raise SumoError(f"SUMO did not start: {error}") from error
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        try:
            if self._sumo is not None:
                if self.backend == "traci":
                    self._close_traci()
                else:
                    self._sumo.close()
        finally:
            self._cleanup()

    def _close_traci(self) -> None:
        """Close the connection; sumo-gui sometimes never exits after close, so wait at most 10 s
        for the SUMO process and kill it if it hangs (a hang must not block a run or CI forever).
        """
        process = getattr(self._sumo, "_process", None)
        try:
            self._sumo.close(wait=False)
        finally:
            if process is not None:
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()

    def _cleanup(self) -> None:
        if self._workdir is not None:
            # SUMO writes its log when it closes (it buffers until then), so it is read after.
            with contextlib.suppress(OSError):
                self.log = SumoLog.of((self._workdir / "sumo.log").read_text(errors="replace"))
            shutil.rmtree(self._workdir, ignore_errors=True)
            self._workdir = None

    @property
    def api(self) -> Any:
        """The backend's API object: the libsumo module or a TraCI connection (same domains)."""
        return self._sumo

    def step(self) -> float:
        """Advance one step; return the new simulation time (s)."""
        try:
            self._sumo.simulationStep()
        except Exception as error:
            raise SumoError(f"SUMO step failed: {error}") from error
        self._time_s = float(self._sumo.simulation.getTime())
        if self._prune:
            # Continuous traffic: forget the vehicles that have left (their sizes are all we keep).
            for vid in self._sumo.simulation.getArrivedIDList():
                self._sizes.pop(vid, None)
                self._min_gaps.pop(vid, None)
            # The persons in the network, kept from who entered and left: person.getIDList costs
            # ~72 us a step on fokr_bs_demo, these two calls ~2 us (equal sets over 6,000 steps).
            simulation = self._sumo.simulation
            self._live_persons.update(simulation.getDepartedPersonIDList())
            self._live_persons.difference_update(simulation.getArrivedPersonIDList())
            if len(self._live_persons) != self._sumo.person.getIDCount():
                # A person removed without arriving (a TraCI client's person.remove): read afresh.
                self._live_persons = set(self._sumo.person.getIDList())
        return self._time_s

    def prune_arrivals(self) -> None:
        """From now on drop what is kept per vehicle when it leaves the network (one extra call per
        step; for roads where traffic keeps flowing in and out).
        """
        self._prune = True
        self._live_persons = set(self._sumo.person.getIDList())

    @property
    def time_s(self) -> float:
        """Current simulation time (s), as of the last step."""
        return self._time_s

    def take_control(self, vehicle_id: str, speed_mode: int = CONTROLLED_SPEED_MODE) -> None:
        """Hand the vehicle's longitudinal control to the project: SUMO's own checks off (all of
        them with the default mode; all but the safe speed behind a leader with
        FOLLOWING_SPEED_MODE), no lane changes.
        """
        self._sumo.vehicle.setSpeedMode(vehicle_id, speed_mode)
        self._sumo.vehicle.setLaneChangeMode(vehicle_id, 0)

    def release_control(self, vehicle_id: str, lane_changes: bool = True) -> None:
        """Give the vehicle back to SUMO's own driver model (SUMO's default speed mode, and its
        default lane-change mode, or none with `lane_changes` False).
        """
        self._sumo.vehicle.setSpeed(vehicle_id, -1.0)
        self._sumo.vehicle.setSpeedMode(vehicle_id, _DEFAULT_SPEED_MODE)
        self._sumo.vehicle.setLaneChangeMode(vehicle_id, _DEFAULT_LANE_CHANGE_MODE if lane_changes else 0)

    def cap_lateral_speed(self, vehicle_id: str, speed_mps: float) -> None:
        """The vehicle's largest sideways speed in a (continuous) lane change from now on (m/s)."""
        self._sumo.vehicle.setMaxSpeedLat(vehicle_id, max(speed_mps, 1e-6))

    def hold_lane(self, vehicle_id: str) -> None:
        """No lane changes for a SUMO-driven vehicle (the scene has none)."""
        self._sumo.vehicle.setLaneChangeMode(vehicle_id, 0)

    def vehicle_count(self) -> int:
        """How many vehicles are in the network now."""
        return int(self._sumo.vehicle.getIDCount())

    def vehicle_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles in the network now."""
        return tuple(self._sumo.vehicle.getIDList())

    def _read_size(self, vehicle_id: str) -> tuple[float, float, float]:
        """A vehicle's length, width and height (m), read once: its type's."""
        vehicle = self._sumo.vehicle
        return (
            float(vehicle.getLength(vehicle_id)),
            float(vehicle.getWidth(vehicle_id)),
            float(vehicle.getHeight(vehicle_id)),
        )

    def watch_near_pedestrians(self, radius_m: float, vehicle_ids: tuple[str, ...]) -> None:
        """From now on read only `vehicle_ids` (e.g. the AVs) and the vehicles within `radius_m` of a
        placed pedestrian (a context subscription around each pedestrian over TraCI; getters and a
        numpy cull in libsumo), instead of every vehicle.

        With radius_m >= sensor range + |mount offsets| + the farthest point of any vehicle's
        footprint from its front bumper (sqrt(L^2 + (W/2)^2)) + the pedestrian's radius, nothing is
        lost: a vehicle farther away can neither see a pedestrian nor stand between one and a sensor.
        Vehicles read only this way carry NaN speed and acceleration (sensing needs neither).
        """
        self._watch_radius_m = radius_m
        self._watch_ids = frozenset(vehicle_ids)

    def _vehicle_values(self) -> dict[str, Any]:
        """{id: {variable: value}} for every vehicle read now. A vehicle seen for the first time is
        read with getters (a subscription answers from the next step on) and subscribed.
        """
        vehicle = self._sumo.vehicle
        values: dict[str, Any] = vehicle.getAllSubscriptionResults()
        if self._watch_radius_m is not None:
            watched = self._watch_ids
            new = [vid for vid in vehicle.getIDList() if vid in watched and vid not in values]
            near = self._sumo.person.getAllContextSubscriptionResults()
            if near:
                own = values
                values = {}
                for found in near.values():
                    values.update(found)
                values.update(own)  # the watched vehicles' own subscriptions carry the acceleration
                for vid in values:
                    if vid not in self._sizes:
                        self._sizes[vid] = self._read_size(vid)
        else:
            new = [vid for vid in vehicle.getIDList() if vid not in values]
        if not new:
            return values
        values = dict(values)
        for vid in new:
            self._sizes[vid] = self._read_size(vid)
            values[vid] = self._read_and_subscribe(vid)
        return values

    def _read_and_subscribe(self, vehicle_id: str) -> dict[int, Any]:
        """A vehicle seen for the first time: its variables read with getters (a subscription
        answers from the next step on), and subscribed from now on."""
        vehicle = self._sumo.vehicle
        values = {
            _VAR_POSITION: vehicle.getPosition(vehicle_id),
            _VAR_ANGLE: vehicle.getAngle(vehicle_id),
            _VAR_SPEED: vehicle.getSpeed(vehicle_id),
            _VAR_ACCELERATION: vehicle.getAcceleration(vehicle_id),
        }
        vehicle.subscribe(vehicle_id, _VEHICLE_VARS)
        return values

    def _culls_with_getters(self) -> bool:
        """Whether the vehicles near pedestrians are found with getters and numpy (libsumo) rather
        than context subscriptions (TraCI, where each getter is a round trip)."""
        return self._watch_radius_m is not None and self.backend == "libsumo"

    def _vehicles_near(self, pedestrians: Sequence[PedestrianState]) -> list[VehicleState]:
        """The watched vehicles and every vehicle whose position (front bumper) lies within the
        watch radius of a pedestrian's, ordered by id: what the context subscriptions return (SUMO
        keeps a vehicle whose 2-D distance to the centre is <= the range), read with getters. The
        watched ones carry their own subscriptions' speed and acceleration, the others NaN."""
        vehicle = self._sumo.vehicle
        own: dict[str, Any] = vehicle.getAllSubscriptionResults()
        ids = vehicle.getIDList()
        watched = self._watch_ids
        new = [vid for vid in ids if vid in watched and vid not in own]
        if new:
            own = dict(own)
            for vid in new:
                own[vid] = self._read_and_subscribe(vid)
        sizes = self._sizes
        read_size = self._read_size
        states: list[VehicleState] = []
        for vid, state in own.items():
            size = sizes.get(vid) or sizes.setdefault(vid, read_size(vid))
            x, y = state[_VAR_POSITION]
            states.append(
                VehicleState(vid, x, y, state[_VAR_ANGLE], state[_VAR_SPEED], state[_VAR_ACCELERATION], *size)
            )
        if pedestrians and ids:
            get_position, get_angle = vehicle.getPosition, vehicle.getAngle
            positions = [get_position(vid) for vid in ids]
            xy = np.array(positions)
            centres = np.array([(p.x_m, p.y_m) for p in pedestrians])
            dx = xy[:, 0, None] - centres[None, :, 0]
            dy = xy[:, 1, None] - centres[None, :, 1]
            # SUMO's test, Position::distanceTo2D <= range, in the same double arithmetic
            near = (np.sqrt(dx * dx + dy * dy) <= self._watch_radius_m).any(axis=1)
            nan = math.nan  # vehicles read only for sensing carry no speed or acceleration
            for k in np.flatnonzero(near).tolist():
                vid = ids[k]
                if vid in own:
                    continue
                size = sizes.get(vid) or sizes.setdefault(vid, read_size(vid))
                x, y = positions[k]
                states.append(VehicleState(vid, x, y, get_angle(vid), nan, nan, *size))
        states.sort(key=_by_id)
        return states

    def snapshot(self) -> WorldSnapshot:
        """Read the world: every vehicle (or, after `watch_near_pedestrians`, the watched ones and
        those near a pedestrian), and every pedestrian the scenario has placed.

        Vehicles are ordered by id, so the snapshot does not depend on SUMO's insertion order.
        """
        pedestrians = self._pedestrians()
        if self._culls_with_getters():
            vehicles = self._vehicles_near(pedestrians)
        else:
            values = self._vehicle_values()
            sizes = self._sizes
            nan = math.nan  # vehicles read only for sensing carry no speed or acceleration
            # Both backends return Python floats and (x, y) tuples.
            vehicles = [
                VehicleState(
                    vid,
                    *state[_VAR_POSITION],
                    state[_VAR_ANGLE],
                    state.get(_VAR_SPEED, nan),
                    state.get(_VAR_ACCELERATION, nan),
                    *sizes[vid],
                )
                for vid, state in sorted(values.items())
            ]
        return WorldSnapshot(time_s=self._time_s, vehicles=tuple(vehicles), pedestrians=tuple(pedestrians))

    def _pedestrians(self) -> list[PedestrianState]:
        """Every pedestrian the scenario has placed and SUMO still holds, ordered by id; its
        velocity is its displacement over the last step."""
        pedestrians: list[PedestrianState] = []
        if self._placed:
            person = self._sumo.person
            step = self._options.step_length_s
            person_values = person.getAllSubscriptionResults()
            for pid in sorted(self._placed):
                state = person_values.get(pid)
                if state is None:
                    if pid in self._subscribed_persons or pid not in person.getIDList():
                        continue  # it has arrived
                    state = {_VAR_POSITION: person.getPosition(pid), _VAR_ANGLE: person.getAngle(pid)}
                    person.subscribe(pid, _PERSON_VARS)
                    self._subscribed_persons.add(pid)
                x, y = (float(c) for c in state[_VAR_POSITION])
                previous = self._ped_previous.get(pid)
                vx, vy = (
                    (0.0, 0.0) if previous is None else ((x - previous[0]) / step, (y - previous[1]) / step)
                )
                self._ped_previous[pid] = (x, y)
                length, width = self._ped_sizes[pid]
                height = self._ped_heights.get(pid)
                if height is None:
                    height = self._ped_heights[pid] = float(person.getHeight(pid))
                pedestrians.append(
                    PedestrianState(pid, x, y, vx, vy, float(state[_VAR_ANGLE]), length, width, height)
                )
        return pedestrians

    @classmethod
    def of_scenario(
        cls,
        config_file: Path,
        options: ScenarioFileOptions,
        backend: Backend = "libsumo",
        gui: GuiOptions | None = None,
    ) -> SumoSession:
        """A session on a user's `.sumocfg` (its network, demand and options), with `options` on top."""
        return cls(config_file, "", options, backend, gui, config_file=config_file)

    def scenario_snapshot(
        self, lane_on_road: Callable[[str], bool], box: tuple[float, ...] = ()
    ) -> WorldSnapshot:
        """The world of a user's scenario: every vehicle and every walking person (SUMO's own
        pedestrians; those riding or waiting are skipped) inside `box` ([xmin, ymin, xmax, ymax];
        all if empty), ordered by id. A person's velocity is its speed along its heading; it is
        on the road where `lane_on_road` says its lane is (a crossing or a vehicle lane)."""
        if self._watch_radius_m is not None:
            # The region read around pedestrians is around the scenario's placed ones (snapshot);
            # SUMO's own persons have none, and this would read only the watched vehicles.
            raise RuntimeError(
                "scenario_snapshot reads every vehicle: do not combine it with watch_near_pedestrians"
            )
        sizes = self._sizes
        values = self._vehicle_values()

        def inside(x: float, y: float) -> bool:
            return not box or (box[0] <= x <= box[2] and box[1] <= y <= box[3])

        vehicles = []
        for vid, state in sorted(values.items()):
            x, y = state[_VAR_POSITION]
            if inside(x, y):
                vehicles.append(
                    VehicleState(
                        vid, x, y, state[_VAR_ANGLE], state[_VAR_SPEED], state[_VAR_ACCELERATION], *sizes[vid]
                    )
                )
        person = self._sumo.person
        pedestrians = []
        lanes: dict[str, str] = {}
        for pid in sorted(self._live_persons if self._prune else person.getIDList()):
            if person.getStage(pid, 0).type != _STAGE_WALKING:
                continue
            x, y = (float(c) for c in person.getPosition(pid))
            if not inside(x, y):
                continue
            lane = lanes[pid] = str(person.getLaneID(pid))
            size = self._ped_sizes.get(pid)
            if size is None:
                size = self._ped_sizes[pid] = (float(person.getLength(pid)), float(person.getWidth(pid)))
                self._ped_heights[pid] = float(person.getHeight(pid))
            angle, speed = float(person.getAngle(pid)), float(person.getSpeed(pid))
            heading = math.radians(angle)
            pedestrians.append(
                PedestrianState(
                    pid, x, y, speed * math.sin(heading), speed * math.cos(heading), angle, *size,
                    self._ped_heights[pid], lane_on_road(lane),
                )
            )  # fmt: skip
        self.person_lanes = lanes
        return WorldSnapshot(time_s=self._time_s, vehicles=tuple(vehicles), pedestrians=tuple(pedestrians))

    def forget_persons(self, person_ids: Iterable[str]) -> None:
        """Drop what is kept of persons that have left the network (their sizes)."""
        for pid in person_ids:
            self._ped_sizes.pop(pid, None)
            self._ped_heights.pop(pid, None)

    def arrivals(self) -> tuple[str, ...]:
        """The vehicles that left the network in the last step."""
        return tuple(self._sumo.simulation.getArrivedIDList())

    def person_arrivals(self) -> tuple[str, ...]:
        """The persons that left the network in the last step."""
        return tuple(self._sumo.simulation.getArrivedPersonIDList())

    def person_departures(self) -> tuple[str, ...]:
        """The persons that entered the network in the last step."""
        return tuple(self._sumo.simulation.getDepartedPersonIDList())

    def make_ignore_vehicles(self, person_id: str) -> None:
        """Make a pedestrian ignore vehicles: it walks against a red light and does not yield to a
        vehicle at an unsignalised crossing (SUMO's junction-model parameters jmDriveAfterRedTime,
        jmIgnoreFoeProb = 1 and jmIgnoreFoeSpeed, on a copy of its vType: "<type>@ignoring")."""
        person, types = self._sumo.person, self._sumo.vehicletype
        own = str(person.getTypeID(person_id))
        if own.endswith(IGNORING_SUFFIX):
            return
        copy = own + IGNORING_SUFFIX
        if copy not in self._ignoring_types:
            types.copy(own, copy)
            for key, value in IGNORING_PARAMETERS:
                types.setParameter(copy, key, value)
            self._ignoring_types.add(copy)
        person.setType(person_id, copy)

    def vehicle_type(self, vehicle_id: str) -> tuple[str, str]:
        """A vehicle's vType id and vehicle class."""
        vehicle = self._sumo.vehicle
        return str(vehicle.getTypeID(vehicle_id)), str(vehicle.getVehicleClass(vehicle_id))

    def person_types(self) -> tuple[str, ...]:
        """The ids of the vTypes of class pedestrian loaded now (SUMO's own persons' types)."""
        types = self._sumo.vehicletype
        return tuple(sorted(t for t in types.getIDList() if types.getVehicleClass(t) == "pedestrian"))

    def ignore_pedestrians(self, vehicle_id: str, person_types: Sequence[str]) -> None:
        """Make SUMO's driver of `vehicle_id` blind to pedestrians at junctions and crossings
        (junctionModel.ignoreTypes): it still obeys signals and right of way among vehicles."""
        self._sumo.vehicle.setParameter(vehicle_id, "junctionModel.ignoreTypes", " ".join(person_types))

    def route_ahead(self, vehicle_id: str) -> tuple[str, float, tuple[str, ...]]:
        """Where a vehicle is about to drive: its lane, its position on it (m), and the edges of its
        route still ahead of its current one."""
        vehicle = self._sumo.vehicle
        route = vehicle.getRoute(vehicle_id)
        ahead = tuple(str(e) for e in route[int(vehicle.getRouteIndex(vehicle_id)) + 1 :])
        return str(vehicle.getLaneID(vehicle_id)), float(vehicle.getLanePosition(vehicle_id)), ahead

    def in_network(self, vehicle_id: str) -> bool:
        """Whether the vehicle is in the network now."""
        return vehicle_id in self._sumo.vehicle.getIDList()

    def fleet(self) -> tuple[VehicleState, ...]:
        """Every vehicle in the network now, ordered by id, read with getters (position, heading,
        speed; no acceleration): for a channel model's radio layer (WorldSnapshot.fleet), every
        100 ms, whatever the snapshot reads."""
        vehicle = self._sumo.vehicle
        sizes = self._sizes
        states = []
        for vid in sorted(vehicle.getIDList()):
            if vid not in sizes:
                sizes[vid] = self._read_size(vid)
            x, y = vehicle.getPosition(vid)
            states.append(
                VehicleState(vid, x, y, vehicle.getAngle(vid), vehicle.getSpeed(vid), math.nan, *sizes[vid])
            )
        return tuple(states)

    def speed(self, vehicle_id: str) -> float:
        """A vehicle's speed now (m/s), read with a getter (for a vehicle read only for sensing)."""
        return float(self._sumo.vehicle.getSpeed(vehicle_id))

    def set_speed(self, vehicle_id: str, speed_mps: float) -> None:
        """The speed the vehicle will have at the end of the next step (m/s)."""
        self._sumo.vehicle.setSpeed(vehicle_id, speed_mps)

    def add_pedestrian(
        self,
        ped_id: str,
        edges: tuple[str, str],
        depart_pos_m: float,
        type_id: str,
        size_m: tuple[float, float],
        height_m: float | None = None,
    ) -> None:
        """Insert a pedestrian now, walking `edges`; place it with `place_pedestrian` in the same
        step. `height_m` None keeps its type's height.
        """
        self._sumo.person.add(ped_id, edges[0], depart_pos_m, depart=-3, typeID=type_id)
        self._sumo.person.appendWalkingStage(ped_id, list(edges), arrivalPos=1.0)
        if height_m is not None:
            self._sumo.person.setHeight(ped_id, height_m)
        self._ped_sizes[ped_id] = size_m

    def place_pedestrian(
        self, ped_id: str, lane_edge_id: str, x_m: float, y_m: float, heading_deg: float
    ) -> None:
        """Put the pedestrian at (x, y) on `lane_edge_id` for the end of the next step."""
        self._sumo.person.moveToXY(ped_id, lane_edge_id, x_m, y_m, heading_deg, keepRoute=2)
        if ped_id not in self._placed and self._watch_radius_m is not None and not self._culls_with_getters():
            self._sumo.person.subscribeContext(
                ped_id, _CMD_GET_VEHICLE_VARIABLE, self._watch_radius_m, _CONTEXT_VARS
            )
        self._placed.add(ped_id)

    def remove_pedestrian(self, ped_id: str) -> None:
        """Take a placed pedestrian out of the simulation (it has crossed)."""
        self._sumo.person.remove(ped_id)
        self._placed.discard(ped_id)
        self._subscribed_persons.discard(ped_id)
        self._ped_previous.pop(ped_id, None)
        self._ped_sizes.pop(ped_id, None)
        self._ped_heights.pop(ped_id, None)

    def departures(self) -> list[tuple[str, float]]:
        """The vehicles inserted in the last step, each with how late SUMO inserted it (s): a
        vehicle held back for want of a safe gap departs after its planned time.
        """
        vehicle = self._sumo.vehicle
        return [
            (vid, float(vehicle.getDepartDelay(vid))) for vid in self._sumo.simulation.getDepartedIDList()
        ]

    def follower(self, vehicle_id: str, horizon_m: float) -> tuple[str, float, float] | None:
        """The vehicle behind `vehicle_id` in its lane within `horizon_m`: (id, bumper-to-bumper gap
        in m, speed in m/s), or None. (SUMO's getFollower measures from the follower's front plus
        its minGap; the gap here adds that minGap back.)
        """
        vehicle = self._sumo.vehicle
        follower_id, distance_m = vehicle.getFollower(vehicle_id, horizon_m)
        if not follower_id or distance_m < -1e6:
            return None
        min_gap = self._min_gaps.get(follower_id)
        if min_gap is None:
            min_gap = self._min_gaps[follower_id] = float(vehicle.getMinGap(follower_id))
        return follower_id, float(distance_m) + min_gap, float(vehicle.getSpeed(follower_id))

    def contacts(self) -> list[ContactEvent]:
        """Contacts SUMO found in the last step (each overlap is reported again every step)."""
        time_s = self._time_s
        return [
            ContactEvent(time_s, c.collider, c.victim, c.type, float(c.colliderSpeed))
            for c in self._sumo.simulation.getCollisions()
        ]


def heading_of(vx_mps: float, vy_mps: float) -> float:
    """SUMO heading (deg clockwise from north) of a velocity; north for a standing pedestrian."""
    if vx_mps == 0.0 and vy_mps == 0.0:
        return 0.0
    return math.degrees(math.atan2(vx_mps, vy_mps)) % 360.0
