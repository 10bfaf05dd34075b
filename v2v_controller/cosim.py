"""One co-simulation step of the controller side: footprint contacts are found, every sensor senses,
every transmitter sends, every AV receives and decides. Pure: it reads a WorldSnapshot and returns
decisions (and the contacts that began, the collisions of record).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from v2v_controller.braking import BrakingConfig
from v2v_controller.channel import Channel, ChannelConfig, GeneratingChannel, Message
from v2v_controller.channels import ChannelModel, make_channel
from v2v_controller.collision import Contact, ContactMonitor
from v2v_controller.controller import AVController, AVDecision, TTCConfig
from v2v_controller.sensing import SensorSet
from v2v_controller.sensor import Detection, PedestrianSensor, SensorConfig
from v2v_controller.strategy import Strategy
from v2v_controller.world import TIME_EPS_S, VehicleState, WorldSnapshot


@dataclass(frozen=True)
class ControllerSetup:
    """Who does what: AVs run the controller, equipped vehicles sense, transmitters broadcast.
    `sensor_ids` None: every vehicle senses; `transmitter_ids` None: every sensing vehicle sends.
    """

    av_ids: tuple[str, ...]
    sensor_ids: tuple[str, ...] | None
    transmitter_ids: tuple[str, ...] | None
    cruise_speeds_mps: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class StepOutcome:
    """What the controller side produced in one step: decisions, detections, deliveries, the
    footprint contacts that began (`contacts`) and the pairs in contact now (`touching`).
    """

    decisions: dict[str, AVDecision]
    detections: dict[str, list[Detection]]
    delivered: dict[str, list[Message]]
    contacts: tuple[Contact, ...] = ()
    touching: frozenset[tuple[str, str]] = frozenset()


class CoSimulation:
    """The controller side of the co-simulation for one run."""

    def __init__(
        self,
        setup: ControllerSetup,
        strategy: Strategy,
        sensor: SensorConfig,
        channel: ChannelConfig,
        braking: BrakingConfig,
        ttc: TTCConfig,
        step_length_s: float,
        rng: np.random.Generator,
        channel_model: ChannelModel | None = None,
    ) -> None:
        self.setup = setup
        # The channel first: it spawns its streams from the run's generator before the sensors draw.
        # `channel_model` injects one (a test's, an experiment's); by default v2v.model's entry.
        self.channel: Channel = channel_model(channel, rng) if channel_model else make_channel(channel, rng)
        # One generator for the run: the channel draws from generators it spawns from it, the sensors
        # (misses and errors, if enabled; an ideal sensor draws nothing) from it directly, so sensor
        # realism leaves the channel's draws as they were.
        self.suite = SensorSet(sensor, setup.sensor_ids, rng=rng)
        self._controller_args = (strategy, braking, ttc, channel, sensor)
        self._step_length_s = step_length_s
        self.controllers = {
            av: AVController(
                av,
                strategy,
                braking,
                ttc,
                channel,
                sensor,
                setup.cruise_speeds_mps.get(av, 0.0),
                step_length_s,
            )
            for av in setup.av_ids
        }
        self._senders: list[str] | None = None if setup.sensor_ids is None else list(setup.sensor_ids)
        self._generating = self.channel if isinstance(self.channel, GeneratingChannel) else None
        self.contacts = ContactMonitor()
        self._latest: dict[str, list[Detection]] = {}
        self._next_broadcast_s: dict[str, float] = {}

    @property
    def sensors(self) -> dict[str, PedestrianSensor]:
        """Each equipped vehicle's configured (first) sensor unit (created when the vehicle first
        appears); `suite.shares(vehicle_id)` gives what all of its units see.
        """
        return self.suite.sensors

    def _periodic_sends(
        self, candidates: Sequence[VehicleState], receivers: list[VehicleState], time_s: float
    ) -> None:
        """Every sensing candidate with detections broadcasts them every v2v.interval_s."""
        interval_s = self.channel.config.interval_s
        next_broadcast = self._next_broadcast_s
        sensors, latest_of = self.suite.sensors, self._latest
        due_by, next_s = time_s + TIME_EPS_S, time_s + interval_s
        sends = []
        for sender in candidates:
            vid = sender.vehicle_id
            if vid not in sensors:
                continue
            if due_by < next_broadcast.get(vid, -np.inf):
                continue
            next_broadcast[vid] = next_s
            latest = latest_of.get(vid)
            if latest:
                sends.append((sender, latest))
        if sends:
            self.channel.broadcast_many(sends, receivers, time_s)

    def add_av(self, av_id: str, cruise_speed_mps: float = 0.0) -> None:
        """Give an AV that entered the network its controller (a scenario whose roles are given on
        entry: scenarios.sumocfg)."""
        if av_id not in self.controllers:
            strategy, braking, ttc, channel, sensor = self._controller_args
            self.controllers[av_id] = AVController(
                av_id, strategy, braking, ttc, channel, sensor, cruise_speed_mps, self._step_length_s
            )

    def equip(self, vehicle_id: str) -> None:
        """Equip a vehicle that entered the network: it senses and (unless transmitters are listed)
        sends."""
        self.suite.equip(vehicle_id)
        if self._senders is not None and vehicle_id not in self._senders:
            self._senders.append(vehicle_id)

    def drop(self, vehicle_id: str) -> None:
        """Forget a vehicle that has left the network: its controller, sensors and last report."""
        self.controllers.pop(vehicle_id, None)
        self.suite.drop(vehicle_id)
        self._latest.pop(vehicle_id, None)
        self._next_broadcast_s.pop(vehicle_id, None)
        if self._senders is not None and vehicle_id in self._senders:
            self._senders.remove(vehicle_id)

    def _sender_ids(self, snapshot: WorldSnapshot) -> tuple[str, ...]:
        """Who may send under a generating channel: the listed transmitters, else every sensing
        vehicle (SensorSet's list, or every vehicle of the fleet or snapshot where all sense)."""
        if self.setup.transmitter_ids is not None:
            return self.setup.transmitter_ids
        if self._senders is not None:
            return tuple(self._senders)
        return tuple(v.vehicle_id for v in (snapshot.fleet or snapshot.vehicles))

    def needs_fleet(self, time_s: float) -> bool:
        """Whether the channel needs every vehicle's state at this step (WorldSnapshot.fleet)."""
        return self._generating is not None and self._generating.needs_fleet(time_s)

    def step(self, snapshot: WorldSnapshot) -> StepOutcome:
        """Contacts, sense, broadcast, deliver, decide: all at `snapshot.time_s`."""
        time_s = snapshot.time_s
        begun = self.contacts.update(snapshot)
        touching_avs = {vehicle_id for vehicle_id, _ in self.contacts.touching}
        fresh = self.suite.observe(snapshot)
        self._latest.update(fresh)
        controllers = self.controllers
        receivers = [v for v in snapshot.vehicles if v.vehicle_id in controllers]
        if self._generating is not None:
            # The channel model decides when each vehicle sends (its_g5: ETSI's rules and DCC).
            # Every vehicle that may send, also those beyond this snapshot (read in its fleet).
            self._generating.send_step(snapshot, self._latest, self._sender_ids(snapshot), receivers)
        else:
            # Senders in the order of setup.transmitter_ids, or of the snapshot when every sensor sends.
            candidates = (
                snapshot.vehicles
                if self.setup.transmitter_ids is None
                else [v for v in map(snapshot.vehicle, self.setup.transmitter_ids) if v is not None]
            )
            self._periodic_sends(candidates, receivers, time_s)
        decisions: dict[str, AVDecision] = {}
        delivered: dict[str, list[Message]] = {}
        for av_id, controller in self.controllers.items():
            messages = self.channel.deliver(av_id, time_s)
            delivered[av_id] = messages
            decision = controller.decide(snapshot, fresh.get(av_id), messages, av_id in touching_avs)
            if decision is not None:
                decisions[av_id] = decision
        return StepOutcome(
            decisions=decisions,
            detections=fresh,
            delivered=delivered,
            contacts=tuple(begun),
            touching=self.contacts.touching,
        )
