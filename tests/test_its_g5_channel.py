"""The its_g5 channel model (v2v_controller.its_g5_channel) on synthetic worlds: the CBR against the
load recomputed by hand, DCC throttling a saturated channel, receptions against the link model's
PDR, latency against the MAC's closed form, and the co-simulation's plumbing."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from v2v_controller.channel import ChannelConfig, GeneratingChannel
from v2v_controller.channels import CHANNEL_MODELS, make_channel
from v2v_controller.its_g5 import RadioConfig, access_delay_s, channel_busy_ratio, pdr_table
from v2v_controller.its_g5_channel import LINK_COLUMNS, ItsG5Channel, MessageSizes, link_values
from v2v_controller.sensor import Detection
from v2v_controller.world import VehicleState, WorldSnapshot

STEP_S = 0.02


def _line(
    count: int, spacing_m: float, speed_mps: float, time_s: float, prefix: str = "v"
) -> list[VehicleState]:
    """`count` vehicles eastbound on y = 0, `spacing_m` apart, driving at `speed_mps`."""
    return [
        VehicleState(
            f"{prefix}{k:03d}", k * spacing_m + speed_mps * time_s, 0.0, 90.0, speed_mps, 0.0, 4.5, 1.8
        )
        for k in range(count)
    ]


def _run(channel: ItsG5Channel, world, seconds: float, senders=(), receivers=(), latest=None) -> None:
    for k in range(round(seconds / STEP_S) + 1):
        t = round(k * STEP_S, 10)
        vehicles = world(t)
        snapshot = WorldSnapshot(t, tuple(vehicles), (), tuple(vehicles))
        listed = [v for v in vehicles if v.vehicle_id in receivers]
        channel.send_step(snapshot, latest(t) if latest else {}, tuple(senders), listed)


def _hand_load(xy: np.ndarray, busy: np.ndarray, radio: RadioConfig) -> np.ndarray:
    """The load each vehicle senses, written out: sum_j busy_j Phi((P - PL(d_ij) - P_cs) / sigma),
    PL the WINNER+ B1 / free-space maximum at 5.89 GHz with d >= 3 m."""
    d = np.maximum(np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1]), 3.0)
    f = 5.89
    winner = np.where(
        d < 4 * 5.89e9 / 3e8,
        22.7 * np.log10(d) + 27 + 20 * math.log10(f),
        40 * np.log10(d) + 7.56 + 2.7 * math.log10(f),
    )
    loss = np.maximum(winner, 20 * np.log10(d) + 46.4 + 20 * math.log10(f / 5))
    return stats.norm.cdf((radio.tx_power_dbm - loss + 85.0) / 3.0) @ busy


def test_it_is_registered_and_generates_its_own_messages() -> None:
    assert "its_g5" in CHANNEL_MODELS
    channel = make_channel(ChannelConfig(model="its_g5"), np.random.default_rng(0))
    assert isinstance(channel, ItsG5Channel) and isinstance(channel, GeneratingChannel)
    abstract = make_channel(ChannelConfig(), np.random.default_rng(0))
    assert not isinstance(abstract, GeneratingChannel)
    assert set(link_values(abstract)) == set(LINK_COLUMNS)
    assert all(math.isnan(v) for v in link_values(abstract).values())


def test_the_cbr_is_the_load_of_what_went_on_air() -> None:
    """Parked vehicles (speed 0) send their first CAM in the first period (each at its own phase),
    then one a second: at 0.1 s every vehicle's CBR is the fit of the load of one CAM each over the
    first 100 ms, recomputed here from the path loss and the normal CDF."""
    channel = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(1))
    vehicles = _line(40, 12.0, 0.0, 0.0)
    ids = tuple(v.vehicle_id for v in vehicles)
    _run(channel, lambda t: vehicles, 0.1, receivers=ids)
    airtime = 40e-6 + 8e-6 * math.ceil((16 + 8 * (MessageSizes().cam() + 38) + 6) / 48)
    # A vehicle whose phase falls after the 0.08 s step runs its services at the 0.1 s step: its
    # first CAM belongs to the next period.
    early = np.array([channel._radios[i].phase_s <= 0.08 + 1e-9 for i in ids])
    assert 0 < early.sum() < 40 and channel.link.cam_packets >= early.sum()
    xy = np.array([(v.x_m, v.y_m) for v in vehicles])
    expected = channel_busy_ratio(_hand_load(xy, np.where(early, airtime / 0.1, 0.0), RadioConfig()))
    measured = np.array([channel._radios[i].cbr for i in ids])
    np.testing.assert_allclose(measured, expected, rtol=1e-9)
    assert measured.max() > 0.05  # a load that shows: tens of CAMs of ~0.6 ms in 100 ms


def _dense(t: float) -> list[VehicleState]:
    """300 vehicles 2 m apart at 45 m/s: every CAM check finds them 4.5 m on (a CAM every 100 ms
    each), ~1.7 channels of offered load without congestion control."""
    return _line(300, 2.0, 45.0, t)


def test_reactive_dcc_holds_a_saturated_channel_near_its_limits() -> None:
    ids = tuple(v.vehicle_id for v in _dense(0.0))
    free = ItsG5Channel(ChannelConfig(model="its_g5", dcc="off"), np.random.default_rng(2))
    _run(free, _dense, 6.0, receivers=ids)
    held = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(2))
    _run(held, _dense, 6.0, receivers=ids)
    free_cbr = np.mean(free.link.cbr_samples[len(ids) * 10 :])
    held_cbr = np.mean(held.link.cbr_samples[len(ids) * 10 :])
    assert free_cbr > 0.7  # saturated without DCC
    assert 0.3 <= held_cbr <= 0.65 < free_cbr  # DCC holds it about its active states
    # It throttles: fewer CAMs, longer intervals (mean T_off above the relaxed 100 ms after 1 s).
    assert held.link.cam_packets < 0.6 * free.link.cam_packets
    assert np.mean(held.link.t_off_samples[len(ids) * 10 :]) > 0.125
    assert all(0 <= r.dcc_state <= 4 for r in held._radios.values())


def test_dcc_moves_one_state_per_period() -> None:
    held = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(3))
    ids = tuple(v.vehicle_id for v in _dense(0.0))
    states = []
    for k in range(0, 200):
        t = round(k * STEP_S, 10)
        vehicles = _dense(t)
        snapshot = WorldSnapshot(t, tuple(vehicles), (), tuple(vehicles))
        held.send_step(snapshot, {}, (), list(vehicles))
        states.append(held._radios[ids[120]].dcc_state)
    assert all(abs(b - a) <= 1 for a, b in itertools.pairwise(states))
    assert max(states) >= 1


def _pedestrian(t: float) -> dict[str, list[Detection]]:
    return {"tx": [Detection("tx", "ped", "pedestrian", 10.0, 5.0, 0.0, 1.4, t, 1.0)]}


def test_receptions_follow_the_link_models_pdr_and_latency_its_closed_form() -> None:
    """One sender reporting a pedestrian to AVs at 150 and 250 m, alone on the channel: each CPM
    reaches each AV with the table's PDR at that distance and the sender's load (binomial bound);
    what arrives is late by the MAC's mean access delay plus the frame's airtime."""
    config = ChannelConfig(model="its_g5", messages="cpm")
    channel = ItsG5Channel(config, np.random.default_rng(4))

    def world(t: float) -> list[VehicleState]:
        return [
            VehicleState("tx", 0.0, 0.0, 90.0, 0.0, 0.0, 4.5, 1.8),
            VehicleState("av1", 150.0, 0.0, 270.0, 0.0, 0.0, 4.5, 1.8),
            VehicleState("av2", 250.0, 0.0, 270.0, 0.0, 0.0, 4.5, 1.8),
        ]

    delivered = {"av1": [], "av2": []}
    for k in range(round(200.0 / STEP_S)):
        t = round(k * STEP_S, 10)
        vehicles = world(t)
        snapshot = WorldSnapshot(t, tuple(vehicles), (), tuple(vehicles))
        channel.send_step(snapshot, _pedestrian(t), ("tx",), list(vehicles[1:]))
        for av in delivered:
            delivered[av] += channel.deliver(av, t)
    cpms = channel.link.cpm_packets
    assert cpms == pytest.approx(400, abs=2)  # a pedestrian goes every 500 ms (T_GenCpmMax / 2)
    radio = channel._radios["tx"]
    table = pdr_table(RadioConfig())
    for av, distance in (("av1", 150.0), ("av2", 250.0)):
        pdr = float(table.pdr(distance, radio.load, MessageSizes().cpm(1, False)))
        low, high = stats.binom.interval(0.999, cpms, pdr)
        assert low <= len(delivered[av]) <= high, (av, pdr, len(delivered[av]))
    assert 0 < len(delivered["av2"]) < len(delivered["av1"])
    message = delivered["av1"][0]
    sizes = {MessageSizes().cpm(1, True), MessageSizes().cpm(1, False)}
    expected = []
    for size in sizes:
        airtime = 40e-6 + 8e-6 * math.ceil((16 + 8 * (size + 38) + 6) / 48)
        expected.append(access_delay_s(radio.cbr, airtime, RadioConfig()) + airtime)
    assert (
        min(abs((m.arrival_time_s - m.send_time_s) - e) for m in delivered["av1"] for e in expected) < 1e-12
    )
    assert message.payload.object_id == "ped"
    received = len(delivered["av1"]) + len(delivered["av2"])
    assert channel.stats.sent == 2 * cpms and channel.stats.delivered == received  # as deliver() hands out
    assert channel.stats.lost == 2 * cpms - received


def test_a_second_service_waits_at_the_gate_and_counts_in_latency() -> None:
    """With CAM and CPM generated at one check, the second goes on air T_off after the first."""
    channel = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(5))
    vehicles = [
        VehicleState("tx", 0.0, 0.0, 90.0, 0.0, 0.0, 4.5, 1.8),
        VehicleState("av", 50.0, 0.0, 270.0, 0.0, 0.0, 4.5, 1.8),
    ]
    for k in range(0, 20):
        t = round(k * STEP_S, 10)
        channel.send_step(
            WorldSnapshot(t, tuple(vehicles), (), tuple(vehicles)), _pedestrian(t), ("tx",), vehicles[1:]
        )
    # At 0 s: the CAMs of both and the CPM of tx; the CPM waits for tx's T_off (A.1 relaxed: 100 ms
    # after its CAM of ~0.6 ms, or A.2's 50 ms before any packet set the table).
    latencies = sorted(channel.link.latencies_s)
    assert latencies[-1] == pytest.approx(0.05, abs=2e-3) or latencies[-1] == pytest.approx(0.1, abs=2e-3)
    assert latencies[0] < 2e-3


def test_the_summary_columns() -> None:
    channel = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(6))
    ids = tuple(v.vehicle_id for v in _dense(0.0))
    _run(channel, _dense, 1.0, receivers=ids)
    row = link_values(channel)
    assert list(row) == list(LINK_COLUMNS)
    assert row["cam_packets"] == channel.link.cam_packets > 0 and row["cpm_packets"] == 0
    assert row["cbr_mean"] == pytest.approx(np.mean(channel.link.cbr_samples))
    assert row["pdr_50m"] > row["pdr_100m"] > row["pdr_200m"] > 0
    assert row["latency_p95_ms"] > 0 and row["latency_mean_ms"] > 0


def test_bad_its_g5_keys_name_the_field() -> None:
    from v2v_controller.validation import ConfigError

    with pytest.raises(ConfigError, match=r"v2v\.messages"):
        ChannelConfig(messages="denm")
    with pytest.raises(ConfigError, match=r"v2v\.dcc"):
        ChannelConfig(dcc="limeric")
    with pytest.raises(ConfigError, match=r"v2v\.data_rate_mbps"):
        ChannelConfig(data_rate_mbps=100.0)
    with pytest.raises(ConfigError, match=r"v2v\.cpm_sensor_fov_deg"):
        ChannelConfig(cpm_sensor_fov_deg=0.0)


def _fast_pair(t: float) -> list[VehicleState]:
    """A sender and an AV 60 m apart at 45 m/s: every CAM check finds them 4.5 m on."""
    return [
        VehicleState("tx", 45.0 * t, 0.0, 90.0, 45.0, 0.0, 4.5, 1.8),
        VehicleState("av", 60.0 + 45.0 * t, 3.5, 90.0, 45.0, 0.0, 4.5, 1.8),
    ]


def _seen(t: float) -> dict[str, list[Detection]]:
    # The sensor confirms a pedestrian measured at this step (the tracker's latest report).
    return {"tx": [Detection("tx", "ped", "pedestrian", 45.0 * t + 30.0, 8.0, 0.0, 1.4, t, 1.0)]}


def _drive(channel: ItsG5Channel, seconds: float) -> tuple[list, list[tuple[str, float]]]:
    """Run the pair; what the AV received, and every transmission (service, start) the sender made."""
    starts: list[tuple[str, float]] = []
    transmit = channel._transmit

    def spy(sender_id, radio, packet, start_s, snapshot, receivers):
        if sender_id == "tx":
            starts.append((packet.service, start_s, radio.t_off, packet))
        return transmit(sender_id, radio, packet, start_s, snapshot, receivers)

    channel._transmit = spy  # type: ignore[method-assign]
    received = []
    for k in range(round(seconds / STEP_S)):
        t = round(k * STEP_S, 10)
        vehicles = _fast_pair(t)
        channel.send_step(
            WorldSnapshot(t, tuple(vehicles), (), tuple(vehicles)), _seen(t), ("tx", "av"), vehicles[1:]
        )
        received += channel.deliver("av", t)
    return received, starts


def test_cams_do_not_starve_cpms_at_the_gate() -> None:
    """A fast sender generates a CAM and a CPM every 100 ms against one gate of T_off 100 ms: the
    two services take turns (a newer packet keeps the waiting one's turn), so pedestrians still go
    out every 500 ms (T_GenCpmMax / 2) and reach the AV; and each transmission begins at least the
    T_off in force after the one before."""
    channel = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(12))
    received, starts = _drive(channel, 10.0)
    services = [s for s, *_ in starts]
    assert services.count("cpm") >= 0.3 * len(services) and services.count("cam") >= 0.3 * len(services)
    persons_sent = len({m.send_time_s for m in received})
    assert persons_sent >= 15  # ~20 in 10 s at one every 500 ms, a few lost on the way
    gaps = [(b[1] - a[1], b[2]) for a, b in itertools.pairwise(starts)]
    assert all(gap >= t_off - 1e-9 for gap, t_off in gaps)


def test_a_cpm_replaced_at_the_gate_does_not_use_up_the_sensor_information() -> None:
    """The sensor information container goes out once a second (TS 103 324) even when CPMs are
    replaced at a busy gate: its second counts from the CPM that carried it on air, so the gap
    between two such CPMs' generations is 1 s plus at most one check period and one gate wait."""
    channel = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(12))
    _, starts = _drive(channel, 10.0)
    assert channel.link.dcc_dropped > 0  # the gate did replace packets
    carried = [p.generated_s for service, _, _, p in starts if service == "cpm" and p.sensor_info]
    assert len(carried) >= 8
    gaps = np.diff(carried)
    assert gaps.min() >= 1.0 - 1e-9 and gaps.max() <= 1.0 + 0.1 + 0.1 + 1e-9


def test_packets_waiting_when_a_vehicle_leaves_count_as_dropped() -> None:
    """A vehicle that leaves the network with packets held at its DCC gate: they never go on air,
    and the summary's dcc_dropped counts them at the check that finds it gone."""
    channel = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(12))
    _, starts = _drive(channel, 2.0)  # steps 0 .. 1.98 s; `starts` grows with tx's transmissions
    # tx's services ran by 1.98 s in this period: all it has at the gate then was held back by DCC.
    assert 1.9 + channel._radios["tx"].phase_s <= 1.98
    pending, dropped, sent = len(channel._radios["tx"].gate), channel.link.dcc_dropped, len(starts)
    assert pending > 0  # the fast sender's gate is never empty for long
    av = [v for v in _fast_pair(2.0) if v.vehicle_id == "av"]
    channel.send_step(WorldSnapshot(2.0, tuple(av), (), tuple(av)), {}, ("av",), av)
    assert "tx" not in channel._radios
    # What tx's gate released before the boundary went on air in the period that ended; the rest
    # is dropped.
    released = len(starts) - sent
    assert released < pending
    assert channel.link.dcc_dropped == dropped + pending - released


def test_what_arrives_was_measured_before_it_was_sent() -> None:
    channel = ItsG5Channel(ChannelConfig(model="its_g5"), np.random.default_rng(13))
    received, _ = _drive(channel, 5.0)
    assert received
    for message in received:
        assert message.payload.measurement_time_s <= message.send_time_s + 1e-12
        assert message.send_time_s < message.arrival_time_s
