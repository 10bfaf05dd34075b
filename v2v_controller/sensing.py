"""Every equipped vehicle's sensor, updated together once a step.

Which sensor can see which pedestrian is decided in bulk: a pair is tested only if the pedestrian
is within range of the sensor, and a sight line is tested only against occluders that come near it.
Few pairs go through the pure-Python path (`sensor.visible_mask`); many go through one compiled
loop nest (`visible_shares_batch`, `kernels.visible_counts`). Both compute the same test with the
same floating-point operations (sqrt of a sum of squares, not hypot, whose last bit differs between
implementations), so they agree bit for bit; tests hold them equal.

Either way, every detection comes out of `PedestrianSensor.update`, which applies the configured
misses and errors (sensor.detection_probability, position_sigma_m, velocity_sigma_mps): the suite
updates its sensors in snapshot order, so with the same generator it draws exactly what sensors run
one by one in that order draw, and with an ideal sensor (the default) it draws nothing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from v2v_controller.geometry import PARALLEL_EPS, FloatArray, IntArray
from v2v_controller.kernels import compiled_visible_counts
from v2v_controller.sensor import (
    Detection,
    PedestrianSensor,
    SensorConfig,
    cos_half_fov,
    ped_outline,
    ped_radius_m,
    require_rng,
    sensor_origin,
    visible_share,
)
from v2v_controller.walls import NO_WALLS, Walls
from v2v_controller.world import (
    TIME_EPS_S,
    PedestrianState,
    VehicleColumns,
    VehicleState,
    WorldSnapshot,
    heading_unit,
    vehicle_columns,
)

# From this many (sensor, pedestrian) pairs in one unit's update, the compiled pass (with its
# arrays to build) is cheaper than Python's per-pair test. Measured on a density_power run (~13-35
# vehicles read, 2-13 pairs a call), medians of 3: 4.25 s a run from 2 pairs, 4.14 s from 3,
# 4.40 s from 4, 4.77 s from 8. The paper scene's units test 2 pairs a step and stay in Python.
BATCH_MIN_PAIRS = 3


class FleetArrays(NamedTuple):
    """Every vehicle of a snapshot as arrays (row i = vehicles[i]): heading unit (V, 2), footprint
    centre (V, 2), length and width (V,), half-diagonal (V,), sensor origin (V, 2), the unit's
    view axis (V, 2) and the front bumper (V, 2), in metres.
    """

    unit: FloatArray
    centre: FloatArray
    length: FloatArray
    width: FloatArray
    reach: FloatArray
    origin: FloatArray
    height: FloatArray
    view: FloatArray
    front: FloatArray


def fleet_arrays(
    vehicles: tuple[VehicleState, ...],
    config: SensorConfig,
    like: FleetArrays | None = None,
    columns: VehicleColumns | None = None,
) -> FleetArrays:
    """The vehicles as arrays, with the same arithmetic as VehicleState.centre, sensor_origin and
    view_axis. `like`: the same vehicles' arrays for another sensor unit, whose bodies are reused
    (only the mount and the view axis differ between units). `columns`: the vehicles' columns if
    the caller has them (WorldSnapshot.columns).
    """
    headings = [v.heading_deg for v in vehicles]
    if like is not None:
        unit, front, length, width = like.unit, like.front, like.length, like.width
        centre, reach, height = like.centre, like.reach, like.height
    else:
        bodies = columns if columns is not None else vehicle_columns(vehicles)
        unit, front, centre = bodies.unit, bodies.front, bodies.centre
        length, width, height = bodies.length, bodies.width, bodies.height
        reach = 0.5 * np.sqrt(length * length + width * width)
    left = np.stack([-unit[:, 1], unit[:, 0]], axis=1)
    if config.mount_side == "centre":
        lateral: FloatArray | float = config.mount_lateral_m
    else:
        side = width / 2.0 if config.mount_side == "left" else -width / 2.0
        lateral = (side + config.mount_lateral_m)[:, None]
    view = unit if config.yaw_deg == 0.0 else np.array([heading_unit(h - config.yaw_deg) for h in headings])
    return FleetArrays(
        unit=unit,
        centre=centre,
        length=length,
        width=width,
        reach=reach,
        origin=front + unit * config.mount_forward_m + left * lateral,
        height=height,
        view=view,
        front=front,
    )


def visible_shares_batch(
    vehicles: tuple[VehicleState, ...],
    observer_rows: IntArray,
    ped_rows: IntArray,
    pedestrians: tuple[PedestrianState, ...],
    config: SensorConfig,
    fleet: FleetArrays | None = None,
    outlines: PedArrays | None = None,
    walls: Walls = NO_WALLS,
) -> FloatArray:
    """Visible share of pedestrian `ped_rows[i]` for observer `vehicles[observer_rows[i]]`, for all i.

    Every vehicle in `vehicles` may occlude (the observer itself excepted). Same test as
    `sensor.visible_mask`, in one compiled loop nest (`kernels.visible_counts`). `fleet`, `outlines`:
    the vehicles' and pedestrians' arrays if the caller has them already. `walls` block sight lines
    too (v2v_controller.walls).
    """
    if len(observer_rows) == 0:
        return np.zeros(0)
    fleet = fleet if fleet is not None else fleet_arrays(vehicles, config)
    outlines = outlines if outlines is not None else ped_arrays(pedestrians, config.outline_points)
    mount_h_m = config.mount_height_m
    seen = compiled_visible_counts()(
        fleet.origin,
        fleet.view,
        fleet.centre,
        fleet.unit,
        fleet.length,
        fleet.width,
        fleet.reach,
        fleet.height,
        outlines.outline,
        outlines.centre,
        outlines.reach,
        outlines.height,
        np.asarray(observer_rows, dtype=np.int64),
        np.asarray(ped_rows, dtype=np.int64),
        float(config.range_m),
        cos_half_fov(config),
        0.0 if mount_h_m is None else float(mount_h_m),
        mount_h_m is not None,
        PARALLEL_EPS,
        walls.edges,
        walls.origin,
        walls.cell_m,
        walls.nx,
        walls.ny,
        walls.start,
        walls.index,
    )
    return np.asarray(seen / config.outline_points)


class PedArrays(NamedTuple):
    """Every pedestrian of a snapshot as arrays (row p = pedestrians[p]): outline points (P, K, 2),
    centre (P, 2), the radius of the circle holding the body and the height (P,), in metres."""

    outline: FloatArray
    centre: FloatArray
    reach: FloatArray
    height: FloatArray


def ped_arrays(pedestrians: tuple[PedestrianState, ...], count: int) -> PedArrays:
    """The pedestrians as arrays, with `count` outline points each (sensor.ped_outline)."""
    return PedArrays(
        outline=np.array([ped_outline(ped, count) for ped in pedestrians], dtype=float).reshape(-1, count, 2),
        centre=np.array([(ped.x_m, ped.y_m) for ped in pedestrians], dtype=float).reshape(-1, 2),
        reach=np.array([ped_radius_m(ped) for ped in pedestrians], dtype=float),
        height=np.array([ped.height_m for ped in pedestrians], dtype=float),
    )


class SensorSuite:
    """The sensors of every equipped vehicle (`equipped` ids, or every vehicle if None), with
    their trackers. A vehicle's sensor is created the first time the vehicle is in a snapshot.
    `rng`: the run's generator, shared by every sensor; required if the sensor draws random numbers
    (SensorConfig.draws_random). Sensors draw in the order they update: the snapshot's.
    """

    def __init__(
        self,
        config: SensorConfig,
        equipped: Iterable[str] | None,
        *,
        rng: np.random.Generator | None = None,
    ) -> None:
        require_rng(config, rng)
        self.config = config
        self.rng = rng
        self._equipped = None if equipped is None else set(equipped)
        self.sensors: dict[str, PedestrianSensor] = {}
        self._tracking: set[str] = set()

    def equip(self, vehicle_id: str) -> None:
        """Equip a vehicle that entered the network (a scenario whose roles are given on entry)."""
        if self._equipped is not None:
            self._equipped.add(vehicle_id)

    def drop(self, vehicle_id: str) -> None:
        """Forget a vehicle that has left the network: its sensor and whether it was equipped."""
        if self._equipped is not None:
            self._equipped.discard(vehicle_id)
        self.sensors.pop(vehicle_id, None)
        self._tracking.discard(vehicle_id)

    def observe(
        self, snapshot: WorldSnapshot, shared: _SharedFleet | None = None
    ) -> dict[str, list[Detection]]:
        """Update every due sensor: {vehicle id: confirmed detections} for those that updated with
        something in view or being confirmed, and an empty list for each vehicle that was tracking
        and has left the snapshot (a sensor left out detected nothing now nor at its last report).
        `shared`: the snapshot's vehicle arrays, built once for all of a vehicle's units.
        """
        time_s = snapshot.time_s
        equipped = self._equipped
        sensors = self.sensors
        result: dict[str, list[Detection]] = {}
        vehicles = snapshot.vehicles
        ids = shared.ids if shared is not None else [vehicle.vehicle_id for vehicle in vehicles]
        if self._tracking:
            # A vehicle that left the snapshot (the network, or the region read around pedestrians,
            # beyond the range of every one) would have seen nothing: it confirms afresh on return.
            # It holds no detection now, and says so: whoever keeps its last report (the V2V sender
            # in CoSimulation) would otherwise send what it saw before it left when it is back.
            present = set(ids)
            for vehicle_id in self._tracking - present:
                sensors[vehicle_id].forget()
                result[vehicle_id] = []
        due_rows = []
        due_sensors = []
        due_by = time_s + TIME_EPS_S  # PedestrianSensor.due, inline: it is asked of every sensor
        for row, vehicle_id in enumerate(ids):
            if equipped is not None and vehicle_id not in equipped:
                continue
            sensor = sensors.get(vehicle_id)
            if sensor is None:
                sensor = sensors[vehicle_id] = PedestrianSensor(vehicle_id, self.config, rng=self.rng)
            next_s = sensor.next_update_s
            if next_s is None or due_by >= next_s:
                due_rows.append(row)
                due_sensors.append(sensor)
        shares = self._shares(snapshot, due_rows, shared)
        peds = snapshot.pedestrians
        index = shared.ped_index if shared is not None else {ped.ped_id: row for row, ped in enumerate(peds)}
        next_update_s = time_s + self.config.update_period_s
        for row, sensor in zip(due_rows, due_sensors, strict=True):
            seen = shares.get(row)
            if seen is None and not sensor.visible_since_s:
                # Nothing in view and nothing being confirmed: what `update` would do, without the call.
                # Left out of the result: its previous update had no detections either (a detection
                # keeps the pedestrian tracked), so an empty list would change nothing downstream.
                sensor.next_update_s = next_update_s
                if sensor.last_shares:
                    sensor.last_shares = {}
            else:
                result[ids[row]] = sensor.update(time_s, peds, seen or {}, index)
        self._tracking = {vid for vid in self._tracking | set(result) if sensors[vid].visible_since_s}
        return result

    def _shares(
        self, snapshot: WorldSnapshot, due_rows: list[int], shared: _SharedFleet | None = None
    ) -> dict[int, dict[str, float]]:
        """{observer row: {pedestrian id: visible share}} for the pairs that see something (others 0)."""
        peds = snapshot.pedestrians
        if not peds or not due_rows:
            return {}
        config = self.config
        vehicles = snapshot.vehicles
        walls = snapshot.walls
        pair_obs: list[int] = []
        pair_ped: list[int] = []
        fleet: FleetArrays | None = None
        if len(due_rows) * len(peds) <= 64:
            for row in due_rows:
                ox, oy = sensor_origin(vehicles[row], config)
                for p, ped in enumerate(peds):
                    ex, ey = ped.x_m - ox, ped.y_m - oy
                    if math.sqrt(ex * ex + ey * ey) <= config.range_m + ped_radius_m(ped):
                        pair_obs.append(row)
                        pair_ped.append(p)
        else:
            fleet = shared.arrays(config) if shared is not None else fleet_arrays(vehicles, config)
            rows = np.array(due_rows)
            origins = fleet.origin[rows]
            centres = np.array([(ped.x_m, ped.y_m) for ped in peds])
            limit = config.range_m + np.array([ped_radius_m(ped) for ped in peds])
            ex = centres[None, :, 0] - origins[:, None, 0]
            ey = centres[None, :, 1] - origins[:, None, 1]
            distance = np.sqrt(ex * ex + ey * ey)
            obs_i, ped_i = np.nonzero(distance <= limit[None, :])
            if config.fov_deg < 360.0:
                # Field-of-view cull: a pedestrian whose centre lies farther outside the field of view
                # than its own angular radius (asin(radius / distance)) has no outline point in view.
                # The 1e-6 rad margin keeps every pair near the edge for the exact per-point test.
                d = distance[obs_i, ped_i]
                radius = limit[ped_i] - config.range_m
                unit = fleet.view[rows[obs_i]]
                cosine = (ex[obs_i, ped_i] * unit[:, 0] + ey[obs_i, ped_i] * unit[:, 1]) / np.maximum(
                    d, 1e-12
                )
                angle = np.arccos(np.clip(cosine, -1.0, 1.0))
                reach = np.arcsin(np.clip(radius / np.maximum(d, 1e-12), 0.0, 1.0))
                keep = (d <= radius) | (angle <= math.radians(config.fov_deg / 2.0) + reach + 1e-6)
                obs_i, ped_i = obs_i[keep], ped_i[keep]
            pair_obs = rows[obs_i].tolist()
            pair_ped = ped_i.tolist()
        shares: dict[int, dict[str, float]] = {}
        if len(pair_obs) < BATCH_MIN_PAIRS and not walls.count:
            # (With walls the compiled pass, which looks only at the walls near each sight line,
            # is the cheaper one however few the pairs: the reference tests every wall.)
            for row, p in zip(pair_obs, pair_ped, strict=True):
                value = visible_share(vehicles[row], peds[p], vehicles, config, walls)
                if value > 0.0:
                    shares.setdefault(row, {})[peds[p].ped_id] = value
            return shares
        if fleet is None:
            fleet = shared.arrays(config) if shared is not None else fleet_arrays(vehicles, config)
        outlines = shared.pedestrians(peds, config) if shared is not None else None
        values = visible_shares_batch(
            vehicles, np.array(pair_obs), np.array(pair_ped), peds, config, fleet, outlines, walls
        )
        for row, p, value in zip(pair_obs, pair_ped, values.tolist(), strict=True):
            if value > 0.0:
                shares.setdefault(row, {})[peds[p].ped_id] = value
        return shares


class _SharedFleet:
    """One snapshot's vehicle and pedestrian arrays, built at most once and shared by a vehicle
    set's units."""

    def __init__(self, snapshot: WorldSnapshot) -> None:
        self._snapshot = snapshot
        self._first: FleetArrays | None = None
        self._peds: dict[int, PedArrays] = {}
        self.ids = [vehicle.vehicle_id for vehicle in snapshot.vehicles]
        """The vehicles' ids, row by row."""
        self.ped_index = {ped.ped_id: row for row, ped in enumerate(snapshot.pedestrians)}
        """Each pedestrian's row."""

    def arrays(self, config: SensorConfig) -> FleetArrays:
        """The arrays with `config`'s mount and view axis."""
        if self._first is None:
            self._first = fleet_arrays(self._snapshot.vehicles, config, columns=self._snapshot.columns)
            return self._first
        return fleet_arrays(self._snapshot.vehicles, config, like=self._first)

    def pedestrians(self, pedestrians: tuple[PedestrianState, ...], config: SensorConfig) -> PedArrays:
        """The snapshot's pedestrians as arrays, with `config`'s outline points (built once)."""
        count = config.outline_points
        arrays = self._peds.get(count)
        if arrays is None:
            arrays = self._peds[count] = ped_arrays(pedestrians, count)
        return arrays


class SensorSet:
    """Every equipped vehicle's set of sensor units (SensorConfig.units()): one SensorSuite per
    unit, the configured unit first. A vehicle reports what any of its units confirms: per
    pedestrian, the latest report of any unit still within its unit's update period (the earlier
    unit on a tie). All units draw from the run's one generator, unit after unit.
    """

    def __init__(
        self,
        config: SensorConfig,
        equipped: Iterable[str] | None,
        *,
        rng: np.random.Generator | None = None,
    ) -> None:
        require_rng(config, rng)
        self.config = config
        self.rng = rng
        ids = None if equipped is None else tuple(equipped)
        self.units = tuple(SensorSuite(unit, ids, rng=rng) for unit in config.units())
        self._reports: dict[str, list[list[Detection]]] = {}

    @property
    def sensors(self) -> dict[str, PedestrianSensor]:
        """The configured (first) unit's sensor of each equipped vehicle seen so far."""
        return self.units[0].sensors

    def equip(self, vehicle_id: str) -> None:
        """Equip a vehicle that entered the network, with every unit."""
        for suite in self.units:
            suite.equip(vehicle_id)

    def drop(self, vehicle_id: str) -> None:
        """Forget a vehicle that has left the network, in every unit."""
        for suite in self.units:
            suite.drop(vehicle_id)
        self._reports.pop(vehicle_id, None)

    def shares(self, vehicle_id: str) -> dict[str, float]:
        """Each pedestrian's visible share at the vehicle's last update: the largest over its units
        (a pedestrian not listed had share 0).
        """
        best: dict[str, float] = {}
        for suite in self.units:
            sensor = suite.sensors.get(vehicle_id)
            if sensor is not None:
                for ped_id, share in sensor.last_shares.items():
                    if share > best.get(ped_id, 0.0):
                        best[ped_id] = share
        return best

    def observe(self, snapshot: WorldSnapshot) -> dict[str, list[Detection]]:
        """Update every due unit: {vehicle id: confirmed detections} for the vehicles any of whose
        units updated with something in view or being confirmed (as SensorSuite.observe).
        """
        shared = _SharedFleet(snapshot)
        if len(self.units) == 1:
            return self.units[0].observe(snapshot, shared)
        time_s = snapshot.time_s
        count = len(self.units)
        updated: set[str] = set()
        for index, suite in enumerate(self.units):
            for vehicle_id, detections in suite.observe(snapshot, shared).items():
                self._reports.setdefault(vehicle_id, [[] for _ in range(count)])[index] = detections
                updated.add(vehicle_id)
        result: dict[str, list[Detection]] = {}
        for vehicle_id in sorted(updated):
            reports = self._reports[vehicle_id]
            merged: dict[str, Detection] = {}
            for suite, detections in zip(self.units, reports, strict=True):
                valid_s = suite.config.update_period_s + TIME_EPS_S
                for detection in detections:
                    if time_s - detection.measurement_time_s > valid_s:
                        continue
                    held = merged.get(detection.object_id)
                    if held is None or detection.measurement_time_s > held.measurement_time_s:
                        merged[detection.object_id] = detection
            result[vehicle_id] = list(merged.values())
            if not any(reports):
                del self._reports[vehicle_id]
        return result
