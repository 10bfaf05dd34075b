"""The V2V channel: latency, loss, range, ordering, reproducibility, message ageing, config checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from v2v_controller.channel import (
    ChannelConfig,
    V2VChannel,
    draw_latency_s,
    usable_state,
)
from v2v_controller.sensor import Detection
from v2v_controller.validation import ConfigError
from v2v_controller.world import VehicleState


def vehicle(vehicle_id: str, x: float, y: float = 0.0) -> VehicleState:
    return VehicleState(vehicle_id, x, y, 90.0, 10.0, 0.0, 5.0, 2.0)


def detection(object_id: str = "p0", t: float = 1.0, x: float = 600.0, y: float = -6.0) -> Detection:
    return Detection("tx", object_id, "pedestrian", x, y, 0.0, 1.2, t, 1.0)


TX = vehicle("tx", 0.0)
AV = vehicle("av", -50.0)


def channel(seed: int = 0, **kwargs) -> V2VChannel:
    return V2VChannel(ChannelConfig(**kwargs), np.random.default_rng(seed))


def send_many(ch: V2VChannel, count: int, receivers=(AV,), step_s: float = 0.02) -> None:
    for k in range(count):
        ch.broadcast(TX, [detection(f"p{k}", k * step_s)], list(receivers), k * step_s)


# --------------------------------------------------------------------------------------------------
# Latency


def test_fixed_latency_delivers_exactly_at_arrival() -> None:
    ch = channel(latency_s=0.1)
    ch.broadcast(TX, [detection()], [TX, AV], 1.0)
    assert ch.deliver("av", 1.0) == []
    assert ch.deliver("av", 1.08) == []
    got = ch.deliver("av", 1.10)
    assert len(got) == 1
    message = got[0]
    assert message.arrival_time_s == pytest.approx(1.1)
    assert message.send_time_s == 1.0
    assert (message.sender_id, message.receiver_id, message.payload.object_id) == ("tx", "av", "p0")
    assert message.payload.observer_id == "tx"  # the sender's own detection, not a copy of its fields
    assert (message.payload.x_m, message.payload.y_m, message.payload.vx_mps, message.payload.vy_mps) == (
        600.0,
        -6.0,
        0.0,
        1.2,
    )
    assert message.payload.measurement_time_s == 1.0
    assert message.payload.object_class == "pedestrian"
    assert ch.deliver("av", 2.0) == []  # taken once
    assert ch.stats.delivered == 1


def test_fixed_latency_on_an_accumulated_time_grid() -> None:
    ch = channel(latency_s=0.1)
    t = 0.0
    for _ in range(50):
        t += 0.02
    ch.broadcast(TX, [detection()], [AV], t)
    for _ in range(4):
        t += 0.02
        assert ch.deliver("av", t) == []
    t += 0.02
    assert len(ch.deliver("av", t)) == 1


def test_zero_latency_delivers_at_send_time() -> None:
    ch = channel(latency_s=0.0)
    ch.broadcast(TX, [detection()], [AV], 3.0)
    got = ch.deliver("av", 3.0)
    assert len(got) == 1 and got[0].arrival_time_s == 3.0


def test_sender_never_receives_its_own_message() -> None:
    ch = channel(latency_s=0.0)
    ch.broadcast(TX, [detection()], [TX, AV], 0.0)
    assert ch.deliver("tx", 10.0) == []
    assert ch.stats.sent == 1  # only the tx -> av pair was offered


def test_every_detection_to_every_receiver() -> None:
    ch = channel(latency_s=0.0)
    others = [vehicle("r1", 10.0), vehicle("r2", 20.0)]
    ch.broadcast(TX, [detection("p0"), detection("p1")], [TX, *others], 0.0)
    assert ch.stats.sent == 4
    for r in others:
        assert [m.payload.object_id for m in ch.deliver(r.vehicle_id, 0.0)] == ["p0", "p1"]


def test_uniform_latency_stays_within_jitter() -> None:
    ch = channel(seed=3, latency_s=0.1, latency_distribution="uniform", latency_jitter_s=0.05)
    send_many(ch, 500)
    latencies = np.array([m.arrival_time_s - m.send_time_s for m in ch.deliver("av", 100.0)])
    assert len(latencies) == 500
    assert latencies.min() >= 0.05 - 1e-12
    assert latencies.max() <= 0.15 + 1e-12
    assert latencies.std() > 0.01  # it really varies
    assert latencies.mean() == pytest.approx(0.1, abs=0.005)


def test_gamma_latency_mean() -> None:
    config = ChannelConfig(latency_s=0.1, latency_distribution="gamma", gamma_shape=2.0)
    rng = np.random.default_rng(11)
    draws = np.array([draw_latency_s(config, rng) for _ in range(4000)])
    assert (draws >= 0.0).all()
    # sd of the mean: 0.1 / sqrt(2) / sqrt(4000) = 0.0011
    assert draws.mean() == pytest.approx(0.1, abs=0.006)
    assert draws.var() == pytest.approx(0.1**2 / 2.0, rel=0.2)  # gamma: mean^2 / shape


def test_gamma_latency_in_channel_mean() -> None:
    ch = channel(seed=5, latency_s=0.1, latency_distribution="gamma")
    send_many(ch, 2000)
    latencies = np.array([m.arrival_time_s - m.send_time_s for m in ch.deliver("av", 1e6)])
    assert len(latencies) == 2000
    assert latencies.mean() == pytest.approx(0.1, abs=0.008)


def test_gamma_with_zero_latency_is_zero() -> None:
    config = ChannelConfig(latency_s=0.0, latency_distribution="gamma")
    assert draw_latency_s(config, np.random.default_rng(0)) == 0.0


# --------------------------------------------------------------------------------------------------
# Loss and range


def test_total_loss_delivers_nothing() -> None:
    ch = channel(loss_probability=1.0)
    send_many(ch, 100)
    assert ch.deliver("av", 1e6) == []
    assert ch.stats.lost == 100
    assert ch.stats.sent == 100
    assert ch.stats.delivered == 0


def test_partial_loss_share() -> None:
    count = 3000
    ch = channel(seed=1, loss_probability=0.3)
    send_many(ch, count)
    delivered = len(ch.deliver("av", 1e6))
    # Binomial(3000, 0.7): sd = sqrt(3000 * 0.21) = 25 messages; allow 5 sd.
    assert abs(delivered - 0.7 * count) <= 5 * math.sqrt(count * 0.21)
    assert ch.stats.lost + delivered == count
    assert ch.stats.delivered == delivered


def test_out_of_range_is_not_delivered() -> None:
    ch = channel(range_m=100.0, latency_s=0.0)
    far = vehicle("far", 150.0)
    near = vehicle("near", 99.0)
    ch.broadcast(TX, [detection()], [far, near], 0.0)
    assert ch.deliver("far", 10.0) == []
    assert len(ch.deliver("near", 10.0)) == 1
    assert ch.stats.out_of_range == 1
    assert ch.stats.sent == 2


def test_range_is_euclidean() -> None:
    ch = channel(range_m=100.0, latency_s=0.0)
    diagonal = vehicle("diag", 80.0, 61.0)  # 100.6 m away
    ch.broadcast(TX, [detection()], [diagonal], 0.0)
    assert ch.deliver("diag", 1.0) == []
    assert ch.stats.out_of_range == 1


# --------------------------------------------------------------------------------------------------
# Reproducibility and stream independence


def _arrivals(seed: int, **kwargs) -> dict[str, float]:
    ch = channel(seed=seed, **kwargs)
    send_many(ch, 200)
    return {m.payload.object_id: m.arrival_time_s for m in ch.deliver("av", 1e6)}


RANDOM = {
    "latency_s": 0.1,
    "latency_distribution": "uniform",
    "latency_jitter_s": 0.08,
    "loss_probability": 0.2,
}


def test_same_seed_same_messages() -> None:
    assert _arrivals(42, **RANDOM) == _arrivals(42, **RANDOM)


def test_different_seed_different_messages() -> None:
    assert _arrivals(42, **RANDOM) != _arrivals(43, **RANDOM)


def test_loss_probability_does_not_change_latencies() -> None:
    base = dict(RANDOM, loss_probability=0.0)
    lossy = dict(RANDOM, loss_probability=0.5)
    all_msgs = _arrivals(9, **base)
    some_msgs = _arrivals(9, **lossy)
    assert len(all_msgs) == 200
    assert 0 < len(some_msgs) < 200
    common = set(all_msgs) & set(some_msgs)
    assert common == set(some_msgs)
    for object_id in common:
        assert some_msgs[object_id] == all_msgs[object_id], object_id


def test_range_does_not_change_other_latencies() -> None:
    # Draws are made for every pair, in range or not: an extra far receiver shifts nothing for others.
    def run(receivers):
        ch = channel(seed=4, range_m=100.0, **RANDOM)
        send_many(ch, 100, receivers=receivers)
        return {m.payload.object_id: m.arrival_time_s for m in ch.deliver("av", 1e6)}

    assert run([vehicle("far", 500.0), AV]) == run([vehicle("far", 50.0), AV])


# --------------------------------------------------------------------------------------------------
# Ordering


def test_messages_arrive_in_order_of_arrival() -> None:
    ch = channel(seed=2, latency_s=0.1, latency_distribution="uniform", latency_jitter_s=0.09)
    send_many(ch, 100, step_s=0.01)
    got = ch.deliver("av", 100.0)
    assert len(got) == 100
    arrivals = [m.arrival_time_s for m in got]
    assert arrivals == sorted(arrivals)
    sends = [m.send_time_s for m in got]
    assert sends != sorted(sends)  # the random latencies did reorder some messages


def test_partial_delivery_only_what_has_arrived() -> None:
    ch = channel(seed=2, latency_s=0.1, latency_distribution="uniform", latency_jitter_s=0.09)
    send_many(ch, 100, step_s=0.01)
    early = ch.deliver("av", 0.5)
    assert early and all(m.arrival_time_s <= 0.5 + 1e-9 for m in early)
    rest = ch.deliver("av", 100.0)
    assert all(m.arrival_time_s > 0.5 for m in rest)
    assert len(early) + len(rest) == 100


def test_ties_arrive_in_order_of_sending() -> None:
    ch = channel(latency_s=0.1)
    ch.broadcast(TX, [detection("first"), detection("second")], [AV], 0.0)
    ch.broadcast(TX, [detection("third")], [AV], 0.0)
    assert [m.payload.object_id for m in ch.deliver("av", 1.0)] == ["first", "second", "third"]


# --------------------------------------------------------------------------------------------------
# usable_state


def _message(measured_s: float = 1.0) -> Detection:
    return Detection("tx", "p0", "pedestrian", 600.0, -6.0, 2.0, -1.0, measured_s, 1.0)


def test_usable_state_too_old_is_none() -> None:
    config = ChannelConfig(max_age_s=1.0)
    assert usable_state(_message(1.0), 2.2, config) is None
    assert usable_state(_message(1.0), 2.0, config) is not None  # exactly max_age is still usable


def test_usable_state_without_extrapolation_is_unchanged() -> None:
    message = _message(1.0)
    assert usable_state(message, 1.5, ChannelConfig(extrapolate=False)) == message


def test_usable_state_with_extrapolation_moves_by_velocity_times_age() -> None:
    message = _message(1.0)
    moved = usable_state(message, 1.5, ChannelConfig(extrapolate=True))
    assert moved is not None
    assert moved.x_m == pytest.approx(600.0 + 2.0 * 0.5)
    assert moved.y_m == pytest.approx(-6.0 - 1.0 * 0.5)
    assert (moved.vx_mps, moved.vy_mps) == (2.0, -1.0)
    assert moved.measurement_time_s == 1.0  # the timestamp says what was measured when


def test_usable_state_extrapolation_at_zero_age() -> None:
    message = _message(1.0)
    assert usable_state(message, 1.0, ChannelConfig(extrapolate=True)) == message


# --------------------------------------------------------------------------------------------------
# Config validation


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        pytest.param({"loss_probability": 1.5}, "v2v.loss_probability", id="loss-above-1"),
        pytest.param({"loss_probability": -0.1}, "v2v.loss_probability", id="loss-negative"),
        pytest.param({"latency_s": -0.1}, "v2v.latency_s", id="negative-latency"),
        pytest.param({"latency_s": float("nan")}, "v2v.latency_s", id="nan-latency"),
        pytest.param({"latency_s": float("inf")}, "v2v.latency_s", id="inf-latency"),
        pytest.param(
            {"latency_distribution": "normal"}, "v2v.latency_distribution", id="unknown-distribution"
        ),
        pytest.param(
            {"latency_distribution": "uniform", "latency_s": 0.05, "latency_jitter_s": 0.1},
            "v2v.latency_jitter_s",
            id="uniform-jitter-above-latency",
        ),
        pytest.param({"latency_jitter_s": -0.01}, "v2v.latency_jitter_s", id="negative-jitter"),
        pytest.param({"gamma_shape": 0.0}, "v2v.gamma_shape", id="zero-gamma-shape"),
        pytest.param({"range_m": 0.0}, "v2v.range_m", id="zero-range"),
        pytest.param({"max_age_s": -1.0}, "v2v.max_age_s", id="negative-max-age"),
        pytest.param({"extrapolate": 1}, "v2v.extrapolate", id="non-bool-extrapolate"),
    ],
)
def test_channel_config_rejects(kwargs, field) -> None:
    with pytest.raises(ConfigError) as info:
        ChannelConfig(**kwargs)
    assert info.value.field == field
    assert field in str(info.value)


def test_channel_config_accepts_edges() -> None:
    ChannelConfig(loss_probability=0.0)
    ChannelConfig(loss_probability=1.0)
    ChannelConfig(latency_s=0.0)
    ChannelConfig(latency_distribution="uniform", latency_s=0.1, latency_jitter_s=0.1)
    # Jitter above the latency is only a problem for the uniform distribution.
    assert (
        ChannelConfig(latency_distribution="fixed", latency_s=0.05, latency_jitter_s=0.1).latency_jitter_s
        == 0.1
    )


@pytest.mark.parametrize("distribution", ["fixed", "uniform", "gamma"])
def test_scalar_and_bulk_broadcasts_give_the_same_messages(monkeypatch, distribution) -> None:
    """Small broadcasts draw scalars, large ones arrays: the same streams, so the same messages."""
    import v2v_controller.channel as channel_module

    config = ChannelConfig(
        latency_s=0.2,
        latency_distribution=distribution,
        latency_jitter_s=0.1,
        loss_probability=0.3,
        range_m=60.0,
    )
    sender = VehicleState("tx", 0.0, 0.0, 90.0, 10.0, 0.0, 5.0, 1.8)
    receivers = [VehicleState(f"r{i}", 10.0 * i, 3.0, 90.0, 10.0, 0.0, 5.0, 1.8) for i in range(10)]
    detections = [Detection("tx", f"p{k}", "pedestrian", 5.0 * k, 1.0, 0.0, 1.2, 0.5, 1.0) for k in range(4)]

    def run(threshold: int) -> tuple[list, channel_module.ChannelStats]:
        monkeypatch.setattr(channel_module, "_SCALAR_PAIRS", threshold)
        channel = V2VChannel(config, np.random.default_rng(42))
        for step in range(5):
            channel.broadcast(sender, detections, receivers, 0.5 + 0.02 * step)
        got = [m for r in receivers for m in channel.deliver(r.vehicle_id, 10.0)]
        return got, channel.stats

    scalar, scalar_stats = run(10**6)
    bulk, bulk_stats = run(0)
    assert scalar == bulk and scalar_stats == bulk_stats
    assert 0 < scalar_stats.lost < scalar_stats.sent and scalar_stats.out_of_range > 0


def test_one_broadcast_for_many_senders_equals_one_per_sender() -> None:
    config = ChannelConfig(latency_s=0.1, latency_distribution="gamma", loss_probability=0.25, range_m=80.0)
    vehicles = [VehicleState(f"v{i:02d}", 12.0 * i, 0.0, 90.0, 10.0, 0.0, 5.0, 1.8) for i in range(20)]

    def seen(i: int) -> list[Detection]:
        return [
            Detection(vehicles[i].vehicle_id, f"p{k}", "pedestrian", 1.0 * k, 0.0, 0.0, 1.0, 0.5, 1.0)
            for k in range(1 + i % 3)
        ]

    sends = [(vehicles[i], seen(i)) for i in range(0, 20, 3)]
    receivers = vehicles[::2]  # some senders receive too (they skip themselves)
    together, apart = (
        V2VChannel(config, np.random.default_rng(7)),
        V2VChannel(config, np.random.default_rng(7)),
    )
    together.broadcast_many(sends, receivers, 0.5)
    for sender, detections in sends:
        apart.broadcast(sender, detections, receivers, 0.5)
    for receiver in receivers:
        assert together.deliver(receiver.vehicle_id, 5.0) == apart.deliver(receiver.vehicle_id, 5.0)
    assert together.stats == apart.stats and together.stats.lost > 0 and together.stats.out_of_range > 0


@pytest.mark.parametrize(
    "config",
    [
        pytest.param(ChannelConfig(latency_s=0.1), id="fixed"),
        pytest.param(ChannelConfig(latency_s=0.0), id="fixed-zero"),
        pytest.param(
            ChannelConfig(latency_s=0.06, latency_distribution="uniform", latency_jitter_s=0.05), id="uniform"
        ),
        pytest.param(
            ChannelConfig(latency_s=0.05, latency_distribution="gamma", loss_probability=0.2), id="gamma"
        ),
    ],
)
@pytest.mark.parametrize("grouped_from", [0, 10**9], ids=["grouped", "one-by-one"])
def test_many_senders_over_many_steps_deliver_as_one_broadcast_per_sender(
    config: ChannelConfig, grouped_from: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """broadcast_many queues each receiver's messages at once where they go to the FIFO's end and one
    by one otherwise (or all one by one, below channel._GROUPED_FROM): step after step, with
    deliveries between (messages overtaking one another under a random latency, FIFOs turned into
    heaps), every receiver gets what per-sender broadcasts give it, in the same order, with the same
    envelopes."""
    import v2v_controller.channel as channel_module

    monkeypatch.setattr(channel_module, "_GROUPED_FROM", grouped_from)
    vehicles = [VehicleState(f"v{i:02d}", 9.0 * i, 0.0, 90.0, 10.0, 0.0, 5.0, 1.8) for i in range(24)]
    together, apart = (
        V2VChannel(config, np.random.default_rng(11)),
        V2VChannel(config, np.random.default_rng(11)),
    )
    receivers = vehicles[1::2]
    delivered = 0
    for step in range(40):
        time_s = 0.02 * step
        sends = [
            (
                vehicles[i],
                [
                    Detection(
                        vehicles[i].vehicle_id, f"p{k}", "pedestrian", 1.0 * k, step, 0.0, 1.0, time_s, 1.0
                    )
                    for k in range(1 + (i + step) % 3)
                ],
            )
            for i in range(step % 4, 24, 4)
        ]
        together.broadcast_many(sends, receivers, time_s)
        for sender, detections in sends:
            apart.broadcast(sender, detections, receivers, time_s)
        for receiver in receivers:
            got = together.deliver(receiver.vehicle_id, time_s)
            assert got == apart.deliver(receiver.vehicle_id, time_s)
            delivered += len(got)
    assert together.stats == apart.stats and delivered > 1000


# --------------------------------------------------------------------------------------------------
# The latency trap: a latency that makes every message too old to use


@pytest.mark.parametrize(
    "kwargs",
    [
        pytest.param({"latency_s": 1.0}, id="fixed-equal-to-max-age"),
        pytest.param({"latency_s": 1.5}, id="fixed-above-max-age"),
        pytest.param({"latency_s": 0.5, "max_age_s": 0.4}, id="fixed-above-a-lower-max-age"),
        pytest.param(
            {"latency_distribution": "uniform", "latency_s": 1.2, "latency_jitter_s": 0.2},
            id="uniform-shortest-equal-to-max-age",
        ),
    ],
)
def test_a_latency_that_discards_every_message_is_a_config_error(kwargs) -> None:
    with pytest.raises(ConfigError) as info:
        ChannelConfig(**kwargs)
    assert info.value.field == "v2v.latency_s"
    text = str(info.value)
    assert "v2v.max_age_s" in text and "\n" not in text


@pytest.mark.parametrize(
    "kwargs",
    [
        pytest.param({"latency_s": 0.99}, id="fixed-just-below"),
        pytest.param({"latency_s": 2.0, "max_age_s": 3.0}, id="fixed-below-a-raised-max-age"),
        pytest.param(
            {"latency_distribution": "uniform", "latency_s": 1.1, "latency_jitter_s": 0.2},
            id="uniform-some-in-time",
        ),
        pytest.param({"latency_distribution": "gamma", "latency_s": 2.0}, id="gamma-mean-above"),
    ],
)
def test_a_latency_some_messages_survive_is_accepted(kwargs) -> None:
    ChannelConfig(**kwargs)


def test_messages_arriving_too_old_are_counted() -> None:
    # Gamma latency with a 1 s mean and a 0.5 s age limit: every delivered message is counted as
    # too old exactly when its latency exceeds 0.5 s (recomputed here from the messages themselves).
    ch = channel(seed=3, latency_distribution="gamma", latency_s=1.0, max_age_s=0.5)
    send_many(ch, 200)
    delivered = []
    for k in range(0, 1000):
        delivered += ch.deliver("av", k * 0.02)
    assert len(delivered) == 200
    expected = sum(m.arrival_time_s - m.payload.measurement_time_s > 0.5 + 1e-9 for m in delivered)
    assert 0 < expected < 200
    assert ch.stats.too_old == expected
    assert ch.stats.delivered == 200


def test_fixed_latency_below_max_age_counts_none_too_old() -> None:
    ch = channel(latency_s=0.1)
    send_many(ch, 50)
    for k in range(100):
        ch.deliver("av", k * 0.02)
    assert ch.stats.delivered == 50 and ch.stats.too_old == 0


def test_a_receiver_listed_twice_gets_its_messages_in_sending_order() -> None:
    """No caller lists a receiver twice, but if one does the messages still come in sending order,
    as per-sender broadcasts give them (the grouped queue would have given one copy's, then the
    other's: found by a review)."""
    car = [VehicleState(f"v{i}", float(i), 0.0, 90.0, 0.0, 0.0, 4.5, 1.8) for i in range(10)]
    found = [Detection("v9", f"p{k}", "pedestrian", 0.0, 0.0, 0.0, 0.0, 0.0, 1.0) for k in range(150)]
    receivers = [car[1], car[2], car[1]]
    together, apart = (V2VChannel(ChannelConfig(), np.random.default_rng(0)) for _ in range(2))
    together.broadcast_many([(car[9], found)], receivers, 0.0)
    apart.broadcast(car[9], found, receivers, 0.0)
    got = together.deliver("v1", 1.0)
    assert got == apart.deliver("v1", 1.0) and len(got) == 300
    assert [m.sequence for m in got][:4] == [0, 2, 3, 5]
