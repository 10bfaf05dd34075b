"""The one module that talks to SUMO: start it, read a WorldSnapshot, apply commands, report contacts.

SUMO runs only inside `with SumoSession(...) as sim:`; leaving the block closes it, even on error.
libsumo is imported when the session starts, never at import time.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType, TracebackType
from typing import Any

from v2v_controller.world import PedestrianState, VehicleState, WorldSnapshot

# Speed mode 34 = bit 1 (respect max acceleration) + bit 5 (disregard right of way inside the
# junction); safe-speed, max-deceleration and right-of-way checks off: the controller alone brakes.
CONTROLLED_SPEED_MODE = 34


class SumoError(RuntimeError):
    """SUMO refused or failed a run (bad input it rejects, an aborted simulation)."""


@dataclass(frozen=True)
class SumoOptions:
    """Command-line options for SUMO that matter to the results."""

    step_length_s: float
    seed: int

    def arguments(self) -> list[str]:
        """SUMO arguments: ballistic updates (stopping distance = v^2/2d), vehicle-pedestrian
        collisions reported on crossings, and no teleporting or removal after a collision.
        """
        return [
            "--step-length", f"{self.step_length_s}",
            "--step-method.ballistic", "true",
            "--seed", str(self.seed),
            "--collision.check-junctions", "true",
            "--collision.action", "warn",
            "--intermodal-collision.action", "warn",
            "--collision.mingap-factor", "0",
            "--time-to-teleport", "-1",
            "--default.speeddev", "0",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]  # fmt: skip


@dataclass(frozen=True, slots=True)
class ContactEvent:
    """A contact SUMO reported at `time_s` (end of the step in which it was found)."""

    time_s: float
    collider: str
    victim: str
    kind: str
    collider_speed_mps: float


def _load_libsumo() -> ModuleType:
    try:
        import libsumo
    except ImportError as error:  # pragma: no cover - a hard dependency
        raise SumoError(f"libsumo is not installed: {error}") from error
    return libsumo


class SumoSession:
    """A running SUMO simulation. Keeps per-vehicle constants and the previous pedestrian positions
    (their velocity is the displacement over the last step, as a tracker estimates it).
    """

    def __init__(self, net_path: Path, routes_xml: str, options: SumoOptions) -> None:
        self._net_path = net_path
        self._routes_xml = routes_xml
        self._options = options
        self._sumo: Any = None
        self._workdir: Path | None = None
        self._sizes: dict[str, tuple[float, float]] = {}
        self._ped_sizes: dict[str, tuple[float, float]] = {}
        self._ped_previous: dict[str, tuple[float, float]] = {}
        self._placed: set[str] = set()

    def __enter__(self) -> SumoSession:
        self._sumo = _load_libsumo()
        self._workdir = Path(tempfile.mkdtemp(prefix="v2v-sumo-"))
        routes = self._workdir / "scene.rou.xml"
        routes.write_text(self._routes_xml)
        command = ["sumo", "--net-file", str(self._net_path), "--route-files", str(routes)]
        try:
            self._sumo.start(command + self._options.arguments())
        except Exception as error:
            self._cleanup()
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
                self._sumo.close()
        finally:
            self._cleanup()

    def _cleanup(self) -> None:
        if self._workdir is not None:
            shutil.rmtree(self._workdir, ignore_errors=True)
            self._workdir = None

    @property
    def api(self) -> Any:
        """The libsumo module (for tests that need a raw call)."""
        return self._sumo

    def step(self) -> float:
        """Advance one step; return the new simulation time (s)."""
        try:
            self._sumo.simulationStep()
        except Exception as error:
            raise SumoError(f"SUMO step failed: {error}") from error
        return float(self._sumo.simulation.getTime())

    @property
    def time_s(self) -> float:
        """Current simulation time (s)."""
        return float(self._sumo.simulation.getTime())

    def take_control(self, vehicle_id: str) -> None:
        """Hand the vehicle's longitudinal control to the project: SUMO's own checks off, no lane changes."""
        self._sumo.vehicle.setSpeedMode(vehicle_id, CONTROLLED_SPEED_MODE)
        self._sumo.vehicle.setLaneChangeMode(vehicle_id, 0)

    def hold_lane(self, vehicle_id: str) -> None:
        """No lane changes for a SUMO-driven vehicle (the scene has none)."""
        self._sumo.vehicle.setLaneChangeMode(vehicle_id, 0)

    def vehicle_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles in the network now."""
        return tuple(self._sumo.vehicle.getIDList())

    def snapshot(self) -> WorldSnapshot:
        """Read the world: every vehicle, and every pedestrian the scenario has placed."""
        sumo = self._sumo
        vehicles = []
        for vid in sumo.vehicle.getIDList():
            size = self._sizes.get(vid)
            if size is None:
                size = (float(sumo.vehicle.getLength(vid)), float(sumo.vehicle.getWidth(vid)))
                self._sizes[vid] = size
            x, y = sumo.vehicle.getPosition(vid)
            vehicles.append(
                VehicleState(
                    vehicle_id=vid,
                    x_m=float(x),
                    y_m=float(y),
                    heading_deg=float(sumo.vehicle.getAngle(vid)),
                    speed_mps=float(sumo.vehicle.getSpeed(vid)),
                    accel_mps2=float(sumo.vehicle.getAcceleration(vid)),
                    length_m=size[0],
                    width_m=size[1],
                )
            )
        step = self._options.step_length_s
        pedestrians = []
        present = set(sumo.person.getIDList())
        for pid in sorted(self._placed & present):
            x, y = (float(c) for c in sumo.person.getPosition(pid))
            previous = self._ped_previous.get(pid)
            vx, vy = (0.0, 0.0) if previous is None else ((x - previous[0]) / step, (y - previous[1]) / step)
            self._ped_previous[pid] = (x, y)
            length, width = self._ped_sizes[pid]
            pedestrians.append(
                PedestrianState(
                    ped_id=pid, x_m=x, y_m=y, vx_mps=vx, vy_mps=vy,
                    heading_deg=float(sumo.person.getAngle(pid)), length_m=length, width_m=width,
                )
            )  # fmt: skip
        return WorldSnapshot(time_s=self.time_s, vehicles=tuple(vehicles), pedestrians=tuple(pedestrians))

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
    ) -> None:
        """Insert a pedestrian now, walking `edges`; place it with `place_pedestrian` in the same step."""
        self._sumo.person.add(ped_id, edges[0], depart_pos_m, depart=-3, typeID=type_id)
        self._sumo.person.appendWalkingStage(ped_id, list(edges), arrivalPos=1.0)
        self._ped_sizes[ped_id] = size_m

    def place_pedestrian(
        self, ped_id: str, lane_edge_id: str, x_m: float, y_m: float, heading_deg: float
    ) -> None:
        """Put the pedestrian at (x, y) on `lane_edge_id` for the end of the next step."""
        self._sumo.person.moveToXY(ped_id, lane_edge_id, x_m, y_m, heading_deg, keepRoute=2)
        self._placed.add(ped_id)

    def contacts(self) -> list[ContactEvent]:
        """Contacts SUMO found in the last step (each overlap is reported again every step)."""
        time_s = self.time_s
        return [
            ContactEvent(time_s, c.collider, c.victim, c.type, float(c.colliderSpeed))
            for c in self._sumo.simulation.getCollisions()
        ]


def heading_of(vx_mps: float, vy_mps: float) -> float:
    """SUMO heading (deg clockwise from north) of a velocity; north for a standing pedestrian."""
    if vx_mps == 0.0 and vy_mps == 0.0:
        return 0.0
    return math.degrees(math.atan2(vx_mps, vy_mps)) % 360.0
