"""The V2V channel: perceived-object messages with latency, loss and a communication range.

A sender broadcasts what its sensor detected. For each receiver within range at send time the
channel draws whether the message is lost and, if not, its latency; the message arrives at
send time + latency. Receivers take their messages in order of arrival (ties in order of sending).
All randomness comes from the run's numpy Generator, split into two child streams (loss, latency)
drawn for every sender-receiver pair, lost or not: a change of loss probability leaves the latency
of every delivered message unchanged, and the same seed gives the same messages.
"""

from __future__ import annotations

import heapq
import math
import operator
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from itertools import repeat
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from v2v_controller.geometry import FloatArray
from v2v_controller.sensor import Detection
from v2v_controller.validation import (
    ConfigError,
    require_bool,
    require_choice,
    require_in_range,
    require_non_negative,
    require_positive,
)
from v2v_controller.world import TIME_EPS_S, VehicleState, WorldSnapshot


class LatencyModel(NamedTuple):
    """A latency distribution: one draw, `count` draws at once (the same values, from the same
    stream, as `count` single draws: numpy's generators fill arrays with the scalar sequence), and
    the shortest latency it can give (None if unbounded below the mean), for the max-age check."""

    draw: Callable[[ChannelConfig, np.random.Generator], float]
    draw_many: Callable[[ChannelConfig, np.random.Generator, int], FloatArray]
    shortest_s: Callable[[ChannelConfig], float | None]


def _gamma_one(config: ChannelConfig, rng: np.random.Generator) -> float:
    if config.latency_s == 0.0:
        return 0.0
    return float(rng.gamma(config.gamma_shape, config.latency_s / config.gamma_shape))


def _gamma_many(config: ChannelConfig, rng: np.random.Generator, count: int) -> FloatArray:
    if config.latency_s == 0.0:
        return np.zeros(count)
    return rng.gamma(config.gamma_shape, config.latency_s / config.gamma_shape, count)


LATENCY_MODELS: dict[str, LatencyModel] = {
    # Every message latency_s.
    "fixed": LatencyModel(
        lambda c, rng: c.latency_s, lambda c, rng, n: np.full(n, c.latency_s), lambda c: c.latency_s
    ),
    # latency_s +- latency_jitter_s, uniformly.
    "uniform": LatencyModel(
        lambda c, rng: c.latency_s + (2.0 * float(rng.random()) - 1.0) * c.latency_jitter_s,
        lambda c, rng, n: c.latency_s + (2.0 * rng.random(n) - 1.0) * c.latency_jitter_s,
        lambda c: c.latency_s - c.latency_jitter_s,
    ),
    # Mean latency_s, shape gamma_shape (MOSAIC's fitted delay model).
    "gamma": LatencyModel(_gamma_one, _gamma_many, lambda c: None),
}
"""v2v.latency_distribution -> its model; a new distribution is one entry."""

LatencyDistribution = str
LATENCY_DISTRIBUTIONS: tuple[str, ...] = tuple(LATENCY_MODELS)

MESSAGE_SETS: tuple[str, ...] = ("cpm+cam", "cpm")
"""v2v.messages under its_g5: which ETSI services send."""

DCC_MODES: tuple[str, ...] = ("reactive", "off")
"""v2v.dcc under its_g5."""


@dataclass(frozen=True)
class ChannelConfig:
    """The V2V link. Defaults and their sources (the paper's PreScan V2X link gives no values):

    - latency_s = 0.1 s, fixed: the maximum end-to-end latency 3GPP TS 22.185 requires of V2X
      safety messages (100 ms); a conservative choice for DSRC or C-V2X, which measure lower.
    - latency_distribution: "fixed" (every message latency_s), "uniform" (latency_s +- latency_jitter_s)
      or "gamma" (mean latency_s, shape gamma_shape, as MOSAIC's fitted delay model).
    - loss_probability = 0: the paper assumes working communication.
    - range_m = 300 m: a typical DSRC / C-V2X communication range.
    - interval_s = 0.02 s: one broadcast per simulation step, as in the paper.
    - max_age_s = 1.0 s: information measured longer ago is not used; 1 s is the longest generation
      interval of ETSI collective perception messages (TS 103 324). A latency that makes every
      message older than this on arrival (fixed at or above it, or uniform with its smallest value
      at or above it) is a configuration error: the run would silently be one without V2V. With a
      random latency the messages that arrive too old are counted (ChannelStats.too_old).
    - extrapolate = false: use the received state as is; true moves it forward by its age at its
      reported velocity (latency compensation).
    - model = "abstract": the channel model (v2v_controller.channels.CHANNEL_MODELS, checked when
      the run's configuration is loaded and when its channel is built): "abstract" is the paper's idealised
      link (every message independently lost with loss_probability, else delayed by a latency
      drawn from latency_distribution, within range_m); "its_g5" is IEEE 802.11p with ETSI's
      message rules (v2v_controller.its_g5_channel; docs/channel.md): loss by distance and channel
      load, latency from congestion control and the MAC, CPMs and CAMs sent as ETSI generates them.
      The abstract link's latency, loss, range and interval keys do not apply to it.

    The its_g5 model's own keys (inert for "abstract"):

    - tx_power_dbm = 23, data_rate_mbps = 6: Sepulcre et al. (2022)'s evaluation radio (ETSI EN
      302 571 allows up to 33 dBm EIRP; 6 Mb/s is the ITS-G5 control channel's default rate).
    - messages = "cpm+cam": the CP service (TS 103 324) on every sensing vehicle and the CA service
      (EN 302 637-2) on every V2X vehicle, AVs included; "cpm": CPMs only.
    - dcc = "reactive": reactive DCC (TS 102 687 V1.2.1, Tables A.1/A.2 by airtime) gates each
      vehicle's transmissions by its CBR; "off": no congestion control.
    - cpm_sensor_range_m = 150, cpm_sensor_fov_deg = 90: where a CPM sender perceives vehicles
      (type-B objects, no occlusion) for the objects it carries; the defaults are SensorConfig's.
    """

    latency_s: float = 0.1
    latency_distribution: LatencyDistribution = "fixed"
    latency_jitter_s: float = 0.0
    gamma_shape: float = 2.0
    loss_probability: float = 0.0
    range_m: float = 300.0
    interval_s: float = 0.02
    max_age_s: float = 1.0
    extrapolate: bool = False
    model: str = "abstract"
    tx_power_dbm: float = 23.0
    data_rate_mbps: float = 6.0
    messages: str = "cpm+cam"
    dcc: str = "reactive"
    cpm_sensor_range_m: float = 150.0
    cpm_sensor_fov_deg: float = 90.0

    def __post_init__(self) -> None:
        require_non_negative("v2v.latency_s", self.latency_s)
        require_choice("v2v.latency_distribution", self.latency_distribution, LATENCY_DISTRIBUTIONS)
        require_non_negative("v2v.latency_jitter_s", self.latency_jitter_s)
        if self.latency_distribution == "uniform" and self.latency_jitter_s > self.latency_s:
            raise ConfigError(
                "v2v.latency_jitter_s",
                self.latency_jitter_s,
                "must be <= v2v.latency_s (no negative latency)",
            )
        require_positive("v2v.gamma_shape", self.gamma_shape)
        require_in_range("v2v.loss_probability", self.loss_probability, 0.0, 1.0)
        require_positive("v2v.range_m", self.range_m)
        require_positive("v2v.interval_s", self.interval_s)
        require_positive("v2v.max_age_s", self.max_age_s)
        require_bool("v2v.extrapolate", self.extrapolate)
        if not isinstance(self.model, str) or not self.model:  # a registered name: v2v_controller.channels
            raise ConfigError("v2v.model", self.model, "must name a channel model")
        require_in_range("v2v.tx_power_dbm", self.tx_power_dbm, -10.0, 44.8)
        require_in_range("v2v.data_rate_mbps", self.data_rate_mbps, 3.0, 27.0)
        require_choice("v2v.messages", self.messages, MESSAGE_SETS)
        require_choice("v2v.dcc", self.dcc, DCC_MODES)
        require_positive("v2v.cpm_sensor_range_m", self.cpm_sensor_range_m)
        require_in_range("v2v.cpm_sensor_fov_deg", self.cpm_sensor_fov_deg, 0.0, 360.0)
        require_positive("v2v.cpm_sensor_fov_deg", self.cpm_sensor_fov_deg)
        shortest_s = LATENCY_MODELS[self.latency_distribution].shortest_s(self)
        if shortest_s is not None and shortest_s >= self.max_age_s:
            raise ConfigError(
                "v2v.latency_s",
                self.latency_s,
                f"every V2V message would arrive at least {shortest_s:g} s old, at or above"
                f" v2v.max_age_s = {self.max_age_s:g} s, and be discarded: lower v2v.latency_s or"
                " raise v2v.max_age_s above it",
            )


class Message(NamedTuple):
    """A V2V message: the envelope (who sent it to whom, when, its place in the channel's sending
    order) around its payload. The payload of a collective-perception message is one perceived
    object, the sender's Detection as it measured it (after ETSI's CPM perceived-object container);
    another message type is another payload class and its producer.
    """

    sender_id: str
    receiver_id: str
    send_time_s: float
    arrival_time_s: float
    sequence: int
    payload: Detection


_InFlight = tuple[float, int, Message]
"""A message in flight in a heap: (arrival time in s, sending order, the message)."""

_new_message = tuple.__new__
"""Message(...) without the NamedTuple's keyword-parsing constructor: a crowded step builds a
thousand messages, and this builds each in half the time (the same tuple)."""


def draw_latency_s(config: ChannelConfig, rng: np.random.Generator) -> float:
    """One latency (s) from the configured distribution."""
    return LATENCY_MODELS[config.latency_distribution].draw(config, rng)


def draw_latencies_s(config: ChannelConfig, rng: np.random.Generator, count: int) -> FloatArray:
    """`count` latencies (s) at once: the same values, from the same stream, as `count` calls of
    `draw_latency_s`.
    """
    return LATENCY_MODELS[config.latency_distribution].draw_many(config, rng, count)


def _distance_m(receiver: VehicleState, x_m: float, y_m: float) -> float:
    """Distance (m) from (x, y) to the receiver, computed as the bulk path computes it."""
    dx, dy = receiver.x_m - x_m, receiver.y_m - y_m
    return math.sqrt(dx * dx + dy * dy)


# Up to this many (detection, receiver) pairs per broadcast, plain Python beats numpy.
_SCALAR_PAIRS = 16

_GROUPED_FROM = 200
"""From this many delivered messages in one broadcast_many, they are built and queued receiver by
receiver (no Python per message) rather than one by one. broadcast_many then every receiver's
deliver, fixed latency, medians over 300 steps: 18 messages 91 us one by one against 116 grouped,
128: 200 against 210, 300: 339 against 319, 800: 920 against 772, 5,000: 7.0 ms against 6.2
(the density bench's step at ~1,000 vehicles delivers ~700)."""


@dataclass
class ChannelStats:
    """Counters over a run: messages offered to the channel, out of range, lost, delivered, and of
    the delivered those that arrived older than max_age_s (never usable: too_old).
    """

    sent: int = 0
    out_of_range: int = 0
    lost: int = 0
    delivered: int = 0
    too_old: int = 0


class V2VChannel:
    """Holds messages in flight; `deliver` hands each receiver what has arrived by a given time."""

    def __init__(self, config: ChannelConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._loss_rng, self._latency_rng = rng.spawn(2)
        # Per receiver, the messages in flight ordered by (arrival, sending order): a FIFO while
        # they arrive in the order they were sent (a fixed latency: every message of the abstract
        # link), a heap once one overtakes another (random latencies, the its_g5 radio).
        self._in_flight: dict[str, deque[Message] | list[_InFlight]] = {}
        self._sequence = 0
        self.stats = ChannelStats()

    def broadcast(
        self,
        sender: VehicleState,
        detections: list[Detection],
        receivers: list[VehicleState],
        time_s: float,
    ) -> None:
        """Send every detection from `sender` to every other receiver at `time_s` (s).

        Loss and latency are drawn for every (detection, receiver) pair in that order (detection-
        major), from the two streams: scalars for a few pairs, one array per stream for many (the
        same values); only messages that arrive become objects.
        """
        config = self.config
        others = [r for r in receivers if r.vehicle_id != sender.vehicle_id]
        pairs = len(detections) * len(others)
        if pairs == 0:
            return
        sx, sy, range_m = sender.x_m, sender.y_m, config.range_m
        self.stats.sent += pairs
        if pairs <= _SCALAR_PAIRS:
            # A few pairs: scalar draws (the same stream values as the bulk draws), no numpy overhead.
            lost_list = [float(self._loss_rng.random()) < config.loss_probability for _ in range(pairs)]
            latency_list = [draw_latency_s(config, self._latency_rng) for _ in range(pairs)]
            reached_list = [_distance_m(r, sx, sy) <= range_m for r in others] * len(detections)
            delivered_list = []
            for index in range(pairs):
                if not reached_list[index]:
                    self.stats.out_of_range += 1
                elif lost_list[index]:
                    self.stats.lost += 1
                else:
                    delivered_list.append(index)
            arrivals = [time_s + latency_list[index] for index in delivered_list]
        else:
            lost = self._loss_rng.random(pairs) < config.loss_probability
            latencies = draw_latencies_s(config, self._latency_rng, pairs)
            reached = np.array([_distance_m(r, sx, sy) <= range_m for r in others])
            reached_pairs = np.tile(reached, len(detections))
            self.stats.out_of_range += pairs - int(reached_pairs.sum())
            self.stats.lost += int((reached_pairs & lost).sum())
            delivered = np.flatnonzero(reached_pairs & ~lost)
            delivered_list = delivered.tolist()
            arrivals = (time_s + latencies[delivered]).tolist()
        if delivered_list:
            self._enqueue(sender, detections, others, delivered_list, arrivals, time_s)

    def broadcast_many(
        self,
        sends: list[tuple[VehicleState, list[Detection]]],
        receivers: list[VehicleState],
        time_s: float,
    ) -> None:
        """`broadcast` for each (sender, detections) in order, with the same draws and messages, but
        one distance matrix and one draw per stream for them all (for steps with many senders).
        """
        receiver_ids = {r.vehicle_id for r in receivers}
        total = sum(len(d) * (len(receivers) - (s.vehicle_id in receiver_ids)) for s, d in sends)
        if total <= _SCALAR_PAIRS or not receivers:
            for sender, detections in sends:
                self.broadcast(sender, detections, receivers, time_s)
            return
        config = self.config
        lost = self._loss_rng.random(total) < config.loss_probability
        latency = draw_latencies_s(config, self._latency_rng, total)
        # Every (sender, detection, receiver other than the sender) pair, in the order `broadcast`
        # draws them: sender-major, then detection, then receiver.
        index_of = {r.vehicle_id: j for j, r in enumerate(receivers)}
        count_r = len(receivers)
        own_col = np.array([index_of.get(sender.vehicle_id, count_r) for sender, _ in sends])
        n_det = np.array([len(detections) for _, detections in sends])
        n_other = count_r - (own_col < count_r)
        size = n_det * n_other
        sender_of = np.repeat(np.arange(len(sends)), size)
        local = np.arange(total) - np.repeat(np.cumsum(size) - size, size)
        width = n_other[sender_of]
        column = local % width
        column += column >= own_col[sender_of]  # skip the sender's own column
        detection_of = np.repeat(np.cumsum(n_det) - n_det, size) + local // width
        receiver_xy = np.array([(r.x_m, r.y_m) for r in receivers])
        sender_xy = np.array([(sender.x_m, sender.y_m) for sender, _ in sends])
        offset = receiver_xy[column] - sender_xy[sender_of]
        reached = np.sqrt(offset[:, 0] * offset[:, 0] + offset[:, 1] * offset[:, 1]) <= config.range_m
        self.stats.sent += total
        self.stats.out_of_range += total - int(reached.sum())
        self.stats.lost += int((reached & lost).sum())
        delivered = np.flatnonzero(reached & ~lost)
        if delivered.size == 0:
            return
        flat = [d for _, detections in sends for d in detections]
        sender_ids = [sender.vehicle_id for sender, _ in sends]
        receiver_ids_of = [r.vehicle_id for r in receivers]
        if delivered.size < _GROUPED_FROM or len(index_of) < count_r:
            # (A receiver listed twice, which no caller does, gets its messages in sending order
            # only one by one: grouping goes by the receiver's place in the list.)
            put = self._put
            for arrival, sender, column_of, found in zip(
                (time_s + latency[delivered]).tolist(),
                sender_of[delivered].tolist(),
                column[delivered].tolist(),
                detection_of[delivered].tolist(),
                strict=True,
            ):
                put(sender_ids[sender], receiver_ids_of[column_of], flat[found], time_s, arrival)
            return
        # The messages in sending order take the next sequence numbers; they are built and queued
        # receiver by receiver (each receiver's in sending order), so no Python runs per message.
        count = delivered.size
        base = self._sequence
        self._sequence = base + count
        to = column[delivered]
        order = np.argsort(to, kind="stable")
        to = to[order]
        senders = list(map(sender_ids.__getitem__, sender_of[delivered][order].tolist()))
        payloads = list(map(flat.__getitem__, detection_of[delivered][order].tolist()))
        arrivals = (time_s + latency[delivered])[order].tolist()
        sequences = (base + order).tolist()
        starts = np.flatnonzero(np.concatenate(([True], to[1:] != to[:-1])))
        ends = np.append(starts[1:], count)
        for start, end, receiver in zip(starts.tolist(), ends.tolist(), to[starts].tolist(), strict=True):
            receiver_id = receiver_ids_of[receiver]
            fields = zip(
                senders[start:end],
                repeat(receiver_id),
                repeat(time_s),
                arrivals[start:end],
                sequences[start:end],
                payloads[start:end],
            )
            self._queue_all(receiver_id, list(map(_new_message, repeat(Message), fields)))

    def _enqueue(
        self,
        sender: VehicleState,
        detections: list[Detection],
        others: list[VehicleState],
        delivered: list[int],
        arrivals: list[float],
        time_s: float,
    ) -> None:
        """Put the delivered (detection, receiver) pairs, indexed detection-major, in flight."""
        width = len(others)
        for index, arrival in zip(delivered, arrivals, strict=True):
            self._put(
                sender.vehicle_id,
                others[index % width].vehicle_id,
                detections[index // width],
                time_s,
                arrival,
            )

    def _put(
        self, sender_id: str, receiver_id: str, detection: Detection, send_s: float, arrival_s: float
    ) -> None:
        """One message in flight, with the next sequence number (_queue)."""
        sequence = self._sequence
        self._sequence = sequence + 1
        message = _new_message(Message, (sender_id, receiver_id, send_s, arrival_s, sequence, detection))
        self._queue(receiver_id, message)

    def _queue(self, receiver_id: str, message: Message) -> None:
        """A message in flight, ordered by arrival, then by sending order: in a FIFO of messages
        while each arrives no earlier than those before it, else in a heap of _InFlight entries."""
        arrival_s = message.arrival_time_s
        queue = self._in_flight.get(receiver_id)
        if queue is None:
            self._in_flight[receiver_id] = deque((message,))
        elif isinstance(queue, deque):
            if not queue or queue[-1].arrival_time_s <= arrival_s:
                queue.append(message)  # arrives no earlier than every message before it
            else:
                # Sorted by (arrival, sequence), the FIFO's entries are already a heap.
                heap = [(m.arrival_time_s, m.sequence, m) for m in queue]
                heapq.heappush(heap, (arrival_s, message.sequence, message))
                self._in_flight[receiver_id] = heap
        else:
            heapq.heappush(queue, (arrival_s, message.sequence, message))

    def _queue_all(self, receiver_id: str, messages: list[Message]) -> None:
        """`_queue` each message (sequence ascending) in turn: at once where all go to the FIFO's end
        (each arrives no earlier than the one before it: every message of a fixed latency)."""
        queue = self._in_flight.get(receiver_id)
        if queue is None or isinstance(queue, deque):
            arrivals = [m.arrival_time_s for m in messages]
            last_s = queue[-1].arrival_time_s if queue else -math.inf
            if last_s <= arrivals[0] and all(map(operator.le, arrivals, arrivals[1:])):
                if queue is None:
                    self._in_flight[receiver_id] = deque(messages)
                else:
                    queue.extend(messages)
                return
        for message in messages:
            self._queue(receiver_id, message)

    def deliver(self, receiver_id: str, time_s: float) -> list[Message]:
        """Messages for `receiver_id` that have arrived by `time_s`, in order of arrival."""
        queue = self._in_flight.get(receiver_id)
        delivered: list[Message] = []
        due_s = time_s + TIME_EPS_S
        if isinstance(queue, deque):
            if queue and queue[-1].arrival_time_s <= due_s:
                delivered = list(queue)  # all of it has arrived (the FIFO is ordered by arrival)
                queue.clear()
            while queue and queue[0].arrival_time_s <= due_s:
                delivered.append(queue.popleft())
        elif queue:
            while queue and queue[0][0] <= due_s:
                delivered.append(heapq.heappop(queue)[2])
        if queue is not None and not queue:
            del self._in_flight[receiver_id]  # a receiver that left holds nothing; one back starts a FIFO
        if delivered:
            self.stats.delivered += len(delivered)
            oldest_usable_s = time_s - self.config.max_age_s - TIME_EPS_S
            too_old = 0
            for message in delivered:
                if message.payload.measurement_time_s < oldest_usable_s:
                    too_old += 1
            self.stats.too_old += too_old
        return delivered


class Channel(Protocol):
    """What the co-simulation needs of a channel model: take each step's broadcasts, hand each
    receiver what has arrived, count what happened (ChannelStats)."""

    config: ChannelConfig
    stats: ChannelStats

    def broadcast_many(
        self, sends: list[tuple[VehicleState, list[Detection]]], receivers: list[VehicleState], time_s: float
    ) -> None: ...

    def deliver(self, receiver_id: str, time_s: float) -> list[Message]: ...


@runtime_checkable
class GeneratingChannel(Protocol):
    """A channel model that decides itself when each vehicle sends, and what (message generation
    rules, congestion control): CoSimulation hands it every step's world, each sensing vehicle's
    latest confirmed detections, the ids of the vehicles that may send, and the receivers (AVs),
    instead of offering it a broadcast every v2v.interval_s. `needs_fleet(time_s)`: whether it
    needs every vehicle's state at this step (WorldSnapshot.fleet)."""

    def needs_fleet(self, time_s: float) -> bool: ...

    def send_step(
        self,
        snapshot: WorldSnapshot,
        latest: Mapping[str, list[Detection]],
        sender_ids: Sequence[str],
        receivers: list[VehicleState],
    ) -> None: ...


def usable_state(payload: Detection, time_s: float, config: ChannelConfig) -> Detection | None:
    """A received object's state as usable at `time_s`: None if older than max_age_s, moved forward
    by its age at its velocity when `extrapolate` is on, else unchanged.
    """
    age_s = time_s - payload.measurement_time_s
    if age_s > config.max_age_s + TIME_EPS_S:
        return None
    if not config.extrapolate or age_s <= 0.0:
        return payload
    return payload._replace(
        x_m=payload.x_m + payload.vx_mps * age_s, y_m=payload.y_m + payload.vy_mps * age_s
    )
