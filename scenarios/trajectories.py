"""Trajectories: every body of every step, so anyone can check a run's geometry with their own code.

One row per body per step (`runs/<run_id>.trajectories.parquet`):

- t_s: simulation time (s);
- id: SUMO's id (vehicles, persons) or the scenario's (parked cars);
- kind: "vehicle" or "person";
- role: av, transmitter, equipped, plain, parked or pedestrian;
- x_m, y_m: the centre of the body's footprint (m; for a vehicle half its length behind the front
  bumper SUMO reports, along its heading);
- heading_deg: SUMO's convention, degrees clockwise from north (eastbound = 90);
- speed_mps, accel_mps2: SUMO's speed and acceleration over the step ending at t_s (a pedestrian's
  true walking speed; its acceleration is not modelled: NaN);
- length_m, width_m: the footprint (a vehicle's length is along its heading; a pedestrian's 0.215 m
  body length along its heading, 0.478 m across).

The rows are the bodies of the snapshot the controller saw at that step (a density run records with
every vehicle read, see scenarios.density.run), so a footprint overlap in this table is exactly a
contact of the run's record.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np
import pandas as pd

from v2v_controller.world import PedestrianState, VehicleState

TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "t_s", "id", "kind", "role", "x_m", "y_m", "heading_deg", "speed_mps", "accel_mps2", "length_m",
    "width_m",
)  # fmt: skip

ROLES: tuple[str, ...] = ("av", "transmitter", "equipped", "plain", "parked", "pedestrian")
KINDS: tuple[str, ...] = ("vehicle", "person")


class TrajectoryRecorder:
    """Collects the bodies of each step; `frame()` gives the table. `roles` maps a vehicle id to its
    role (a vehicle not listed is `plain`); pedestrians are `pedestrian`.
    """

    def __init__(self, roles: Mapping[str, str]) -> None:
        self._roles = roles
        self._columns: dict[str, list[float | str]] = {name: [] for name in TRAJECTORY_COLUMNS}
        self._fronts: list[bool] = []

    def record(
        self,
        time_s: float,
        vehicles: Iterable[VehicleState],
        pedestrians: Iterable[PedestrianState],
        ped_speeds_mps: Mapping[str, float] | None = None,
    ) -> None:
        """One step's bodies. `ped_speeds_mps`: each pedestrian's true walking speed (m/s); without
        it, the speed of the pedestrian's snapshot velocity.
        """
        columns = self._columns
        roles = self._roles
        count = 0
        for v in vehicles:
            columns["id"].append(v.vehicle_id)
            columns["kind"].append("vehicle")
            columns["role"].append(roles.get(v.vehicle_id, "plain"))
            columns["x_m"].append(v.x_m)
            columns["y_m"].append(v.y_m)
            columns["heading_deg"].append(v.heading_deg)
            columns["speed_mps"].append(v.speed_mps)
            columns["accel_mps2"].append(v.accel_mps2)
            columns["length_m"].append(v.length_m)
            columns["width_m"].append(v.width_m)
            count += 1
        self._fronts += [True] * count
        walkers = 0
        for p in pedestrians:
            speed = ped_speeds_mps.get(p.ped_id) if ped_speeds_mps is not None else None
            columns["id"].append(p.ped_id)
            columns["kind"].append("person")
            columns["role"].append("pedestrian")
            columns["x_m"].append(p.x_m)
            columns["y_m"].append(p.y_m)
            columns["heading_deg"].append(p.heading_deg)
            columns["speed_mps"].append(math.hypot(p.vx_mps, p.vy_mps) if speed is None else speed)
            columns["accel_mps2"].append(math.nan)
            columns["length_m"].append(p.length_m)
            columns["width_m"].append(p.width_m)
            walkers += 1
        self._fronts += [False] * walkers
        columns["t_s"] += [time_s] * (count + walkers)

    def frame(self) -> pd.DataFrame:
        """The table (TRAJECTORY_COLUMNS), vehicle positions moved from the front bumper to the
        footprint's centre; id, kind and role as categories.
        """
        columns = self._columns
        x = np.array(columns["x_m"], dtype=float)
        y = np.array(columns["y_m"], dtype=float)
        heading = np.radians(np.array(columns["heading_deg"], dtype=float))
        half = np.where(
            np.array(self._fronts, dtype=bool), np.array(columns["length_m"], dtype=float) / 2.0, 0.0
        )
        data = {
            name: np.array(values, dtype=float)
            for name, values in columns.items()
            if name not in ("id", "kind", "role")
        }
        data["x_m"] = x - np.sin(heading) * half
        data["y_m"] = y - np.cos(heading) * half
        frame = pd.DataFrame(data)
        frame.insert(1, "id", pd.Categorical(columns["id"]))
        frame.insert(2, "kind", pd.Categorical(columns["kind"], categories=KINDS))
        frame.insert(3, "role", pd.Categorical(columns["role"], categories=ROLES))
        return frame[list(TRAJECTORY_COLUMNS)]


def fcd_xml(trajectories: pd.DataFrame) -> str:
    """The trajectories in SUMO's FCD format (`sumo --fcd-output`): one <timestep> per step, a
    <vehicle> or <person> per body with x, y, angle, speed and type (its role). Positions go back to
    SUMO's convention: a vehicle at its front bumper (the table holds footprint centres), a person
    where SUMO puts it. sumolib's readers (sumolib.xml.parse_fast, traceExporter) read it."""
    from xml.sax.saxutils import quoteattr

    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<fcd-export>"]
    frame = trajectories.sort_values(["t_s", "kind", "id"], kind="stable")
    vehicle = (frame["kind"] == "vehicle").to_numpy()
    heading = np.radians(frame["heading_deg"].to_numpy(dtype=float))
    half = np.where(vehicle, frame["length_m"].to_numpy(dtype=float) / 2.0, 0.0)
    x = frame["x_m"].to_numpy(dtype=float) + half * np.sin(heading)
    y = frame["y_m"].to_numpy(dtype=float) + half * np.cos(heading)
    rows = zip(
        frame["t_s"].to_numpy(dtype=float), frame["kind"], frame["id"], frame["role"], x, y,
        frame["heading_deg"].to_numpy(dtype=float), frame["speed_mps"].to_numpy(dtype=float), strict=True,
    )  # fmt: skip
    current: float | None = None
    for t, kind, body, role, bx, by, angle, speed in rows:
        if t != current:
            if current is not None:
                lines.append("    </timestep>")
            lines.append(f'    <timestep time="{t:.2f}">')
            current = t
        tag = "vehicle" if kind == "vehicle" else "person"
        lines.append(
            f'        <{tag} id={quoteattr(str(body))} x="{bx:.2f}" y="{by:.2f}" angle="{angle:.2f}"'
            f' type={quoteattr(str(role))} speed="{speed:.2f}"/>'
        )
    if current is not None:
        lines.append("    </timestep>")
    lines.append("</fcd-export>")
    return "\n".join(lines) + "\n"
