"""The IEEE 802.11p (ITS-G5) link: packet delivery against distance and the channel busy ratio.

An analytical model of one broadcast link on a straight road where every vehicle broadcasts: the
probability that a packet sent `d` metres away is lost for each of four reasons, applied in order
(P-1, P-3..P-6):

- SEN: it arrives below the receiver's sensing threshold;
- RXB: the receiver is already decoding another packet when it starts;
- PRO: it is detected but its signal-to-noise ratio is too low to decode;
- COL: an overlapping transmission (a same-slot neighbour of the sender or a hidden terminal)
  spoils it,

and the channel busy ratio (CBR) the traffic causes.

Source. M. Sepulcre, M. Gonzalez-Martin, J. Gozalvez, R. Molina-Masegosa, B. Coll-Perales,
"Analytical Models of the Performance of IEEE 802.11p Vehicle to Vehicle Communications", IEEE
Trans. Veh. Technol. 71(1), 2022, doi 10.1109/TVT.2021.3124708 (arXiv 2104.07923). Equation numbers
(P-n) are the paper's. Written from the project's clean-room specification of its mathematics; never
from the authors' (GPL) code. Path loss: WINNER+ B1 line of sight as 3GPP TR 36.885 uses it for
highway V2V. Frame error curve: Goubet et al., IEEE TVT 64(9), 2015, Fig. 14 (L = 1). Parts marked
[ours] are this project's additions, not the paper's (guards, the table, the MAC access delay).

Numerics [ours]: 1 m grids on [-1500, 1500] m for the load and the footprint overlap, a 0.05 dB grid
for the truncated signal and the interference, a Gauss-normal grid (z in [-9, 9], step 0.05) over
the interferer's shadowing. Making these grids five times coarser changes the PDR by < 1e-4.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import ndtr

from v2v_controller.validation import ConfigError, require_finite, require_non_negative, require_positive

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SPEED_OF_LIGHT_MPS = 3.0e8
"""As the model computes its breakpoint distance (its d_BP is 78.53 m at 5.89 GHz)."""

LOAD_DOMAIN_M = 1500
"""The offered load and the footprint overlap sum over [-1500, 1500] m on a 1 m grid (P-34, P-20)."""

LATTICE_REACH_M = 1000.0
"""Interferers of the uniform highway lie within 1000 m of the receiver (K = round(1000 rho))."""

MAX_PAYLOAD_BYTES = 2304
"""The largest 802.11 MSDU (bytes)."""

CBR_FIT = (-0.2481, 0.913, 0.003844)
"""CBR = a2 G0^2 + a1 G0 + a0 from the offered load G0 (P-35): the paper's fit to simulated CBR.
Carrier sensing spaces transmissions out, so the busy share grows slower than the load."""

CBR_FIT_PEAK_LOAD = -CBR_FIT[1] / (2.0 * CBR_FIT[0])
"""The load at which the fit peaks (1.84 channels); [ours] the load is clamped there."""

CBR_CEILING = 0.95
"""[ours] The CBR is clamped to at most 0.95, so the idle-time factor 1 / (1 - CBR psi) stays finite."""

FER_EBN0_DB = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0)
FER_VALUES = (1.0, 1.0, 0.4, 0.015, 0.004, 0.003, 0.002, 0.001)
"""Frame error rate against Eb/N0 (dB): Goubet et al. 2015, Fig. 14, curve L = 1, as the model's
authors read it; linear between points, 1 below 0 dB, an error floor of 0.001 above 35 dB."""

_STEP_DB = 0.05  # the signal and interference grids (dB)
_SIGMA_SPAN = 9.0  # shadowing integrals run over +-9 sigma
_Z_STEP = 0.05


@dataclass(frozen=True)
class RadioConfig:
    """An ITS-G5 radio and its channel: every constant of the link model. Defaults are Sepulcre et
    al.'s (2022) evaluation settings and fixed constants unless said:

    - tx_power_dbm = 23: transmit power (EIRP; no antenna gains elsewhere). ETSI EN 302 571 allows
      up to 33 dBm EIRP.
    - data_rate_mbps = 6: QPSK 1/2 in a 10 MHz channel, ITS-G5's control-channel default.
    - sensing_dbm = -85: the sensing (preamble-detection) threshold; also ETSI's CBR threshold
      (TS 102 687).
    - noise_dbm = -95: noise in 10 MHz (thermal -104 dBm plus a 9 dB noise figure).
    - shadowing_sigma_db = 3: log-normal shadowing, per link and per packet (TR 36.885 highway LOS).
    - carrier_hz = 5.89e9: the carrier in the path loss (ITS-G5 channel 178, the control channel).
    - antenna_height_m = 1.5, environment_height_m = 0.5: TR 36.885's vehicle antenna and the
      effective-height offset, so each effective height is 1 m.
    - bandwidth_hz = 10e6: the channel; it sets Eb/N0 = SINR + 10 log10(W / R).
    - slot_s = 13e-6: the 802.11 slot in a 10 MHz channel.
    - preamble_s = 40e-6: PLCP preamble (32 us) and SIGNAL field (8 us).
    - header_bytes = 30: MAC and upper-layer headers the model adds to every payload.
    - min_distance_m = 3: closer separations are evaluated at 3 m in the path loss.
    """

    tx_power_dbm: float = 23.0
    data_rate_mbps: float = 6.0
    sensing_dbm: float = -85.0
    noise_dbm: float = -95.0
    shadowing_sigma_db: float = 3.0
    carrier_hz: float = 5.89e9
    antenna_height_m: float = 1.5
    environment_height_m: float = 0.5
    bandwidth_hz: float = 10e6
    slot_s: float = 13e-6
    preamble_s: float = 40e-6
    header_bytes: float = 30.0
    min_distance_m: float = 3.0

    def __post_init__(self) -> None:
        for name in ("tx_power_dbm", "sensing_dbm", "noise_dbm"):
            require_finite(f"v2v.{name}", getattr(self, name))
        for name in (
            "data_rate_mbps",
            "shadowing_sigma_db",
            "carrier_hz",
            "bandwidth_hz",
            "slot_s",
            "preamble_s",
            "min_distance_m",
        ):
            require_positive(f"v2v.{name}", getattr(self, name))
        require_non_negative("v2v.header_bytes", self.header_bytes)
        if self.effective_height_m <= 0.0:
            raise ConfigError(
                "v2v.antenna_height_m", self.antenna_height_m, "must be above environment_height_m"
            )
        if self.sensing_dbm <= self.noise_dbm:
            raise ConfigError("v2v.sensing_dbm", self.sensing_dbm, "must be above noise_dbm")

    @property
    def effective_height_m(self) -> float:
        """Each antenna's effective height h' = h - h_env (m)."""
        return self.antenna_height_m - self.environment_height_m

    @property
    def breakpoint_m(self) -> float:
        """The two-slope path loss's breakpoint, d_BP = 4 h't h'r f_c / c (m): 78.53 m by default."""
        h = self.effective_height_m
        return 4.0 * h * h * self.carrier_hz / SPEED_OF_LIGHT_MPS

    @property
    def rate_offset_db(self) -> float:
        """kappa(R) = 10 log10(W / R) (dB): Eb/N0 = SINR + kappa (+2.218 dB at 6 Mb/s)."""
        return 10.0 * math.log10(self.bandwidth_hz / (self.data_rate_mbps * 1e6))


def _lin(db: FloatArray | float) -> FloatArray:
    return np.asarray(np.power(10.0, np.asarray(db, dtype=float) / 10.0), dtype=float)


def _normal_cdf(z: FloatArray) -> FloatArray:
    return np.asarray(ndtr(z), dtype=float)


def path_loss_db(distance_m: ArrayLike, radio: RadioConfig) -> FloatArray:
    """Mean path loss (dB), WINNER+ B1 line of sight with a free-space floor: 22.7 log10 x + 27
    + 20 log10 f below the breakpoint, 40 log10 x + 7.56 - 17.3 log10 h't - 17.3 log10 h'r
    + 2.7 log10 f from it on (f in GHz), never below free space 20 log10 x + 46.4 + 20 log10(f / 5);
    x = max(|d|, min_distance_m). 57.37 dB at 3 m, 89.64 dB at 100 m, 101.68 dB at 200 m."""
    x = np.maximum(np.abs(np.asarray(distance_m, dtype=float)), radio.min_distance_m)
    f_ghz = radio.carrier_hz / 1e9
    h = radio.effective_height_m
    log_x = np.log10(x)
    first = 22.7 * log_x + 27.0 + 20.0 * math.log10(f_ghz)
    second = 40.0 * log_x + 7.56 - 2.0 * 17.3 * math.log10(h) + 2.7 * math.log10(f_ghz)
    winner = np.where(x < radio.breakpoint_m, first, second)
    free_space = 20.0 * log_x + 46.4 + 20.0 * math.log10(f_ghz / 5.0)
    return np.asarray(np.maximum(winner, free_space), dtype=float)


def sensing_probability(distance_m: ArrayLike, radio: RadioConfig) -> FloatArray:
    """q(d) = Phi((P_T - PL(d) - P_cs) / sigma) (P-13): the probability that a packet sent over `d`
    is received at or above the sensing threshold. 0.5004 at 287.7 m with the defaults."""
    margin_db = radio.tx_power_dbm - path_loss_db(distance_m, radio) - radio.sensing_dbm
    return _normal_cdf(margin_db / radio.shadowing_sigma_db)


def airtime_s(payload_bytes: float, radio: RadioConfig) -> float:
    """The model's airtime T = T_plcp + 8 (L + H) / R (s), no rounding to OFDM symbols (as the model
    uses it everywhere): 333.33 us for 190 bytes at 6 Mb/s. For a real frame see frame_airtime_s."""
    require_non_negative("payload_bytes", payload_bytes)
    return radio.preamble_s + 8.0 * (payload_bytes + radio.header_bytes) / (radio.data_rate_mbps * 1e6)


MAC_OVERHEAD_BYTES = 38
"""802.11 QoS data MAC header (26) + LLC/SNAP (8) + FCS (4) around the network-layer packet."""


def frame_airtime_s(packet_bytes: float, data_rate_mbps: float) -> float:
    """A real 802.11p frame's time on air in a 10 MHz channel (s): 40 us preamble and SIGNAL, then
    8 us OFDM symbols of 8 R data bits each (R in Mb/s) carrying the 16 SERVICE bits, the MAC frame
    (`packet_bytes` + MAC_OVERHEAD_BYTES) and 6 tail bits (IEEE 802.11 clause 17)."""
    require_non_negative("packet_bytes", packet_bytes)
    require_positive("data_rate_mbps", data_rate_mbps)
    bits_per_symbol = 8.0 * data_rate_mbps
    symbols = math.ceil((16 + 8 * (packet_bytes + MAC_OVERHEAD_BYTES) + 6) / bits_per_symbol - 1e-9)
    return 40e-6 + 8e-6 * symbols


def frame_error_rate(ebn0_db: ArrayLike) -> FloatArray:
    """FER at Eb/N0 (dB), from FER_VALUES."""
    return np.asarray(
        np.interp(np.asarray(ebn0_db, dtype=float), FER_EBN0_DB, FER_VALUES, left=1.0, right=FER_VALUES[-1]),
        dtype=float,
    )


def channel_busy_ratio(offered_load: ArrayLike) -> FloatArray:
    """The CBR at an offered load G0 (channels), P-35: the fit, with [ours] G0 clamped to the fit's
    peak (1.84), the CBR to [0, 0.95] and never above G0 itself (overlaps only shorten busy time;
    below G0 = 0.042 the fit's intercept would exceed it). Non-decreasing. Raises ConfigError on a
    negative load."""
    load = np.asarray(offered_load, dtype=float)
    if np.any(~(load >= 0.0)):
        bad = load[~(load >= 0.0)].flat[0]
        raise ConfigError("offered_load", float(bad), "must be a non-negative number")
    a2, a1, a0 = CBR_FIT
    u = np.minimum(load, CBR_FIT_PEAK_LOAD)
    fitted = a2 * u * u + a1 * u + a0
    return np.asarray(np.clip(np.minimum(fitted, u), 0.0, CBR_CEILING), dtype=float)


@functools.lru_cache(maxsize=32)
def sensing_reach_m(radio: RadioConfig) -> float:
    """The distance beyond which a packet is sensed with probability below 1e-9 (m): farther
    senders add nothing measurable to a load."""
    reach = radio.min_distance_m
    while float(sensing_probability(reach, radio)) >= 1e-9:
        reach *= 1.05
    return reach


def pairs_within(a_xy: FloatArray, b_xy: FloatArray, reach_m: float) -> tuple[IntArray, IntArray, FloatArray]:
    """Every (i, j) with |a_i - b_j| <= reach_m, and their squared distances: rows of `a` and of `b`,
    ordered by i then by b's x. Only the b within reach_m along x of each a are looked at (one sort
    of b, a window per a), so a long road costs what its neighbourhoods hold, not A x B."""
    if len(a_xy) == 0 or len(b_xy) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0)
    order = np.argsort(b_xy[:, 0], kind="stable")
    xs = b_xy[order, 0]
    low = np.searchsorted(xs, a_xy[:, 0] - reach_m, side="left")
    high = np.searchsorted(xs, a_xy[:, 0] + reach_m, side="right")
    counts = high - low
    rows = np.repeat(np.arange(len(a_xy)), counts)
    starts = np.repeat(low - (np.cumsum(counts) - counts), counts)
    cols = order[starts + np.arange(int(counts.sum()))]
    dx = a_xy[rows, 0] - b_xy[cols, 0]
    dy = a_xy[rows, 1] - b_xy[cols, 1]
    squared = dx * dx + dy * dy
    near = squared <= reach_m * reach_m
    return rows[near].astype(np.int64), cols[near].astype(np.int64), squared[near]


def local_offered_load(
    receivers_xy: FloatArray, senders_xy: FloatArray, busy_s_per_s: FloatArray, radio: RadioConfig
) -> FloatArray:
    """Each receiver's offered load G0 (channels) from the actual senders around it (note section 16,
    the non-uniform form of P-34): the sum over senders of their busy time per second (packets a
    second x airtime) weighted by the probability q of sensing them. A sender at the receiver's own
    place counts with q(0) ~ 1, as the uniform sum counts x = 0: the load of a vehicle includes its
    own transmissions. Senders beyond sensing_reach_m (q < 1e-9) are left out. Shapes: receivers
    (R, 2), senders (S, 2), busy (S,); returns (R,). ValueError on a position that is not finite."""
    if not (np.isfinite(receivers_xy).all() and np.isfinite(senders_xy).all()):
        raise ValueError("local_offered_load: a position is not finite")
    rows, cols, squared = pairs_within(receivers_xy, senders_xy, sensing_reach_m(radio))
    weights = sensing_probability(np.sqrt(squared), radio) * busy_s_per_s[cols]
    return np.bincount(rows, weights=weights, minlength=len(receivers_xy)).astype(float)


class LinkCurve(NamedTuple):
    """PDR and its four losses at each distance (P-1, P-3..P-6), with the offered load (channels)
    and CBR that produced them. `delta_*` are unconditional: pdr + the four deltas = 1."""

    distance_m: FloatArray
    pdr: FloatArray
    delta_sen: FloatArray
    delta_rxb: FloatArray
    delta_pro: FloatArray
    delta_col: FloatArray
    offered_load: float
    cbr: float


class LinkModel:
    """The model for one radio: what depends on the radio alone (sensing over the load domain, the
    footprint overlap, the propagation error, the interference-attributable loss) is computed once
    and cached; what depends on the traffic (density, rate, packet size) is cheap closed forms."""

    def __init__(self, radio: RadioConfig) -> None:
        self.radio = radio
        grid = np.arange(-LOAD_DOMAIN_M, LOAD_DOMAIN_M + 1, dtype=float)
        q = sensing_probability(grid, radio)
        self.sensing_sum_m = float(q.sum())
        """Sum of q over the 1 m grid of [-1500, 1500] m (P-34's integral): 584.15 m at 23 dBm."""
        # psi(Delta) (P-20): the normalised autocorrelation of q, by FFT, for Delta = 0..3000 m.
        n = len(q)
        size = 1 << (2 * n - 1).bit_length()
        spectrum = np.fft.rfft(q, size)
        auto = np.fft.irfft(spectrum * np.conj(spectrum), size)[:n]
        self._psi = np.asarray(np.clip(auto / auto[0], 0.0, 1.0), dtype=float)
        # The interferer's shadowing: a Gauss-normal grid, normalised weights.
        self._z = np.arange(-_SIGMA_SPAN, _SIGMA_SPAN + _Z_STEP / 2, _Z_STEP)
        weights = np.exp(-0.5 * self._z**2)
        self._z_weights = weights / weights.sum()
        # The interference-plus-noise grid y (dBm) on which G_d is tabulated: from the noise up to
        # past the strongest interferer (at the closest distance, +9 sigma).
        top = radio.tx_power_dbm - float(path_loss_db(0.0, radio)) + _SIGMA_SPAN * radio.shadowing_sigma_db
        self._y_count = math.ceil((top + 1.0 - radio.noise_dbm) / _STEP_DB) + 1

    def psi(self, separation_m: ArrayLike) -> FloatArray:
        """psi(Delta) at Delta rounded to the nearest metre (0 beyond 3000 m)."""
        index = np.rint(np.abs(np.asarray(separation_m, dtype=float))).astype(np.int64)
        inside = index < len(self._psi)
        return np.where(inside, self._psi[np.minimum(index, len(self._psi) - 1)], 0.0)

    def offered_load(self, density_veh_per_m: float, rate_hz: float, payload_bytes: float) -> float:
        """G0 = rho f T sum q (P-34): the share of time some sensed transmission is on air if
        transmissions never overlapped (channels). 0.2337 at 120 veh/km, 10 Hz, 190 bytes, 23 dBm."""
        require_non_negative("density_veh_per_m", density_veh_per_m)
        require_non_negative("rate_hz", rate_hz)
        return density_veh_per_m * rate_hz * airtime_s(payload_bytes, self.radio) * self.sensing_sum_m

    def _signal_grid(self, distance_m: float) -> FloatArray | None:
        """The wanted packet's received power given it was sensed: trapezoid weights on the 0.05 dB
        grid from P_cs to mu_d + 9 sigma (normalised), and the first grid value; None if the
        truncated mass is numerically zero."""
        radio = self.radio
        mean_dbm = radio.tx_power_dbm - float(path_loss_db(distance_m, radio))
        top = max(mean_dbm + _SIGMA_SPAN * radio.shadowing_sigma_db, radio.sensing_dbm + 1.0)
        count = math.ceil((top - radio.sensing_dbm) / _STEP_DB) + 1
        s = radio.sensing_dbm + _STEP_DB * np.arange(count)
        weights = np.exp(-0.5 * ((s - mean_dbm) / radio.shadowing_sigma_db) ** 2)
        weights[0] *= 0.5
        weights[-1] *= 0.5
        total = float(weights.sum())
        if not total > 0.0 or not math.isfinite(total):
            return None
        return np.asarray(weights / total, dtype=float)

    @functools.lru_cache(maxsize=4096)  # noqa: B019 - one model per radio, kept for the process
    def _distance_terms(self, distance_m: float) -> tuple[float, FloatArray | None]:
        """eps_P(d) (P-24) and G_d(y) = E[F(S_r - y) | S_r >= P_cs] on the y grid (N_0 + k 0.05 dB):
        the loss against noise, and against noise plus an interference level y."""
        weights = self._signal_grid(distance_m)
        if weights is None:
            return 1.0, None
        radio = self.radio
        kappa = radio.rate_offset_db
        # eps_P: the SNR S - N_0 at each signal grid point.
        s_count = len(weights)
        snr_db = radio.sensing_dbm - radio.noise_dbm + _STEP_DB * np.arange(s_count)
        eps_p = float(weights @ frame_error_rate(snr_db + kappa))
        # G_d(y_j) = sum_i w_i F(s_i - y_j); s_i - y_j = (P_cs - N_0) + (i - j) step: a correlation of
        # the weights with F sampled on every offset m = i - j in [-(n_y - 1), n_s - 1].
        y_count = self._y_count
        offsets = np.arange(-(y_count - 1), s_count)
        fer = frame_error_rate(radio.sensing_dbm - radio.noise_dbm + _STEP_DB * offsets + kappa)
        # g[j] = sum_i w[i] fer[i - j + y_count - 1]
        g = np.correlate(fer, weights, mode="valid")[::-1]
        return eps_p, np.asarray(g[:y_count], dtype=float)

    def interference_levels(self, interferer_m: ArrayLike) -> tuple[IntArray, FloatArray]:
        """Where each interferer's interference-plus-noise J_k (over its shadowing grid) falls on the
        0.05 dB grid of G_d: the lower index and the fraction above it. Depends on the distances
        alone, so one call serves every d."""
        radio = self.radio
        mean_dbm = radio.tx_power_dbm - path_loss_db(interferer_m, radio)
        interference_dbm = mean_dbm[:, None] + radio.shadowing_sigma_db * self._z[None, :]
        j_dbm = 10.0 * np.log10(_lin(interference_dbm) + _lin(radio.noise_dbm))
        position = (j_dbm - radio.noise_dbm) / _STEP_DB
        low = np.clip(np.floor(position).astype(np.int64), 0, self._y_count - 2)
        return low, np.clip(position - low, 0.0, 1.0)

    def interference_loss(
        self, distance_m: float, interferer_m: ArrayLike, levels: tuple[IntArray, FloatArray] | None = None
    ) -> FloatArray:
        """p_int,k(d) (P-30, P-31): the share of packets that survive noise but are lost to one
        interferer at each distance `interferer_m` from the receiver (its own shadowing averaged).
        `levels`: interference_levels(interferer_m), if already known."""
        eps_p, g = self._distance_terms(float(distance_m))
        r = np.asarray(interferer_m, dtype=float)
        if g is None or eps_p >= 1.0:
            return np.zeros(r.shape)
        low, frac = levels if levels is not None else self.interference_levels(r)
        values = g[low] * (1.0 - frac) + g[low + 1] * frac
        pi_k = values @ self._z_weights
        return np.asarray(np.clip((pi_k - eps_p) / (1.0 - eps_p), 0.0, 1.0), dtype=float)

    def errors(
        self,
        distance_m: float,
        interferers_m: FloatArray,
        rate_hz: ArrayLike,
        airtime: ArrayLike,
        cbr: ArrayLike,
        p_int: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """eps_S, eps_B, eps_P, eps_C (P-12, P-14, P-24, P-26) for a receiver at 0, the transmitter at
        +`distance_m` and interferers at positions `interferers_m` on the road axis (m, signed), each
        sending `rate_hz` packets a second of airtime `airtime` (s) on a channel at `cbr`. `rate_hz`,
        `airtime` and `cbr` may be arrays that broadcast together (one traffic each); the results
        have their broadcast shape.
        `p_int`: interference_loss at |interferers_m|, if already known."""
        radio = self.radio
        d = float(distance_m)
        x = np.asarray(interferers_m, dtype=float)
        rate = np.asarray(rate_hz, dtype=float)[..., None]
        busy_share = np.asarray(cbr, dtype=float)[..., None]
        window = np.asarray(airtime, dtype=float)[..., None]
        shape = np.broadcast_shapes(rate.shape[:-1], busy_share.shape[:-1], window.shape[:-1])
        eps_s = np.full(shape, 1.0 - float(sensing_probability(d, radio)))
        eps_p_value, _ = self._distance_terms(d)
        eps_p = np.full(shape, eps_p_value)
        r = np.abs(x)
        delta = np.abs(x - d)
        q_r = sensing_probability(r, radio)
        q_t = sensing_probability(delta, radio)
        idle = 1.0 / (1.0 - busy_share * self.psi(delta))  # A_k: starts concentrate in idle time
        p_slot = radio.slot_s * rate * (q_t * idle)  # (P-22)
        p_hid = window * rate * ((1.0 - q_t) * idle)  # (P-18)
        closer = r < d
        # RXB (P-14, P-16, P-21): locked on a hidden earlier packet, or on a nearer same-slot one.
        kept = 1.0 - (p_hid * q_r + p_slot * np.where(closer, q_r, 0.0))
        eps_b = 1.0 - np.prod(np.maximum(kept, 0.0, out=kept), axis=-1)  # [ours] factors kept >= 0
        if eps_p_value >= 1.0:
            return eps_s, np.broadcast_to(eps_b, shape), eps_p, np.zeros(shape)
        if p_int is None:
            p_int = self.interference_loss(d, r)
        # COL (P-26, P-28, P-32): a hidden start in the airtime after, or before and undetected; a
        # same-slot start farther from the receiver than the transmitter.
        kept = 1.0 - (p_hid * (p_int * (2.0 - q_r)) + p_slot * np.where(closer, 0.0, p_int))
        eps_c = 1.0 - np.prod(np.maximum(kept, 0.0, out=kept), axis=-1)
        return eps_s, np.broadcast_to(eps_b, shape), eps_p, np.broadcast_to(eps_c, shape)


@functools.lru_cache(maxsize=32)
def link_model(radio: RadioConfig) -> LinkModel:
    """The (cached) model of a radio."""
    return LinkModel(radio)


def lattice_m(density_veh_per_m: float) -> FloatArray:
    """The uniform highway's interferers (section 9.1): x_k = k / rho, k = +-1..+-K, K = round(1000
    rho), the receiver at 0 (m, signed)."""
    count = round(LATTICE_REACH_M * density_veh_per_m)
    k = np.arange(1, count + 1, dtype=float)
    return np.concatenate([-k[::-1], k]) / density_veh_per_m if count else np.zeros(0)


def _combine(
    eps_s: FloatArray, eps_b: FloatArray, eps_p: FloatArray, eps_c: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The unconditional losses (P-3..P-6) and the PDR (P-1)."""
    alive_s = 1.0 - eps_s
    alive_b = alive_s * (1.0 - eps_b)
    alive_p = alive_b * (1.0 - eps_p)
    return alive_p * (1.0 - eps_c), eps_s, eps_b * alive_s, eps_p * alive_b, eps_c * alive_p


def require_traffic(
    density: float,
    rate_hz: float,
    payload_bytes: float,
    fields: tuple[str, str, str] = ("density_veh_per_m", "rate_hz", "payload_bytes"),
) -> None:
    """ConfigError naming the input (by `fields`: the caller's names for them) for a density (any
    unit), rate or payload the model cannot take."""
    density_field, rate_field, payload_field = fields
    require_non_negative(density_field, density)
    require_positive(rate_field, rate_hz)
    require_positive(payload_field, payload_bytes)
    if payload_bytes > MAX_PAYLOAD_BYTES:
        raise ConfigError(
            payload_field, payload_bytes, f"must be at most {MAX_PAYLOAD_BYTES} (802.11's MSDU)"
        )


def link_curve(
    distances_m: ArrayLike,
    density_veh_per_m: float,
    rate_hz: float,
    payload_bytes: float,
    radio: RadioConfig | None = None,
) -> LinkCurve:
    """PDR(d) and its four losses on a uniform highway: `density_veh_per_m` vehicles per metre (all
    broadcasting), each `rate_hz` packets per second of `payload_bytes`. The direct model (the
    lattice of section 9.1); ~10 ms a distance. PDR 0.7591 at 200 m for 120 veh/km, 10 Hz, 190
    bytes, 23 dBm, 6 Mb/s."""
    radio = radio or RadioConfig()
    require_traffic(density_veh_per_m, rate_hz, payload_bytes)
    distances = np.asarray(distances_m, dtype=float)
    if distances.ndim != 1 or not np.all(np.isfinite(distances)) or np.any(distances < 0.0):
        raise ConfigError("distances_m", distances.tolist(), "must be finite, non-negative distances")
    model = link_model(radio)
    load = model.offered_load(density_veh_per_m, rate_hz, payload_bytes)
    cbr = float(channel_busy_ratio(load))
    airtime = airtime_s(payload_bytes, radio)
    positions = lattice_m(density_veh_per_m)
    levels = model.interference_levels(np.abs(positions))
    rows = []
    for d in distances:
        p_int = model.interference_loss(float(d), np.abs(positions), levels)
        rows.append(_combine(*model.errors(float(d), positions, rate_hz, airtime, cbr, p_int)))
    columns = np.array(rows, dtype=float).reshape(len(distances), 5).T
    pdr, sen, rxb, pro, col = columns
    return LinkCurve(distances, pdr, sen, rxb, pro, col, offered_load=load, cbr=cbr)


TABLE_PAYLOADS_BYTES = (20.0, 50.0, 100.0, 150.0, 200.0, 300.0, 400.0, 600.0, 800.0, 1200.0, 1700.0, 2304.0)
"""[ours] The packet sizes a PdrTable tabulates (bytes); between them it interpolates linearly."""

TABLE_DENSITY_VEH_PER_M = 0.1
"""[ours] The lattice a PdrTable is computed on (veh/m). Density and rate enter the model almost
only through their product (the offered load): at a given load another density moves the PDR by
at most ~0.005 (measured in tests/test_its_g5.py)."""


class PdrTable:
    """[ours] PDR(d, offered load, packet size) for one radio, tabulated once (~1 s) and read by
    linear interpolation, so a co-simulation draws each packet's reception without integrals.

    Axes: distance 0..`max_distance_m` in `distance_step_m` steps (beyond: PDR 0), the offered load
    G0 sensed at the transmitter 0..`max_load` channels in `load_step` steps (above: held at the top),
    and TABLE_PAYLOADS_BYTES. Each entry is the uniform-highway model on the lattice of
    TABLE_DENSITY_VEH_PER_M with the rate that gives that load (section 14's product rule)."""

    def __init__(
        self,
        radio: RadioConfig,
        *,
        distance_step_m: float = 5.0,
        max_distance_m: float | None = None,
        load_step: float = 0.02,
        max_load: float = 2.0,
        payloads_bytes: tuple[float, ...] = TABLE_PAYLOADS_BYTES,
    ) -> None:
        require_positive("distance_step_m", distance_step_m)
        require_positive("load_step", load_step)
        require_positive("max_load", max_load)
        if list(payloads_bytes) != sorted(set(payloads_bytes)) or len(payloads_bytes) < 2:
            raise ConfigError("payloads_bytes", payloads_bytes, "must be at least two rising sizes")
        self.radio = radio
        model = link_model(radio)
        if max_distance_m is None:
            # Where sensing falls below 1e-5 the PDR (below it) is 0 to the table's precision.
            max_distance_m = distance_step_m
            while float(sensing_probability(max_distance_m, radio)) >= 1e-5:
                max_distance_m += distance_step_m
        self.distance_step_m = distance_step_m
        self.load_step = load_step
        self.distances_m = np.arange(0.0, max_distance_m + distance_step_m / 2, distance_step_m)
        self.loads = np.arange(0.0, max_load + load_step / 2, load_step)
        self.payloads_bytes = np.asarray(payloads_bytes, dtype=float)
        cbr = channel_busy_ratio(self.loads)
        positions = lattice_m(TABLE_DENSITY_VEH_PER_M)
        reach = np.abs(positions)
        levels = model.interference_levels(reach)
        values = np.empty((len(self.payloads_bytes), len(self.loads), len(self.distances_m)))
        airtime = np.array([airtime_s(float(b), radio) for b in self.payloads_bytes])[:, None]
        rate = self.loads[None, :] / (TABLE_DENSITY_VEH_PER_M * airtime * model.sensing_sum_m)
        for j, d in enumerate(self.distances_m):
            p_int = model.interference_loss(float(d), reach, levels)
            values[:, :, j] = _combine(*model.errors(float(d), positions, rate, airtime, cbr, p_int))[0]
        self.pdr_values = values

    def pdr(self, distance_m: ArrayLike, load: ArrayLike, payload_bytes: ArrayLike) -> FloatArray:
        """The PDR at each (distance, load sensed at the transmitter, packet size), broadcast
        together; linear in each axis."""
        d, g, b = np.broadcast_arrays(
            np.asarray(distance_m, dtype=float),
            np.asarray(load, dtype=float),
            np.asarray(payload_bytes, dtype=float),
        )
        dist = np.abs(d) / self.distance_step_m
        inside = dist <= len(self.distances_m) - 1
        dj = np.minimum(np.floor(dist).astype(np.int64), len(self.distances_m) - 2)
        df = np.clip(dist - dj, 0.0, 1.0)
        lg = np.clip(g, 0.0, self.loads[-1]) / self.load_step
        gj = np.minimum(np.floor(lg).astype(np.int64), len(self.loads) - 2)
        gf = np.clip(lg - gj, 0.0, 1.0)
        sizes = self.payloads_bytes
        clipped = np.clip(b, sizes[0], sizes[-1])
        bi = np.clip(np.searchsorted(sizes, clipped, side="right") - 1, 0, len(sizes) - 2)
        bf = (clipped - sizes[bi]) / (sizes[bi + 1] - sizes[bi])
        v = self.pdr_values
        total = np.zeros(d.shape)
        for bo, bw in ((0, 1.0 - bf), (1, bf)):
            for go, gw in ((0, 1.0 - gf), (1, gf)):
                for do, dw in ((0, 1.0 - df), (1, df)):
                    total += bw * gw * dw * v[bi + bo, gj + go, dj + do]
        return np.asarray(np.where(inside, total, 0.0), dtype=float)

    def at(self, distance_m: FloatArray, load: float, payload_bytes: float) -> FloatArray:
        """`pdr` for many distances at one load and size (one packet's receivers): the same values,
        interpolated once over load and size, then along distance."""
        g = min(max(float(load), 0.0), float(self.loads[-1])) / self.load_step
        gj = min(math.floor(g), len(self.loads) - 2)
        gf = min(max(g - gj, 0.0), 1.0)
        sizes = self.payloads_bytes
        b = min(max(float(payload_bytes), float(sizes[0])), float(sizes[-1]))
        bi = min(max(int(np.searchsorted(sizes, b, side="right")) - 1, 0), len(sizes) - 2)
        bf = (b - float(sizes[bi])) / float(sizes[bi + 1] - sizes[bi])
        v = self.pdr_values
        curve = (1.0 - bf) * ((1.0 - gf) * v[bi, gj] + gf * v[bi, gj + 1]) + bf * (
            (1.0 - gf) * v[bi + 1, gj] + gf * v[bi + 1, gj + 1]
        )
        return np.asarray(np.interp(np.abs(distance_m), self.distances_m, curve, right=0.0), dtype=float)


@functools.lru_cache(maxsize=8)
def pdr_table(radio: RadioConfig) -> PdrTable:
    """The (cached, per process) PDR table of a radio."""
    return PdrTable(radio)


class AccessCategory(NamedTuple):
    """An EDCA access category for 802.11 outside a BSS (OCB): AIFSN and CWmin (slots)."""

    aifsn: int
    cw_min: int


ACCESS_CATEGORIES: dict[str, AccessCategory] = {
    # IEEE 802.11's default EDCA set for dot11OCBActivated (as the Linux mac80211 implements it).
    "AC_VO": AccessCategory(2, 3),
    "AC_VI": AccessCategory(3, 7),
    "AC_BE": AccessCategory(6, 15),
    "AC_BK": AccessCategory(9, 15),
}
"""CAMs and CPMs go with DCC profile DP2, i.e. AC_BE (Artery, Vanetza). Broadcasts are never
acknowledged or retried, so the contention window stays at CWmin."""

SIFS_S = 32e-6
"""SIFS in a 10 MHz channel (s)."""


def access_delay_s(cbr: float, airtime: float, radio: RadioConfig, category: str = "AC_BE") -> float:
    """[ours] The mean MAC access delay (s) of a broadcast that finds its queue empty, on a channel
    busy a share `cbr` of the time with busy periods of one `airtime` (s) and exponential idle
    periods of mean m = T (1 - CBR) / CBR: it waits AIFS of idle medium, then counts down
    U{0..CWmin} idle slots, frozen while the medium is busy and re-waiting AIFS after each
    interruption (note section 17's closed form; within 1 % of a Monte-Carlo run of the same channel
    up to CBR 0.6, 5 % at 0.8). AC_BE, 190 bytes at 6 Mb/s: 0.16 / 0.28 / 0.52 / 0.76 / 3.0 ms at
    CBR 0.1 / 0.3 / 0.5 / 0.6 / 0.8; AIFS (110 us) on an idle channel."""
    require_non_negative("cbr", cbr)
    require_positive("airtime", airtime)
    ac = ACCESS_CATEGORIES[category]
    aifs = SIFS_S + ac.aifsn * radio.slot_s
    busy = min(cbr, CBR_CEILING)
    if busy <= 0.0:
        return aifs
    idle_mean = airtime * (1.0 - busy) / busy
    p = math.exp(-aifs / idle_mean)  # an idle period outlasts AIFS
    wait_aifs = (idle_mean + airtime) * (1.0 - p) / p  # from an idle period's start to a full AIFS
    countdown = (ac.cw_min / 2.0) * radio.slot_s * (1.0 + (airtime + wait_aifs) / idle_mean)
    lost_idle = (idle_mean - (idle_mean + aifs) * p) / (1.0 - p) if p < 1.0 else 0.0
    found_busy = airtime / 2.0 + wait_aifs + countdown
    found_idle = p * aifs + (1.0 - p) * (lost_idle + airtime + wait_aifs + countdown)
    return busy * found_busy + (1.0 - busy) * found_idle
