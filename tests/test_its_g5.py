"""The ITS-G5 link model (v2v_controller.its_g5) against closed forms, independent numerics, the
specification's reference values and the simulations published with Sepulcre et al. (2022)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import integrate, stats

from v2v_controller.its_g5 import (
    CBR_FIT_PEAK_LOAD,
    PdrTable,
    RadioConfig,
    access_delay_s,
    airtime_s,
    channel_busy_ratio,
    frame_airtime_s,
    frame_error_rate,
    link_curve,
    link_model,
    local_offered_load,
    path_loss_db,
    sensing_probability,
)
from v2v_controller.validation import ConfigError

RADIO = RadioConfig()
MODEL = link_model(RADIO)
REFERENCE = Path(__file__).parent / "data" / "sepulcre2022_simulations.csv"
SETTING = ["density_veh_per_m", "data_rate_mbps", "rate_hz", "tx_power_dbm", "payload_bytes"]
DISTANCES = [0.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 400.0]


def test_path_loss_check_values() -> None:
    """The specification's values at 5.89 GHz; free space below ~81 m, WINNER's second slope beyond."""
    expected = {0: 57.37, 3: 57.37, 10: 67.82, 50: 81.80, 100: 89.64, 200: 101.68, 300: 108.72, 500: 117.60}
    for d, loss in expected.items():
        assert float(path_loss_db(d, RADIO)) == pytest.approx(loss, abs=0.005)
    assert float(path_loss_db(1000.0, RADIO)) == pytest.approx(129.64, abs=0.005)
    assert RADIO.breakpoint_m == pytest.approx(4 * 5.89e9 / 3e8)  # 78.53 m
    # Free space, 20 log10(4 pi d f / c), at 50 m (the floor rounds its constant: 46.4 for 46.43 dB).
    assert float(path_loss_db(50.0, RADIO)) == pytest.approx(
        20 * math.log10(4 * math.pi * 50 * 5.89e9 / 299_792_458), abs=0.03
    )
    losses = path_loss_db(np.arange(0, 2000, 0.5), RADIO)
    assert np.all(np.diff(losses) >= 0)


def test_sensing_is_even_odds_at_the_median_range_and_a_normal_cdf_elsewhere() -> None:
    median_m = 10 ** ((23 + 85 - 7.56 - 2.7 * math.log10(5.89)) / 40)
    assert median_m == pytest.approx(287.7, abs=0.1)
    assert float(sensing_probability(median_m, RADIO)) == pytest.approx(0.5, abs=1e-9)
    for d, q in {150: 0.99992, 200: 0.98242, 250: 0.79228, 300: 0.40463, 400: 0.02824, 500: 0.00069}.items():
        assert float(sensing_probability(d, RADIO)) == pytest.approx(q, abs=1e-5)
        margin = 23 - float(path_loss_db(d, RADIO)) + 85
        assert float(sensing_probability(d, RADIO)) == pytest.approx(stats.norm.cdf(margin / 3.0), abs=1e-12)


def test_airtimes() -> None:
    assert airtime_s(190, RADIO) == pytest.approx(333.333e-6, abs=1e-9)
    assert airtime_s(500, RADIO) == pytest.approx(746.667e-6, abs=1e-9)
    assert airtime_s(190, RadioConfig(data_rate_mbps=18)) == pytest.approx(137.78e-6, abs=1e-8)
    # A real frame: 300 bytes + 38 of MAC = 2,726 bits with SERVICE and tail, 57 symbols of 48 bits.
    assert frame_airtime_s(300, 6.0) == pytest.approx(40e-6 + 57 * 8e-6)
    assert frame_airtime_s(0, 27.0) == pytest.approx(40e-6 + 2 * 8e-6)  # 326 bits in 216-bit symbols


def test_the_load_integral_and_the_footprint_overlap() -> None:
    """Sum q over [-1500, 1500] m at 1 m per power, and psi against a direct sum at two lags."""
    for power, total in ((15.0, 368.57), (23.0, 584.15), (30.0, 874.02)):
        assert link_model(RadioConfig(tx_power_dbm=power)).sensing_sum_m == pytest.approx(total, abs=0.01)
    for lag, value in (
        (50, 0.9741),
        (100, 0.9075),
        (200, 0.7280),
        (300, 0.5388),
        (400, 0.3492),
        (600, 0.0411),
    ):
        assert float(MODEL.psi(lag)) == pytest.approx(value, abs=5e-5)
    x = np.arange(-1500, 1501, dtype=float)
    q = sensing_probability(x, RADIO)
    for lag in (37, 250):
        direct = float(np.dot(q[: len(q) - lag], q[lag:]) / np.dot(q, q))
        assert float(MODEL.psi(lag)) == pytest.approx(direct, abs=1e-12)


def test_offered_load_and_cbr_examples() -> None:
    cases = [  # (veh/km, Hz, bytes, Mb/s, load, CBR)
        (60, 10, 190, 6, 0.1168, 0.1071),
        (120, 10, 190, 6, 0.2337, 0.2036),
        (60, 25, 500, 6, 0.6542, 0.4950),
        (120, 25, 500, 6, 1.3085, 0.7737),
        (60, 10, 190, 18, 0.0483, 0.0474),
    ]
    for per_km, rate, size, mbps, load, cbr in cases:
        model = link_model(RadioConfig(data_rate_mbps=mbps))
        got = model.offered_load(per_km / 1000, rate, size)
        assert got == pytest.approx(load, abs=1e-4)
        assert float(channel_busy_ratio(got)) == pytest.approx(cbr, abs=1e-4)


def test_the_cbr_rises_with_the_load_and_is_clamped() -> None:
    loads = np.arange(0.0, 4.0, 0.01)
    cbr = channel_busy_ratio(loads)
    assert np.all(np.diff(cbr) >= 0) and np.all(cbr <= np.minimum(loads, 0.95) + 1e-15)
    assert pytest.approx(1.84, abs=0.001) == CBR_FIT_PEAK_LOAD
    assert (
        float(channel_busy_ratio(3.0))
        == float(channel_busy_ratio(CBR_FIT_PEAK_LOAD))
        == pytest.approx(0.844, abs=1e-3)
    )
    with pytest.raises(ConfigError, match="offered_load"):
        channel_busy_ratio(-0.1)


def test_the_propagation_error_against_scipy_quadrature() -> None:
    """eps_P(d) = E[FER(S - N0 + kappa) | S >= P_cs], S ~ N(mu_d, 3 dB): the model's grid against
    scipy's adaptive quadrature of the same integral, and the specification's values."""
    for mbps, values in (
        (6, (0.0010, 0.0019, 0.0164, 0.0969, 0.1682)),
        (18, (0.0010, 0.0029, 0.1553, 0.4712, 0.6103)),
    ):
        radio = RadioConfig(data_rate_mbps=mbps)
        model = link_model(radio)
        for d, expected in zip((0, 100, 200, 300, 500), values, strict=True):
            mu = 23 - float(path_loss_db(d, radio))

            def density(s: float, mu: float = mu) -> float:
                return float(stats.norm.pdf(s, mu, 3.0))

            def weighted(s: float, mu: float = mu, radio: RadioConfig = radio) -> float:
                return float(frame_error_rate(s + 95 + radio.rate_offset_db)) * density(s)

            points = [p - 95 - radio.rate_offset_db for p in (10, 15, 20, 25, 30, 35)]
            top = max(mu, -85.0) + 36.0  # 12 sigma past the mass that counts
            num = integrate.quad(weighted, -85, top, points=[p for p in points if -85 < p < top], limit=200)[
                0
            ]
            den = integrate.quad(density, -85, top)[0]
            got = model._distance_terms(float(d))[0]
            assert got == pytest.approx(num / den, abs=1e-4)  # the 0.05 dB trapezoid
            assert got == pytest.approx(expected, abs=1e-4)
    # Far away the SNR sits at the sensing threshold: eps_P -> FER(10 dB + kappa).
    assert float(frame_error_rate(10 + RADIO.rate_offset_db)) == pytest.approx(0.229, abs=1e-3)


def test_the_specifications_reference_outputs() -> None:
    """23 dBm, 6 Mb/s: the three reference rows of the specification (section 15)."""
    curve = link_curve(DISTANCES, 0.12, 10, 190, RADIO)
    pdr = [0.9736, 0.9641, 0.9397, 0.8740, 0.7591, 0.5293, 0.2412, 0.0146]
    rxb = [0.0252, 0.0326, 0.0489, 0.0686, 0.0862, 0.0837, 0.0495, 0.0044]
    col = [0.0002, 0.0024, 0.0096, 0.0538, 0.1225, 0.1400, 0.0795, 0.0058]
    np.testing.assert_allclose(curve.pdr, pdr, atol=1.5e-4)
    np.testing.assert_allclose(curve.delta_rxb, rxb, atol=1e-4)
    np.testing.assert_allclose(curve.delta_col, col, atol=1e-4)
    assert curve.cbr == pytest.approx(0.2036, abs=1e-4)
    busy = link_curve(DISTANCES, 0.06, 25, 500, RADIO)
    np.testing.assert_allclose(
        busy.pdr, [0.9153, 0.8909, 0.8237, 0.6581, 0.4579, 0.2628, 0.1065, 0.0055], atol=1e-4
    )
    fast = link_curve(DISTANCES, 0.06, 10, 190, RadioConfig(data_rate_mbps=18))
    np.testing.assert_allclose(
        fast.pdr, [0.9941, 0.9904, 0.9806, 0.9402, 0.7698, 0.4654, 0.1902, 0.0105], atol=1e-4
    )


def test_the_losses_add_up_and_an_empty_channel_loses_only_to_noise() -> None:
    curve = link_curve(np.arange(0, 601, 20.0), 0.1, 20, 300, RADIO)
    total = curve.pdr + curve.delta_sen + curve.delta_rxb + curve.delta_pro + curve.delta_col
    np.testing.assert_allclose(total, 1.0, atol=1e-12)
    assert np.all(np.diff(curve.pdr) <= 1e-12)  # farther never delivers more
    # No other sender (density 0): PDR = q(d) (1 - eps_P(d)) exactly, no RXB or COL.
    alone = link_curve(DISTANCES, 0.0, 10, 300, RADIO)
    assert np.all(alone.delta_rxb == 0) and np.all(alone.delta_col == 0)
    expected = [float(sensing_probability(d, RADIO)) * (1 - MODEL._distance_terms(d)[0]) for d in DISTANCES]
    np.testing.assert_allclose(alone.pdr, expected, rtol=1e-12)


def test_a_line_of_senders_by_hand_is_the_uniform_highway() -> None:
    """The same lattice given as explicit positions (section 16's non-uniform form) gives the uniform
    model's errors; the local load of that line is the uniform load."""
    positions = np.concatenate([-np.arange(1, 121)[::-1], np.arange(1, 121)]) / 0.12
    curve = link_curve([150.0], 0.12, 10, 190, RADIO)
    eps = [float(e) for e in MODEL.errors(150.0, positions, 10.0, airtime_s(190, RADIO), curve.cbr)]
    alive = (1 - eps[0]) * (1 - eps[1]) * (1 - eps[2]) * (1 - eps[3])
    assert alive == pytest.approx(float(curve.pdr[0]), abs=1e-12)
    xs = np.arange(-1500, 1500 + 1e-9, 1 / 0.12)
    senders = np.column_stack([xs, np.zeros_like(xs)])
    busy = np.full(len(xs), 10 * airtime_s(190, RADIO))
    load = local_offered_load(np.array([[0.0, 0.0]]), senders, busy, RADIO)[0]
    assert load == pytest.approx(MODEL.offered_load(0.12, 10, 190), rel=2e-3)
    with pytest.raises(ValueError, match="not finite"):
        local_offered_load(np.array([[np.nan, 0.0]]), senders, busy, RADIO)


def _mae_table() -> pd.DataFrame:
    table = pd.read_csv(REFERENCE)
    errors = table[table["figure"] == "ERRORS"].set_index(SETTING)
    rows = []
    for key, part in table[table["figure"] == "PDR"].groupby(SETTING):
        density, mbps, rate, power, size = (float(v) for v in key)
        radio = RadioConfig(tx_power_dbm=power, data_rate_mbps=mbps)
        curve = link_curve(part["x"].to_numpy(), density, rate, size, radio)
        row = {"setting": f"{density * 1000:g}/km {mbps:g}Mb/s {rate:g}Hz {power:g}dBm {size:g}B"}
        row["cbr"] = curve.cbr
        row["PDR"] = float(np.abs(curve.pdr - part["y"].to_numpy()).mean())
        for series, column in (
            ("SEN", "delta_sen"),
            ("RXB", "delta_rxb"),
            ("SNR", "delta_pro"),
            ("COL", "delta_col"),
        ):
            simulated = errors.loc[key]
            simulated = simulated[simulated["series"] == series]
            assert np.array_equal(simulated["x"].to_numpy(), part["x"].to_numpy())
            row[series] = float(np.abs(getattr(curve, column) - simulated["y"].to_numpy()).mean())
        rows.append(row)
    return pd.DataFrame(rows)


def test_every_published_curve_within_0_03_mean_absolute_pdr_error() -> None:
    """All 22 simulated settings (0-500 m in 25 m steps): PDR MAE <= 0.03 per curve, and each error
    type (measured: SEN <= 0.002, RXB <= 0.018, PRO ('SNR') <= 0.0013, COL <= 0.037)."""
    maes = _mae_table()
    print("\nPer-curve mean absolute error against the published simulations:")
    print(maes.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    assert len(maes) == 22
    assert maes["PDR"].max() <= 0.03
    assert maes["SEN"].max() <= 0.0025 and maes["SNR"].max() <= 0.002
    assert maes["RXB"].max() <= 0.02 and maes["COL"].max() <= 0.04


def test_the_cbr_matches_the_published_simulations() -> None:
    """The CBR from the offered load against the mean of each simulated CBR distribution: within
    0.015 in all 16 settings (measured: at most 0.0134)."""
    table = pd.read_csv(REFERENCE)
    cbr = table[(table["figure"] == "CBR") & (table["series"] == "CBR")]
    assert cbr.groupby(SETTING).ngroups == 16
    gaps = []
    for (density, mbps, rate, power, size), rows in cbr.groupby(SETTING):
        simulated = float((rows["x"] * rows["y"]).sum() / rows["y"].sum())
        model = link_model(RadioConfig(tx_power_dbm=float(power), data_rate_mbps=float(mbps)))
        gaps.append(abs(float(channel_busy_ratio(model.offered_load(density, rate, size))) - simulated))
    assert max(gaps) <= 0.015


@pytest.fixture(scope="module")
def table() -> PdrTable:
    return PdrTable(RADIO)


def test_the_table_against_the_direct_model(table: PdrTable) -> None:
    """Interpolation alone (the table's lattice, off-grid distance, load and size): within 0.0015.
    With the density too (the product rule): within 0.002 on the published settings and 0.006 on a
    sparse road (20 veh/km at 50 Hz, the worst case found over the cases below)."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(12):
        size, load = rng.uniform(40, 1500), rng.uniform(0.0, 1.5)
        d = rng.uniform(0, 450, 4)
        rate = load / (0.1 * airtime_s(size, RADIO) * MODEL.sensing_sum_m)
        worst = max(
            worst, float(np.abs(table.pdr(d, load, size) - link_curve(d, 0.1, rate, size, RADIO).pdr).max())
        )
    assert worst <= 0.0015
    d = np.arange(0, 501, 25.0)
    for density, rate, size, bound in (
        (0.12, 10, 190, 0.002),
        (0.06, 25, 500, 0.002),
        (0.12, 25, 500, 0.002),
        (0.02, 50, 300, 0.006),
        (0.2, 5, 300, 0.002),
    ):
        direct = link_curve(d, density, rate, size, RADIO)
        assert np.abs(table.pdr(d, direct.offered_load, size) - direct.pdr).max() <= bound
    assert float(table.pdr(2000.0, 0.1, 300)) == 0.0


def test_the_table_holds_its_edges(table: PdrTable) -> None:
    assert float(table.pdr(100.0, 5.0, 300)) == float(table.pdr(100.0, table.loads[-1], 300))
    assert float(table.pdr(100.0, 0.3, 5000)) == float(table.pdr(100.0, 0.3, 2304))
    grid = table.pdr(table.distances_m[3], table.loads[7], table.payloads_bytes[2])
    assert float(grid) == pytest.approx(table.pdr_values[2, 7, 3], abs=1e-12)


def _simulated_access_delay_s(cbr: float, airtime: float, trials: int, rng: np.random.Generator) -> float:
    """The channel of note section 17 simulated: busy periods of one airtime, exponential idle
    periods of mean T (1 - CBR) / CBR. A packet arrives at a random time: inside a busy period with
    probability CBR (then it draws U{0..15} slots at once), else in an idle period, whose rest is
    exponential again (memoryless). It sends once the medium has been idle for AIFS (at once if it
    found it idle and it stayed so), else counts its slots down in idle time after AIFS, losing the
    fractional slot at each interruption. The mean time from arrival to the start of sending."""
    aifs, slot = 32e-6 + 6 * 13e-6, 13e-6
    idle_mean = airtime * (1 - cbr) / cbr
    times = []
    for _ in range(trials):
        if rng.random() < cbr:
            t, slots = airtime * (1 - rng.random()), int(rng.integers(0, 16))
        else:
            t, slots = 0.0, None
        idle_left = rng.exponential(idle_mean)
        while True:
            if idle_left >= aifs:
                t += aifs
                idle_left -= aifs
                if slots is None:
                    break
                if idle_left >= slots * slot:
                    t += slots * slot
                    break
                slots -= int(idle_left // slot)
                t += idle_left + airtime
            else:
                if slots is None:
                    slots = int(rng.integers(0, 16))
                t += idle_left + airtime
            idle_left = rng.exponential(idle_mean)
        times.append(t)
    return float(np.mean(times))


def test_the_access_delay_against_a_monte_carlo_run_of_its_channel() -> None:
    """The closed form (section 17) against the same channel simulated: within 2.5 % up to CBR 0.6
    and 6 % at 0.8 (it ignores the fractional slot lost at each interruption: an independent
    Monte-Carlo of 200,000 packets found -0.7 % at 0.5, -1.7 % at 0.6, -4.2 % at 0.8); and the
    specification's values (AC_BE, 190 bytes at 6 Mb/s)."""
    airtime = airtime_s(190, RADIO)
    for cbr, ms in ((0.1, 0.16), (0.3, 0.28), (0.5, 0.52), (0.6, 0.76), (0.8, 3.0)):
        assert access_delay_s(cbr, airtime, RADIO) * 1e3 == pytest.approx(ms, abs=0.005 if ms < 1 else 0.01)
    rng = np.random.default_rng(11)
    for cbr, tolerance in ((0.1, 0.025), (0.3, 0.025), (0.6, 0.025), (0.8, 0.06)):
        simulated = _simulated_access_delay_s(cbr, airtime, 40_000, rng)
        assert access_delay_s(cbr, airtime, RADIO) == pytest.approx(simulated, rel=tolerance)
    assert access_delay_s(0.0, airtime, RADIO) == pytest.approx(110e-6)
    delays = [access_delay_s(c, airtime, RADIO) for c in np.arange(0, 0.95, 0.05)]
    assert all(b > a for a, b in itertools.pairwise(delays))


def test_bad_inputs_name_the_field() -> None:
    with pytest.raises(ConfigError, match=r"v2v\.data_rate_mbps"):
        RadioConfig(data_rate_mbps=0.0)
    with pytest.raises(ConfigError, match="antenna_height_m"):
        RadioConfig(antenna_height_m=0.5)
    with pytest.raises(ConfigError, match="density_veh_per_m"):
        link_curve([0.0], -0.1, 10, 300)
    with pytest.raises(ConfigError, match="rate_hz"):
        link_curve([0.0], 0.1, 0, 300)
    with pytest.raises(ConfigError, match="payload_bytes"):
        link_curve([0.0], 0.1, 10, 2305)
    with pytest.raises(ConfigError, match="distances_m"):
        link_curve([-5.0], 0.1, 10, 300)


def test_the_figures_draw(tmp_path: Path) -> None:
    from analysis.plots import channel_curve, channel_validation

    curves = pd.DataFrame(
        [
            {"label": "a", "series": s, "distance_m": d, "simulated": 0.5, "model": 0.4}
            for s in ("PDR", "SEN", "RXB", "PRO", "COL")
            for d in (0.0, 100.0)
        ]
    )
    cbr = pd.DataFrame({"simulated": [0.1, 0.5], "model": [0.11, 0.49]})
    assert channel_validation(curves, cbr, tmp_path / "v.png").stat().st_size > 20_000
    curve = link_curve([0.0, 100.0, 200.0], 0.1, 10, 300)
    data = {
        k: list(map(float, getattr(curve, k)))
        for k in ("distance_m", "pdr", "delta_sen", "delta_rxb", "delta_pro", "delta_col")
    }
    data |= {"cbr": curve.cbr, "latency_ms": 0.5}
    data["inputs"] = {
        "density_veh_per_km": 100,
        "rate_hz": 10,
        "payload_bytes": 300,
        "power_dbm": 23,
        "data_rate_mbps": 6,
    }
    assert channel_curve(data, tmp_path / "c.png").stat().st_size > 10_000


def test_pairs_within_finds_every_pair_a_brute_force_finds() -> None:
    from v2v_controller.its_g5 import pairs_within

    rng = np.random.default_rng(3)
    a = rng.uniform(0, 2000, (150, 2)) * [1, 0.05]
    b = rng.uniform(0, 2000, (400, 2)) * [1, 0.05]
    b[:5] = a[:5]  # coincident points
    rows, cols, squared = pairs_within(a, b, 150.0)
    d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1)
    expected = set(zip(*np.nonzero(d2 <= 150.0**2), strict=True))
    assert set(zip(rows.tolist(), cols.tolist(), strict=True)) == {(int(i), int(j)) for i, j in expected}
    np.testing.assert_allclose(squared, d2[rows, cols])
    assert len(rows) == len(expected)
    empty = pairs_within(a[:0], b, 10.0)
    assert all(len(part) == 0 for part in empty)


def test_one_packets_curve_is_the_tables_pdr(table: PdrTable) -> None:
    rng = np.random.default_rng(9)
    for _ in range(50):
        d = rng.uniform(0, 700, 30)
        load, size = rng.uniform(-0.1, 2.5), rng.uniform(0, 3000)
        np.testing.assert_allclose(table.at(d, load, size), table.pdr(d, load, size), atol=1e-12)
