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
from itertools import chain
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


def fleet_arrays(vehicles: tuple[VehicleState, ...], config: SensorConfig) -> FleetArrays:
    """The vehicles as arrays, with the same arithmetic as VehicleState.centre, sensor_origin and
    view_axis."""
    columns = vehicle_columns(vehicles)
    bodies = fleet_bodies(columns)
    origin, view = mount_axes(columns.unit, columns.front, columns.width, columns.heading_deg, config)
    return bodies._replace(origin=origin, view=view)


def fleet_bodies(columns: VehicleColumns) -> FleetArrays:
    """The vehicles' bodies as FleetArrays (heading units, centres, sizes, half-diagonals, heights)
    for the sight-line kernel's occluders; `origin` and `view` are only the front bumper and the
    heading (a unit's own come from mount_axes)."""
    length, width = columns.length, columns.width
    return FleetArrays(
        unit=columns.unit,
        centre=columns.centre,
        length=length,
        width=width,
        reach=0.5 * np.sqrt(length * length + width * width),
        origin=columns.front,
        height=columns.height,
        view=columns.unit,
        front=columns.front,
    )


def mount_axes(
    unit: FloatArray, front: FloatArray, width: FloatArray, heading_deg: FloatArray, config: SensorConfig
) -> tuple[FloatArray, FloatArray]:
    """Where `config`'s unit sits on each vehicle and where it looks: its origin and view axis
    (V, 2), from the vehicles' heading units, front bumpers, widths and headings (deg), with the
    arithmetic of sensor_origin and view_axis."""
    left = np.stack([-unit[:, 1], unit[:, 0]], axis=1)
    if config.mount_side == "centre":
        lateral: FloatArray | float = config.mount_lateral_m
    else:
        side = width / 2.0 if config.mount_side == "left" else -width / 2.0
        lateral = (side + config.mount_lateral_m)[:, None]
    if config.yaw_deg == 0.0:
        view = unit
    else:
        # heading_unit as view_axis turns it: of each distinct heading where there are many (a
        # road's vehicles share a few), sorting them costing more than it saves for a few.
        yaw = config.yaw_deg
        if len(heading_deg) > 32:
            distinct, where = np.unique(heading_deg, return_inverse=True)
        else:
            distinct, where = heading_deg, None
        turned = chain.from_iterable(heading_unit(heading - yaw) for heading in distinct.tolist())
        view = np.fromiter(turned, float, 2 * len(distinct)).reshape(-1, 2)
        if where is not None:
            view = view[where.reshape(-1)]
    return front + unit * config.mount_forward_m + left * lateral, view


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
    rows = np.asarray(observer_rows, dtype=np.int64)
    count = len(rows)
    return _shares_of_pairs(
        fleet.origin,
        fleet.view,
        fleet,
        outlines,
        _Pairs(rows, rows, np.asarray(ped_rows, dtype=np.int64)),
        np.full(count, float(config.range_m)),
        np.full(count, cos_half_fov(config)),
        config,
        walls,
    )


class _Pairs(NamedTuple):
    """(sensor unit, pedestrian) pairs: each pair's row in the units' origin and view arrays, its
    vehicle's row in the snapshot (the observer, which does not occlude itself) and its pedestrian's
    row."""

    origin: IntArray
    observer: IntArray
    ped: IntArray


def _shares_of_pairs(
    origin: FloatArray,
    view: FloatArray,
    fleet: FleetArrays,
    outlines: PedArrays,
    pairs: _Pairs,
    range_m: FloatArray,
    cos_bound: FloatArray,
    config: SensorConfig,
    walls: Walls,
) -> FloatArray:
    """The visible share of every pair, in one kernel call: the units' origins and view axes
    (`origin`, `view`, rows as pairs.origin), the vehicles' bodies (`fleet`), each pair's unit range
    and cosine bound; the occlusion model (outline points, mount height) is `config`'s, which every
    unit of a vehicle shares (SensorConfig.units)."""
    mount_h_m = config.mount_height_m
    seen = compiled_visible_counts()(
        origin,
        view,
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
        pairs.origin,
        pairs.observer,
        pairs.ped,
        range_m,
        cos_bound,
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


def unit_shares(
    snapshot: WorldSnapshot,
    units: list[tuple[SensorConfig, list[int]]],
    shared: _SharedFleet | None = None,
) -> list[dict[int, dict[str, float]]]:
    """For each sensor unit (its configuration and the rows of the vehicles whose unit updates now):
    {observer row: {pedestrian id: visible share}} for the pairs that see something (others 0).

    All units of all vehicles together: a range cull of each unit's (vehicle, pedestrian) pairs (in
    Python for a few, else one numpy cull over the units with many), then the pure-Python test for
    the pairs of each unit with only a few (and no walls), and one compiled pass over the pairs of
    every other unit, each pair with its unit's origin, view axis, range and field of view. Each
    unit takes the path its own pass took before the units were combined (BATCH_MIN_PAIRS; the
    paper scene's units stay in Python). The units share the occlusion model
    (SensorConfig.units), so each pair's share is what its unit alone would find.
    """
    shares: list[dict[int, dict[str, float]]] = [{} for _ in units]
    peds = snapshot.pedestrians
    due = [(index, config, rows) for index, (config, rows) in enumerate(units) if rows]
    if not peds or not due:
        return shares
    vehicles = snapshot.vehicles
    walls = snapshot.walls
    shared = shared if shared is not None else _SharedFleet(snapshot)
    placed: dict[int, tuple[FloatArray, FloatArray]] = {}  # each unit's due origins and view axes
    # Per unit, its pairs: (the vehicle's place in the unit's due rows, its row, the pedestrian's).
    found: dict[int, list[tuple[int, int, int]]] = {index: [] for index, _, _ in due}
    many: list[tuple[int, SensorConfig, list[int]]] = []  # culled in numpy
    few: list[tuple[int, SensorConfig, list[int]]] = []  # culled in Python
    for entry in due:
        (many if len(entry[2]) * len(peds) > 64 else few).append(entry)
    for index, config, rows in few:
        pairs = found[index]
        for k, row in enumerate(rows):
            ox, oy = sensor_origin(vehicles[row], config)
            for p, ped in enumerate(peds):
                ex, ey = ped.x_m - ox, ped.y_m - oy
                if math.sqrt(ex * ex + ey * ey) <= config.range_m + ped_radius_m(ped):
                    pairs.append((k, row, p))
    if many:
        origins, views = _stacked(many, shared, placed)
        counts = [len(rows) for _, _, rows in many]
        slot_unit = np.repeat([index for index, _, _ in many], counts)
        slot_k = np.concatenate([np.arange(count) for count in counts])
        slot_row = np.concatenate([np.array(rows) for _, _, rows in many])
        slot_range = np.repeat([float(c.range_m) for _, c, _ in many], counts)
        centres = np.array([(ped.x_m, ped.y_m) for ped in peds])
        radii = np.array([ped_radius_m(ped) for ped in peds])
        limit = slot_range[:, None] + radii[None, :]
        ex = centres[None, :, 0] - origins[:, None, 0]
        ey = centres[None, :, 1] - origins[:, None, 1]
        distance = np.sqrt(ex * ex + ey * ey)
        slot_i, ped_i = np.nonzero(distance <= limit)
        half_fov = np.repeat(
            [math.radians(c.fov_deg / 2.0) if c.fov_deg < 360.0 else math.inf for _, c, _ in many], counts
        )
        if np.isfinite(half_fov[slot_i]).any():
            # Field-of-view cull: a pedestrian whose centre lies farther outside the unit's field of
            # view than its own angular radius (asin(radius / distance)) has no outline point in
            # view. The 1e-6 rad margin keeps every pair near the edge for the exact per-point test.
            d = distance[slot_i, ped_i]
            radius = radii[ped_i]
            unit = views[slot_i]
            cosine = (ex[slot_i, ped_i] * unit[:, 0] + ey[slot_i, ped_i] * unit[:, 1]) / np.maximum(d, 1e-12)
            angle = np.arccos(np.clip(cosine, -1.0, 1.0))
            reach = np.arcsin(np.clip(radius / np.maximum(d, 1e-12), 0.0, 1.0))
            keep = (d <= radius) | (angle <= half_fov[slot_i] + reach + 1e-6)
            slot_i, ped_i = slot_i[keep], ped_i[keep]
        for index, k, row, p in zip(
            slot_unit[slot_i].tolist(),
            slot_k[slot_i].tolist(),
            slot_row[slot_i].tolist(),
            ped_i.tolist(),
            strict=True,
        ):
            found[index].append((k, row, p))
    compiled = []
    for index, config, rows in due:
        pairs = found[index]
        if len(pairs) < BATCH_MIN_PAIRS and not walls.count:
            # (With walls the compiled pass, which looks only at the walls near each sight line,
            # is the cheaper one however few the pairs: the reference tests every wall.)
            for _, row, p in pairs:
                value = visible_share(vehicles[row], peds[p], vehicles, config, walls)
                if value > 0.0:
                    shares[index].setdefault(row, {})[peds[p].ped_id] = value
        elif pairs:
            compiled.append((index, config, rows))
    if not compiled:
        return shares
    origins, views = _stacked(compiled, shared, placed)
    slot: list[int] = []
    unit_of: list[int] = []
    observer: list[int] = []
    pedestrian: list[int] = []
    offset = 0
    for index, _, rows in compiled:
        for k, row, p in found[index]:
            slot.append(offset + k)
            unit_of.append(index)
            observer.append(row)
            pedestrian.append(p)
        offset += len(rows)
    configs = [config for config, _ in units]
    model = compiled[0][1]  # the occlusion model, every unit's
    which = np.array(unit_of)
    values = _shares_of_pairs(
        origins,
        views,
        shared.bodies(),
        shared.pedestrians(peds, model),
        _Pairs(
            np.array(slot, dtype=np.int64),
            np.array(observer, dtype=np.int64),
            np.array(pedestrian, dtype=np.int64),
        ),
        np.array([float(c.range_m) for c in configs])[which],
        np.array([cos_half_fov(c) for c in configs])[which],
        model,
        walls,
    )
    for index, row, p, value in zip(unit_of, observer, pedestrian, values.tolist(), strict=True):
        if value > 0.0:
            shares[index].setdefault(row, {})[peds[p].ped_id] = value
    return shares


def _stacked(
    entries: list[tuple[int, SensorConfig, list[int]]],
    shared: _SharedFleet,
    placed: dict[int, tuple[FloatArray, FloatArray]],
) -> tuple[FloatArray, FloatArray]:
    """The units' sensor origins and view axes at their due rows (S, 2), unit after unit: each unit
    placed once a step (`placed`), and only at its due vehicles (on a crowded road most vehicles
    only occlude)."""
    columns = shared.columns
    for index, config, rows in entries:
        if index not in placed:
            where = np.array(rows)
            placed[index] = mount_axes(
                columns.unit[where],
                columns.front[where],
                columns.width[where],
                columns.heading_deg[where],
                config,
            )
    if len(entries) == 1:
        return placed[entries[0][0]]
    return (
        np.concatenate([placed[index][0] for index, _, _ in entries]),
        np.concatenate([placed[index][1] for index, _, _ in entries]),
    )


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
        shared = shared if shared is not None else _SharedFleet(snapshot)
        staged = self._stage(snapshot, shared)
        (shares,) = unit_shares(snapshot, [(self.config, staged.rows)], shared)
        return self._report(snapshot, shared, staged, shares)

    def _stage(self, snapshot: WorldSnapshot, shared: _SharedFleet) -> _Staged:
        """The first half of `observe`: forget the sensors of vehicles that left, and find the due
        ones (creating the sensor of a vehicle seen for the first time). Draws nothing, so every
        unit can be staged before any unit reports (SensorSet.observe)."""
        equipped = self._equipped
        sensors = self.sensors
        result: dict[str, list[Detection]] = {}
        ids = shared.ids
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
        due_by = snapshot.time_s + TIME_EPS_S  # PedestrianSensor.due, inline: it is asked of every sensor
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
        return _Staged(result, due_rows, due_sensors)

    def _report(
        self,
        snapshot: WorldSnapshot,
        shared: _SharedFleet,
        staged: _Staged,
        shares: dict[int, dict[str, float]],
    ) -> dict[str, list[Detection]]:
        """The second half of `observe`: update the due sensors from their shares (unit_shares), in
        snapshot order (the order they draw in)."""
        time_s = snapshot.time_s
        result, ids, sensors = staged.result, shared.ids, self.sensors
        peds = snapshot.pedestrians
        index = shared.ped_index
        next_update_s = time_s + self.config.update_period_s
        for row, sensor in zip(staged.rows, staged.sensors, strict=True):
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


class _Staged(NamedTuple):
    """A unit's sensors staged for a step (SensorSuite._stage): the vehicles it reports as having
    left, and the due sensors with their vehicles' rows."""

    result: dict[str, list[Detection]]
    rows: list[int]
    sensors: list[PedestrianSensor]


class _SharedFleet:
    """One snapshot's vehicle and pedestrian arrays, built at most once and shared by a vehicle
    set's units."""

    def __init__(self, snapshot: WorldSnapshot) -> None:
        self._snapshot = snapshot
        self._bodies: FleetArrays | None = None
        self._peds: dict[int, PedArrays] = {}
        self.ids = [vehicle.vehicle_id for vehicle in snapshot.vehicles]
        """The vehicles' ids, row by row."""
        self.ped_index = {ped.ped_id: row for row, ped in enumerate(snapshot.pedestrians)}
        """Each pedestrian's row."""

    @property
    def columns(self) -> VehicleColumns:
        """The snapshot's vehicle columns (WorldSnapshot.columns)."""
        return self._snapshot.columns

    def bodies(self) -> FleetArrays:
        """The snapshot's fleet_bodies, built once."""
        if self._bodies is None:
            self._bodies = fleet_bodies(self._snapshot.columns)
        return self._bodies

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
        # Every unit staged, then every unit's pairs in one pass, then the units report one after
        # the other (the order they draw in: staging draws nothing).
        staged = [suite._stage(snapshot, shared) for suite in self.units]
        shares = unit_shares(
            snapshot,
            [(suite.config, stage.rows) for suite, stage in zip(self.units, staged, strict=True)],
            shared,
        )
        updated: set[str] = set()
        for index, suite in enumerate(self.units):
            reported = suite._report(snapshot, shared, staged[index], shares[index])
            for vehicle_id, detections in reported.items():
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
