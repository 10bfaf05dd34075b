"""The paper's TTC-proportional braking law (equations 16-18) and a hydraulic brake model.

Eq. 16: tau_max = BFFS / a_b = 10 s. Eq. 17: tau > tau_max -> no brake decision (keep speed).
Eq. 18: tau <= tau_max -> P_B = (tau_max - tau) / tau_max * P_max.
Pressure maps linearly to deceleration: P_max gives the AV's maximum braking deceleration.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Literal

from v2v_controller.validation import (
    ConfigError,
    require_bool,
    require_choice,
    require_non_negative,
    require_positive,
)
from v2v_controller.world import TIME_EPS_S

NoBrakePolicy = Literal["hold", "resume"]
NO_BRAKE_POLICIES: tuple[NoBrakePolicy, ...] = ("hold", "resume")


@dataclass(frozen=True)
class BrakingConfig:
    """Braking law and brake hardware. Defaults and their sources:

    - ttc_max_s = 10 s: the paper's eq. 16 (75 mph BFFS at a comfortable 11.2 ft/s^2).
    - p_max_bar = 200 bar: the paper's full-brake pressure (SAE International, 2015).
    - max_decel_mps2 = 9.0 m/s^2: deceleration at P_max. SUMO's default emergencyDecel for passenger
      cars; full ABS stops of current cars on dry asphalt measure 9-10 m/s^2. The paper gives no value.
    - dead_time_s = 0, rise_time_s = 0: the paper applies eq. 18's pressure in the step it is computed.
      A real hydraulic brake has a dead time of about 0.1-0.2 s and needs about 0.2-0.3 s to build full
      pressure; set these to study that. The same values apply to every strategy.
    - no_brake_policy = "hold": eq. 17, "the subject AV ... will maintain the current speed". "resume"
      accelerates back to the cruise speed at resume_accel_mps2 instead.
    - enabled = true: false keeps computing TTC and pressure but never brakes (the unbraked baseline).
    """

    ttc_max_s: float = 10.0
    p_max_bar: float = 200.0
    max_decel_mps2: float = 9.0
    dead_time_s: float = 0.0
    rise_time_s: float = 0.0
    no_brake_policy: NoBrakePolicy = "hold"
    resume_accel_mps2: float = 1.0
    enabled: bool = True

    def __post_init__(self) -> None:
        require_positive("braking.ttc_max_s", self.ttc_max_s)
        require_positive("braking.p_max_bar", self.p_max_bar)
        require_positive("braking.max_decel_mps2", self.max_decel_mps2)
        require_non_negative("braking.dead_time_s", self.dead_time_s)
        require_non_negative("braking.rise_time_s", self.rise_time_s)
        require_choice("braking.no_brake_policy", self.no_brake_policy, NO_BRAKE_POLICIES)
        require_positive("braking.resume_accel_mps2", self.resume_accel_mps2)
        require_bool("braking.enabled", self.enabled)


def brake_pressure_bar(ttc_s: float, ttc_max_s: float = 10.0, p_max_bar: float = 200.0) -> float | None:
    """Eq. 17-18: the commanded brake pressure (bar) for a TTC (s), or None for "no brake decision".

    A TTC of exactly ttc_max_s is a decision with 0 bar; a TTC of 0 gives P_max.
    """
    if ttc_s > ttc_max_s:
        return None  # eq. 17
    return (ttc_max_s - max(ttc_s, 0.0)) / ttc_max_s * p_max_bar  # eq. 18


def pressure_to_decel_mps2(pressure_bar: float, config: BrakingConfig) -> float:
    """Linear brake: P_max gives max_decel_mps2. Pressure is clipped to [0, P_max]."""
    if pressure_bar < 0.0:
        raise ConfigError("pressure_bar", pressure_bar, "must be >= 0")
    return min(pressure_bar, config.p_max_bar) / config.p_max_bar * config.max_decel_mps2


class BrakeActuator:
    """Pressure in the brake lines: the commanded pressure after a dead time, rising at most at
    P_max / rise_time_s (bar/s); release is immediate. With both times 0 it passes pressure through.
    """

    def __init__(self, config: BrakingConfig) -> None:
        self._config = config
        self._pending: deque[tuple[float, float]] = deque()
        self._pressure_bar = 0.0
        self._last_time_s: float | None = None
        self._delayed_bar = 0.0

    @property
    def pressure_bar(self) -> float:
        """The pressure now acting (bar)."""
        return self._pressure_bar

    @property
    def idle(self) -> bool:
        """No pressure acting, none on its way: `update(t, 0)` would only note the time."""
        return not self._pending and self._pressure_bar == 0.0 and self._delayed_bar == 0.0

    def rest(self, time_s: float) -> None:
        """`update(time_s, 0.0)` for an idle brake, without the work."""
        self._last_time_s = time_s

    def update(self, time_s: float, commanded_bar: float) -> float:
        """Feed the command at `time_s` (s, non-decreasing); return the pressure acting now (bar)."""
        config = self._config
        self._pending.append((time_s + config.dead_time_s, commanded_bar))
        while self._pending and self._pending[0][0] <= time_s + TIME_EPS_S:
            self._delayed_bar = self._pending.popleft()[1]
        target = self._delayed_bar
        if config.rise_time_s > 0.0 and target > self._pressure_bar:
            elapsed_s = 0.0 if self._last_time_s is None else time_s - self._last_time_s
            target = min(target, self._pressure_bar + config.p_max_bar / config.rise_time_s * elapsed_s)
        self._pressure_bar = target
        self._last_time_s = time_s
        return target
