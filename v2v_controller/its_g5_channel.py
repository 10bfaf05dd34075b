"""The `its_g5` channel model: ITS-G5 (IEEE 802.11p) with ETSI's message rules, for `[v2v] model =
"its_g5"`.

Every 100 ms (the CBR period and the services' check period, generation.CHECK_PERIOD_S):

1. each V2X vehicle's CBR is measured from the load it senses: the busy time each vehicle put on
   air over the last period, weighted by the probability of sensing it (its_g5.local_offered_load,
   the non-uniform form of the model's offered load), through the model's CBR fit;
2. reactive DCC (TS 102 687, generation.DccTable) moves each vehicle's state one step towards
   the state its CBR calls for; the state's T_off (Table A.1 or A.2 by the airtime of the
   vehicle's last packet) is the shortest interval between its transmissions;
3. each vehicle's services are scheduled at its own phase of the period: then the CA service
   (EN 302 637-2, generation.CamGenerator) of every V2X vehicle and the CP service (TS 103 324,
   generation.CpmFleet) of every sensing vehicle decide whether to generate: a CPM carries the
   pedestrians its sensors confirm then (type-A) and the vehicles in its sensor's range and field
   of view at the period's start (type-B, without occlusion), its size by MessageSizes;
4. generated packets wait at the vehicle's DCC gate (one per service: a newer one takes a waiting
   one's place and turn, the waiting one counted as dropped) and go on air T_off after the start
   of the previous transmission.

A transmission from vehicle s at time t reaches each AV r with probability PDR(d, G0_s, L): the
model's delivery ratio at their distance, at the load G0_s that s senses and for the packet's
size (its_g5.PdrTable). The latency of what arrives is the wait at the gate plus the MAC's mean
access delay at s's CBR (its_g5.access_delay_s, AC_BE, busy periods of the last period's mean
airtime) plus the frame's airtime; a received CPM
delivers one Message per pedestrian it carries. Receptions at vehicles other than AVs are not
drawn (nothing reads them); every transmission counts in the load.

Randomness: one stream spawned from the run's generator (two are spawned, as V2VChannel does, so
the sensors' draws stay where they were): reception draws, one per (CPM with pedestrians, AV) pair
in order, from the first; each vehicle's check phase, drawn when it first appears, from the second.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from v2v_controller.channel import Channel, ChannelConfig, V2VChannel
from v2v_controller.generation import (
    CHECK_PERIOD_S,
    DCC_TABLE_A2_MAX_AIRTIME_S,
    CamGenerator,
    CpmFleet,
    Kinematics,
    dcc_table_for,
)
from v2v_controller.its_g5 import (
    RadioConfig,
    access_delay_s,
    channel_busy_ratio,
    frame_airtime_s,
    local_offered_load,
    pairs_within,
    pdr_table,
)
from v2v_controller.sensor import Detection
from v2v_controller.world import TIME_EPS_S, VehicleState, WorldSnapshot

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

PDR_PROBE_DISTANCES_M = (50.0, 100.0, 200.0)
"""The distances at which a run reports the model's mean PDR over its packets."""


@dataclass(frozen=True)
class MessageSizes:
    """What a packet handed to the radio weighs (bytes: facilities message, security, GeoNetworking
    and BTP headers; the 802.11 MAC's 38 bytes are added on air, its_g5.frame_airtime_s). Sources
    (the project's notes, etsi-facts.md; [E] marks an estimate to check against an encoder):

    - gn_btp_bytes = 44: GeoNetworking basic (4) + common (8) + single-hop extended (28) headers
      (Vanetza's header classes) + BTP-B (4, [E]).
    - security_bytes = 100: an ETSI TS 103 097 signature with a certificate digest (ECDSA-256;
      ~100-110 bytes, [E]); a full certificate (~230-250 bytes) once a second is not modelled.
    - cpm_base_bytes = 35: a CPM's ITS PDU header, management and originating-vehicle containers
      (30-40 bytes, [E]; Vanetza's UPER test vector of a CPM without objects is 27 bytes).
    - cpm_object_bytes = 35: one perceived object with position, velocity, acceleration, yaw angle,
      dimensions and classification (30-45 bytes, [E]; the minimal object of Vanetza's test vector
      is 20 bytes).
    - cpm_sensor_bytes = 15: the sensor information container, at most once a second (TS 103 324:
      added when 1 s has passed since it was last included; 10-20 bytes per sensor, [E]).
    - cam_bytes = 300: a CAM with its security (the mean of Molina-Masegosa et al.'s measured
      Volkswagen highway trace, ~298 bytes, IEEE TVT; data msepulcre/CAM-model).
    """

    gn_btp_bytes: float = 44.0
    security_bytes: float = 100.0
    cpm_base_bytes: float = 35.0
    cpm_object_bytes: float = 35.0
    cpm_sensor_bytes: float = 15.0
    cam_bytes: float = 300.0

    def cpm(self, objects: int, sensor_info: bool) -> float:
        """A CPM carrying `objects` perceived objects (bytes)."""
        return (
            self.gn_btp_bytes
            + self.security_bytes
            + self.cpm_base_bytes
            + objects * self.cpm_object_bytes
            + (self.cpm_sensor_bytes if sensor_info else 0.0)
        )

    def cam(self) -> float:
        """A CAM (bytes)."""
        return self.gn_btp_bytes + self.cam_bytes


SENSOR_INFO_PERIOD_S = 1.0
"""The sensor information container's period (TS 103 324)."""


class Packet(NamedTuple):
    """A generated message on its way to the air: its service, when it was generated (its content
    read then), its size, how many perceived objects it carries and the persons among them (a CPM's
    type-A objects, as the sender confirmed them at generation; none for a CAM)."""

    service: str
    generated_s: float
    size_bytes: float
    objects: int = 0
    pedestrians: tuple[Detection, ...] = ()
    sensor_info: bool = False
    """Whether it carries the sensor information container: its inclusion counts from when a CPM
    carrying it goes on air, so a CPM replaced at the gate does not use it up."""


class _Waiting(NamedTuple):
    """A packet at the DCC gate and when its service took its place in the queue."""

    queued_s: float
    packet: Packet


class _Due(NamedTuple):
    """A vehicle's services to run at its phase of the current period, with what the period read:
    its kinematics and the vehicles in its sensor's view (type-B objects: codes and x, y, speed,
    heading)."""

    state: Kinematics
    object_codes: IntArray
    object_states: FloatArray


@dataclass
class _Radio:
    """One V2X vehicle's radio-layer state."""

    phase_s: float = 0.0
    """When in each 100 ms period this vehicle's services check whether to generate: vehicles'
    clocks are not aligned, so their messages spread over the period."""
    cam: CamGenerator = field(default_factory=CamGenerator)
    dcc_state: int = 0
    smoothed_cbr: float = math.nan
    """The CBR DCC acts on: each new 100 ms measurement averaged half and half with the last value
    (the C2C-CC Basic System Profile, RS_BSP_240, as Vanetza's smoothing channel probe does); the
    first measurement as it is."""
    last_airtime_s: float = 0.0
    last_start_s: float = -math.inf
    busy_s: float = 0.0
    load: float = 0.0
    cbr: float = 0.0
    sensor_info_s: float = -math.inf
    xy: tuple[float, float] = (math.nan, math.nan)
    gate: dict[str, _Waiting] = field(default_factory=dict)
    t_off: float = 0.0
    """The shortest interval between transmissions in the current DCC state (s; 0 without DCC)."""

    def update_t_off(self, dcc_on: bool) -> None:
        """T_off of the current state, from the table that the last packet's airtime selects (A.1
        also beyond its 1 ms, where the notes give no table)."""
        self.t_off = dcc_table_for(self.last_airtime_s).min_interval_s[self.dcc_state] if dcc_on else 0.0

    def opens_s(self, packet: Packet) -> float:
        """When the gate lets `packet` on air: not before it was generated, nor before T_off (of the
        state now) after the vehicle's last transmission began."""
        return max(packet.generated_s, self.last_start_s + self.t_off)


@dataclass
class LinkStats:
    """What the radio layer did over a run, for the summary (its_g5 only)."""

    cbr_samples: list[float] = field(default_factory=list)
    t_off_samples: list[float] = field(default_factory=list)
    latencies_s: list[float] = field(default_factory=list)
    packet_loads: list[float] = field(default_factory=list)
    packet_bytes: list[float] = field(default_factory=list)
    cam_packets: int = 0
    cpm_packets: int = 0
    cpm_objects: int = 0
    dcc_dropped: int = 0


LINK_COLUMNS: tuple[str, ...] = (
    "cbr_mean", "cbr_p95", "load_mean", "packet_bytes_mean", "pdr_50m", "pdr_100m", "pdr_200m",
    "latency_mean_ms", "latency_p95_ms", "cam_packets", "cpm_packets", "cpm_objects_mean",
    "dcc_dropped", "dcc_interval_mean_s",
)  # fmt: skip
"""The radio layer's summary columns (NaN under a channel without one, e.g. the abstract link)."""


def link_summary(stats: LinkStats | None, radio: RadioConfig) -> dict[str, float]:
    """LINK_COLUMNS' values: CBR over every (vehicle, 100 ms) sample (mean, 95th percentile); the
    offered load its sender sensed and the size of every packet put on air (means); the model's PDR
    at 50/100/200 m at each packet's load and size (mean over packets); the latency of
    every packet (gate + access + airtime; mean, 95th percentile, ms); packets by service; objects
    per CPM; packets dropped at the DCC gate; the mean DCC interval over (vehicle, period) samples."""
    nan = math.nan
    if stats is None:
        return dict.fromkeys(LINK_COLUMNS, nan)
    cbr = np.asarray(stats.cbr_samples)
    latency = np.asarray(stats.latencies_s) * 1e3
    row = {
        "cbr_mean": float(cbr.mean()) if cbr.size else nan,
        "cbr_p95": float(np.percentile(cbr, 95)) if cbr.size else nan,
        "latency_mean_ms": float(latency.mean()) if latency.size else nan,
        "latency_p95_ms": float(np.percentile(latency, 95)) if latency.size else nan,
        "cam_packets": stats.cam_packets,
        "cpm_packets": stats.cpm_packets,
        "cpm_objects_mean": stats.cpm_objects / stats.cpm_packets if stats.cpm_packets else nan,
        "dcc_dropped": stats.dcc_dropped,
        "dcc_interval_mean_s": float(np.mean(stats.t_off_samples)) if stats.t_off_samples else nan,
    }
    loads, sizes = np.asarray(stats.packet_loads), np.asarray(stats.packet_bytes)
    row["load_mean"] = float(loads.mean()) if loads.size else nan
    row["packet_bytes_mean"] = float(sizes.mean()) if sizes.size else nan
    table = pdr_table(radio) if loads.size else None
    for distance in PDR_PROBE_DISTANCES_M:
        key = f"pdr_{distance:g}m"
        row[key] = float(table.pdr(distance, loads, sizes).mean()) if table is not None else nan
    return {name: row[name] for name in LINK_COLUMNS}


class ItsG5Channel(V2VChannel):
    """The its_g5 model (module docstring). A V2VChannel whose sends it schedules itself
    (channel.GeneratingChannel): it holds messages in flight and delivers them as V2VChannel does."""

    def __init__(self, config: ChannelConfig, rng: np.random.Generator) -> None:
        super().__init__(config, rng)
        self.radio = RadioConfig(tx_power_dbm=config.tx_power_dbm, data_rate_mbps=config.data_rate_mbps)
        self.table = pdr_table(self.radio)
        self.sizes = MessageSizes()
        self.link = LinkStats()
        self._radios: dict[str, _Radio] = {}
        self._cpm = CpmFleet()
        self._codes: dict[str, int] = {}
        self._checks: list[tuple[float, str]] = []  # (when, vehicle): services due this period
        self._due: dict[str, _Due] = {}
        self._senders: frozenset[str] = frozenset()
        self._opens: list[tuple[float, str]] = []  # (when a gate may open, vehicle)
        self._airtime: dict[float, float] = {}
        self._period_airtime = (0.0, 0)  # airtime put on air this period, packets
        self._busy_period_s = 0.0  # the mean airtime of the last period's packets
        self._check = -1
        self._cam_on = config.messages == "cpm+cam"
        self._dcc_on = config.dcc == "reactive"
        self._half_fov = math.radians(config.cpm_sensor_fov_deg) / 2.0

    def needs_fleet(self, time_s: float) -> bool:
        """Whether the radio layer reads every vehicle at this step (its 100 ms checks)."""
        return math.floor(time_s / CHECK_PERIOD_S + 1e-6) > self._check

    def send_step(
        self,
        snapshot: WorldSnapshot,
        latest: Mapping[str, list[Detection]],
        sender_ids: Sequence[str],
        receivers: list[VehicleState],
    ) -> None:
        """One step of the radio layer: at a 100 ms boundary, measure the CBR, step DCC and read what
        the services will need; then run the services due by now (each vehicle at its phase) and put
        on air what the gates release."""
        time_s = snapshot.time_s
        check = math.floor(time_s / CHECK_PERIOD_S + 1e-6)
        if check > self._check:
            # What falls before this boundary belongs to the period that ends here.
            self._run_services(latest, time_s - 1e-6, time_s)
            self._release(snapshot, receivers, time_s - 1e-6)
            self._check = check
            self._period(snapshot, sender_ids, receivers, time_s)
        self._run_services(latest, time_s, time_s)
        self._release(snapshot, receivers, time_s)

    def _period(
        self, snapshot: WorldSnapshot, sender_ids: Sequence[str], receivers: list[VehicleState], time_s: float
    ) -> None:
        """A 100 ms boundary: every V2X vehicle's CBR from what went on air in the period that ended,
        DCC's next state, and each vehicle's services scheduled at its phase of the new period."""
        fleet = snapshot.fleet if snapshot.fleet is not None else snapshot.vehicles
        index = {v.vehicle_id: i for i, v in enumerate(fleet)}
        for gone in [vid for vid in self._radios if vid not in index]:
            # It left the network: what DCC's gate still held back never goes on air.
            radio = self._radios.pop(gone)
            self.link.dcc_dropped += sum(
                radio.opens_s(w.packet) > w.packet.generated_s + TIME_EPS_S for w in radio.gate.values()
            )
            self._cpm.forget(self._code(gone))
        self._senders = frozenset(sender_ids)
        radio_ids = sorted((self._senders | {r.vehicle_id for r in receivers}) & index.keys())
        airtime, packets = self._period_airtime
        if packets:
            self._busy_period_s = airtime / packets
        self._period_airtime = (0.0, 0)
        self._checks, self._due = [], {}
        if not radio_ids:
            return
        rows = np.array([index[v] for v in radio_ids])
        fleet_xy = np.array([(v.x_m, v.y_m) for v in fleet])
        xy = fleet_xy[rows]
        radios = [self._radio(v) for v in radio_ids]
        busy = np.array([r.busy_s / CHECK_PERIOD_S for r in radios])
        cbrs = channel_busy_ratio(loads := local_offered_load(xy, xy, busy, self.radio))
        link = self.link
        for vehicle_id, radio, load, cbr in zip(
            radio_ids, radios, loads.tolist(), cbrs.tolist(), strict=True
        ):
            vehicle = fleet[index[vehicle_id]]
            radio.xy = (vehicle.x_m, vehicle.y_m)
            radio.busy_s = 0.0
            radio.load, radio.cbr = load, cbr
            radio.smoothed_cbr = (
                cbr if math.isnan(radio.smoothed_cbr) else 0.5 * radio.smoothed_cbr + 0.5 * cbr
            )
            if self._dcc_on:
                table = dcc_table_for(radio.last_airtime_s)
                radio.dcc_state = table.step_towards(radio.dcc_state, radio.smoothed_cbr)
                radio.update_t_off(True)
            link.cbr_samples.append(cbr)
            link.t_off_samples.append(radio.t_off)
        # The vehicles in each CPM sender's sensor range and field of view (type-B objects), for
        # all senders at once; each vehicle's services then run at its own phase.
        cpm_at = [i for i, v in enumerate(radio_ids) if v in self._senders]
        seen_from: dict[int, tuple[IntArray, FloatArray]] = {}
        if cpm_at:
            codes = np.array([self._code(v.vehicle_id) for v in fleet], dtype=np.int64)
            kinematics = np.array([(v.x_m, v.y_m, v.speed_mps, v.heading_deg) for v in fleet])
            origin = xy[cpm_at]
            heading = np.radians([fleet[rows[i]].heading_deg for i in cpm_at])
            pair_sender, pair_row, squared = pairs_within(origin, fleet_xy, self.config.cpm_sensor_range_m)
            not_self = pair_row != rows[cpm_at][pair_sender]
            pair_sender, pair_row, squared = pair_sender[not_self], pair_row[not_self], squared[not_self]
            gx = fleet_xy[pair_row, 0] - origin[pair_sender, 0]
            gy = fleet_xy[pair_row, 1] - origin[pair_sender, 1]
            ahead = gx * np.sin(heading)[pair_sender] + gy * np.cos(heading)[pair_sender]
            in_view = ahead >= math.cos(self._half_fov) * np.sqrt(squared)
            pair_sender, pair_row = pair_sender[in_view], pair_row[in_view]
            bounds = np.searchsorted(pair_sender, np.arange(len(cpm_at) + 1))
            for k, i in enumerate(cpm_at):
                seen = pair_row[bounds[k] : bounds[k + 1]]
                seen_from[i] = (codes[seen], kinematics[seen])
        empty = (np.zeros(0, dtype=np.int64), np.zeros((0, 4)))
        for i, (vehicle_id, radio) in enumerate(zip(radio_ids, radios, strict=True)):
            vehicle = fleet[rows[i]]
            state = Kinematics(vehicle.x_m, vehicle.y_m, vehicle.speed_mps, vehicle.heading_deg)
            self._due[vehicle_id] = _Due(state, *seen_from.get(i, empty))
            self._checks.append((time_s + radio.phase_s, vehicle_id))
        self._checks.sort(reverse=True)  # popped from the end, earliest first

    def _run_services(self, latest: Mapping[str, list[Detection]], until_s: float, step_s: float) -> None:
        """The CA and CP services of every vehicle whose phase has come by `until_s`, run at this
        step (`step_s`, when their packets are generated): they decide on what the period read and
        what the sensors confirm now, and what they generate goes to the gate."""
        group: list[str] = []
        checks = self._checks
        while checks and checks[-1][0] <= until_s + TIME_EPS_S:
            vehicle_id = checks.pop()[1]
            if vehicle_id in self._radios:
                group.append(vehicle_id)
        if not group:
            return
        generated_s = step_s
        for vehicle_id in group:
            radio, due = self._radios[vehicle_id], self._due[vehicle_id]
            if self._cam_on and radio.cam.decide(generated_s, due.state, max(radio.t_off, CHECK_PERIOD_S)):
                self._generate(vehicle_id, radio, Packet("cam", generated_s, self.sizes.cam()))
        cpm_ids = [v for v in group if v in self._senders]
        if not cpm_ids:
            return
        dues = [self._due[v] for v in cpm_ids]
        counts = [len(d.object_codes) for d in dues]
        decisions = self._cpm.decide(
            generated_s,
            np.array([self._code(v) for v in cpm_ids], dtype=np.int64),
            np.array([max(self._radios[v].t_off, CHECK_PERIOD_S) for v in cpm_ids]),
            [[d.object_id for d in latest.get(v, [])] for v in cpm_ids],
            np.repeat(np.arange(len(cpm_ids), dtype=np.int64), counts),
            np.concatenate([d.object_codes for d in dues]),
            np.concatenate([d.object_states for d in dues]),
        )
        for vehicle_id, decision in zip(cpm_ids, decisions, strict=True):
            if decision is None:
                continue
            persons, vehicles = decision
            radio = self._radios[vehicle_id]
            sensor_info = generated_s - radio.sensor_info_s + TIME_EPS_S >= SENSOR_INFO_PERIOD_S
            carried = set(persons)
            pedestrians = tuple(d for d in latest.get(vehicle_id, []) if d.object_id in carried)
            objects = len(persons) + vehicles
            size = self.sizes.cpm(objects, sensor_info)
            packet = Packet("cpm", generated_s, size, objects, pedestrians, sensor_info)
            self._generate(vehicle_id, radio, packet)

    def _radio(self, vehicle_id: str) -> _Radio:
        """A vehicle's radio state, made when it first appears (its check phase drawn then)."""
        radio = self._radios.get(vehicle_id)
        if radio is None:
            radio = self._radios[vehicle_id] = _Radio(
                phase_s=CHECK_PERIOD_S * float(self._latency_rng.random())
            )
        return radio

    def _code(self, vehicle_id: str) -> int:
        """A vehicle's integer code (stable over the run) for the CP service's columns."""
        return self._codes.setdefault(vehicle_id, len(self._codes))

    def _generate(self, vehicle_id: str, radio: _Radio, packet: Packet) -> None:
        """A packet to the vehicle's DCC gate. The gate holds one packet per service: a newer one
        takes the waiting one's place in the queue (its turn kept, so neither service starves the
        other) and the waiting one is dropped; a newer CPM also carries the persons the dropped one
        did (their inclusion was counted when it was generated)."""
        waiting = radio.gate.get(packet.service)
        queued_s = packet.generated_s
        if waiting is not None:
            self.link.dcc_dropped += 1
            queued_s = waiting.queued_s
            have = {d.object_id for d in packet.pedestrians}
            kept = tuple(d for d in waiting.packet.pedestrians if d.object_id not in have)
            if kept:
                packet = packet._replace(
                    pedestrians=packet.pedestrians + kept,
                    objects=packet.objects + len(kept),
                    size_bytes=packet.size_bytes + len(kept) * self.sizes.cpm_object_bytes,
                )
        radio.gate[packet.service] = _Waiting(queued_s, packet)
        heapq.heappush(self._opens, (radio.opens_s(packet), vehicle_id))

    def _release(self, snapshot: WorldSnapshot, receivers: list[VehicleState], time_s: float) -> None:
        """Put on air every packet whose gate opens by `time_s`, in the order the services queued (a
        heap of the times at which gates may open; an entry with nothing due then is passed over)."""
        opens = self._opens
        while opens and opens[0][0] <= time_s + TIME_EPS_S:
            _, vehicle_id = heapq.heappop(opens)
            radio = self._radios.get(vehicle_id)
            while radio is not None and radio.gate:
                service, waiting = min(radio.gate.items(), key=lambda item: (item[1].queued_s, item[0]))
                start_s = radio.opens_s(waiting.packet)
                if start_s > time_s + TIME_EPS_S:
                    heapq.heappush(opens, (start_s, vehicle_id))
                    break
                del radio.gate[service]
                self._transmit(vehicle_id, radio, waiting.packet, start_s, snapshot, receivers)

    def _transmit(
        self,
        sender_id: str,
        radio: _Radio,
        packet: Packet,
        start_s: float,
        snapshot: WorldSnapshot,
        receivers: list[VehicleState],
    ) -> None:
        airtime = self._airtime.get(packet.size_bytes)
        if airtime is None:
            airtime = self._airtime[packet.size_bytes] = frame_airtime_s(
                packet.size_bytes, self.radio.data_rate_mbps
            )
        other_table = (airtime <= DCC_TABLE_A2_MAX_AIRTIME_S) != (
            radio.last_airtime_s <= DCC_TABLE_A2_MAX_AIRTIME_S
        )
        radio.last_airtime_s = airtime
        if other_table:
            radio.update_t_off(self._dcc_on)  # the other table now governs its T_off
        radio.last_start_s = start_s
        radio.busy_s += airtime
        total, count = self._period_airtime
        self._period_airtime = (total + airtime, count + 1)
        # The MAC's access delay on a channel whose busy periods last the mean airtime on air.
        busy_period = self._busy_period_s or airtime
        arrival_s = start_s + access_delay_s(radio.cbr, busy_period, self.radio) + airtime
        link = self.link
        link.latencies_s.append(arrival_s - packet.generated_s)
        link.packet_loads.append(radio.load)
        link.packet_bytes.append(packet.size_bytes)
        if packet.service == "cam":
            link.cam_packets += 1
            return
        link.cpm_packets += 1
        link.cpm_objects += packet.objects
        if packet.sensor_info:
            radio.sensor_info_s = packet.generated_s
        if not packet.pedestrians:
            return
        others = [r for r in receivers if r.vehicle_id != sender_id]
        if not others:
            return
        # Where the sender is now (read this step, or else at the last check: it is then far from
        # every pedestrian, so a CPM carrying one is rare).
        sender = snapshot.vehicle(sender_id)
        sx, sy = (sender.x_m, sender.y_m) if sender is not None else radio.xy
        distance = np.array([math.hypot(r.x_m - sx, r.y_m - sy) for r in others])
        pdr = self.table.at(distance, radio.load, packet.size_bytes)
        draws = self._loss_rng.random(len(others))
        stats, count_p = self.stats, len(packet.pedestrians)
        stats.sent += count_p * len(others)
        reached = distance <= self.table.distances_m[-1]
        stats.out_of_range += count_p * int((~reached).sum())
        received = draws < pdr
        stats.lost += count_p * int((reached & ~received).sum())
        for receiver, got in zip(others, received.tolist(), strict=True):
            if got:
                for detection in packet.pedestrians:
                    self._put(sender_id, receiver.vehicle_id, detection, packet.generated_s, arrival_s)


def link_values(channel: Channel) -> dict[str, float]:
    """A run's LINK_COLUMNS: the radio layer's summary under its_g5, NaN under any other model."""
    if isinstance(channel, ItsG5Channel):
        return link_summary(channel.link, channel.radio)
    return link_summary(None, RadioConfig())
