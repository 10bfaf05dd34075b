"""The event tables read for what the summaries do not say: how the collisions happened (impact
speeds, the AV's own warning) and how often a braking AV braked nearly fully."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from analysis.report import (
    SweepData,
    finished_runs,
)
from scenarios.density.report.pairing import run_tables
from v2v_controller.strategy import uses_v2v
from v2v_controller.units import MPH_TO_MPS

NEAR_FULL_DECEL_MPS2 = 8.5
"""A braking AV whose peak deceleration exceeds this is counted as braking nearly fully."""


FULL_DECEL_MPS2 = 9.0
"""The deceleration at full pressure when the sweep's manifest does not say (braking.max_decel_mps2)."""


def event_tables(sweep: SweepData) -> dict[str, pd.DataFrame] | None:
    """Every finished run's event table (runs/<run_id>.parquet), read once; None if one is missing."""
    return run_tables(sweep, list(finished_runs(sweep.summary)["run_id"]))


def hard_share(sweep: SweepData, events: dict[str, pd.DataFrame] | None, strategies: Sequence[str]) -> str:
    """From the runs' event tables: the share of braking AVs whose peak deceleration exceeds
    NEAR_FULL_DECEL_MPS2 (near full braking), per strategy; '' when the tables are not there.
    """
    if events is None:
        return ""
    ok = finished_runs(sweep.summary)
    shares = []
    for strategy in strategies:
        peaks = []
        for run_id in ok.loc[ok["strategy"] == strategy, "run_id"]:
            table = events[run_id]
            peaks += table.loc[table["kind"] == "av", "peak_decel_mps2"].tolist()
        if not peaks:
            return ""
        near = sum(p > NEAR_FULL_DECEL_MPS2 for p in peaks)
        shares.append(f"{100.0 * near / len(peaks):.0f} % ({near}/{len(peaks)})")
    return (
        f"; braking AVs peaking above {NEAR_FULL_DECEL_MPS2:g} m/s^2 (near full braking), all speeds pooled:"
        f" {' against '.join(shares)}"
    )


def collision_anatomy(sweep: SweepData, events: dict[str, pd.DataFrame] | None, strategy: str) -> str:
    """From the event tables: how the strategy's collisions came about. The warning is the time from
    the first information the strategy can use (its own detection; with V2V, also the first
    message) to the collision; under v / full deceleration (the scene's speed) not even full
    braking from that instant stops the AV in time.
    """
    if events is None:
        return ""
    ok = finished_runs(sweep.summary)
    short, long_speeds, total = 0, [], 0
    for _, run in ok[ok["strategy"] == strategy].iterrows():
        table = events[run["run_id"]]
        hits = table[(table["kind"] == "encounter") & table["collision_s"].notna()]
        for _, hit in hits.iterrows():
            total += 1
            first = hit["own_detection_s"]
            if uses_v2v(strategy) and (math.isnan(first) or hit["v2v_first_s"] < first):
                first = hit["v2v_first_s"]
            warning = hit["collision_s"] - first if math.isfinite(first) else 0.0
            stop_s = float(run["speed_mph"]) * MPH_TO_MPS / sweep.full_decel_mps2
            if warning < stop_s:
                short += 1
            else:
                long_speeds.append(float(hit["impact_speed_mps"]))
    if total == 0:
        return ""
    text = (
        f"{short} of its {total} collisions came with less warning than full braking needs to stop"
        f" (v / {sweep.full_decel_mps2:g} m/s^2)"
    )
    if long_speeds:
        text += (
            f"; the other {len(long_speeds)}, after a longer warning, at impact speeds of"
            f" {min(long_speeds):.1f}-{max(long_speeds):.1f} m/s (median {float(np.median(long_speeds)):.1f})"
        )
    return text
