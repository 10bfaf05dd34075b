"""Every figure of the project. Uses matplotlib's object API with the Agg canvas (no pyplot, no
global backend switch, no display needed). Each function writes one PNG atomically.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from analysis.io import atomic_write
from v2v_controller.ttc import NO_TTC_S

COLOURS = {"v2v": "tab:blue", "no_v2v": "tab:orange", "v2v_full_brake": "tab:green"}
STYLES = {"v2v": "-", "no_v2v": "--", "v2v_full_brake": ":"}
LABELS = {"v2v": "with V2V", "no_v2v": "without V2V", "v2v_full_brake": "with V2V, full braking"}


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    atomic_write(path, lambda tmp: figure.savefig(tmp, format="png", dpi=150, bbox_inches="tight"))
    return path


def _zoom(series: pd.DataFrame) -> pd.DataFrame:
    """Steps from the first valid TTC to the last one."""
    valid = series["ttc_s"] < NO_TTC_S
    if not valid.any():
        return series.iloc[0:0]
    index = np.flatnonzero(valid.to_numpy())
    return series.iloc[index[0] : index[-1] + 1]


def figure7(series_by_strategy: dict[str, pd.DataFrame], speed_mph: float, path: Path) -> Path:
    """The paper's Figure 7: TTC over time for both strategies (top, whole run, 10000 s = no valid
    TTC), and each strategy's TTC after its first detection (bottom, own scales).
    """
    figure = Figure(figsize=(11, 7.5))
    grid = figure.add_gridspec(2, 2, height_ratios=[1.0, 1.0], hspace=0.35, wspace=0.25)
    top = figure.add_subplot(grid[0, :])
    for strategy in ("v2v", "no_v2v"):
        series = series_by_strategy.get(strategy)
        if series is None:
            continue
        top.plot(
            series["t_s"], series["ttc_s"], STYLES[strategy], color=COLOURS[strategy], label=LABELS[strategy]
        )
    top.set_xlabel("time (s)")
    top.set_ylabel("TTC (s)")
    top.set_title(f"TTC over time at {speed_mph:g} mph (10000 s = no valid TTC)")
    top.legend(loc="lower left")
    for column, strategy in enumerate(("v2v", "no_v2v")):
        axis = figure.add_subplot(grid[1, column])
        series = series_by_strategy.get(strategy)
        zoom = _zoom(series) if series is not None else pd.DataFrame()
        if zoom.empty:
            axis.text(0.5, 0.5, "no valid TTC", ha="center", va="center", transform=axis.transAxes)
        else:
            finite = zoom["ttc_s"].where(zoom["ttc_s"] < NO_TTC_S)
            axis.plot(
                zoom["t_s"], finite, STYLES[strategy], color=COLOURS[strategy], marker=".", markersize=3
            )
            first = zoom.iloc[0]
            axis.annotate(
                f"first: {first['ttc_s']:.3f} s at {first['t_s']:.2f} s",
                (first["t_s"], first["ttc_s"]), textcoords="offset points", xytext=(8, 8), fontsize=8,
            )  # fmt: skip
            contact = series[series["sumo_contact"]] if series is not None else pd.DataFrame()
            if not contact.empty:
                axis.axvline(contact["t_s"].iloc[0], color="red", linewidth=1, label="collision")
                axis.legend(loc="best", fontsize=8)
        axis.set_xlabel("time (s)")
        axis.set_ylabel("TTC (s)")
        axis.set_title(f"{LABELS[strategy]}: after first detection")
    return _save(figure, path)


def speed_pressure(series_by_strategy: dict[str, pd.DataFrame], speed_mph: float, path: Path) -> Path:
    """AV speed, brake pressure and deceleration over time for both strategies, around the encounter."""
    figure = Figure(figsize=(10, 8))
    axes = figure.subplots(3, 1, sharex=True)
    start = np.inf
    for strategy, series in series_by_strategy.items():
        valid = series[series["ttc_s"] < NO_TTC_S]
        if not valid.empty:
            start = min(start, float(valid["t_s"].iloc[0]) - 3.0)
        axes[0].plot(
            series["t_s"],
            series["av_speed_mps"],
            STYLES[strategy],
            color=COLOURS[strategy],
            label=LABELS[strategy],
        )
        axes[1].plot(series["t_s"], series["pressure_bar"], STYLES[strategy], color=COLOURS[strategy])
        axes[2].plot(series["t_s"], -series["av_accel_mps2"], STYLES[strategy], color=COLOURS[strategy])
        contact = series[series["sumo_contact"]]
        for axis in axes:
            if not contact.empty:
                axis.axvline(contact["t_s"].iloc[0], color=COLOURS[strategy], linewidth=0.8, linestyle=":")
    if np.isfinite(start):
        end = max(float(s["t_s"].iloc[-1]) for s in series_by_strategy.values())
        axes[0].set_xlim(max(0.0, start), end)
    axes[0].set_ylabel("AV speed (m/s)")
    axes[1].set_ylabel("brake pressure (bar)")
    axes[1].axhline(200.0, color="grey", linewidth=0.8, linestyle=":")
    axes[2].set_ylabel("deceleration (m/s²)")
    axes[2].set_xlabel("time (s)")
    axes[0].legend(loc="best")
    axes[0].set_title(f"AV speed and braking at {speed_mph:g} mph (dotted vertical: collision)")
    return _save(figure, path)


def sweep_overview(summary: pd.DataFrame, path: Path) -> Path:
    """Per speed: first TTC, detection lead of V2V, peak pressure and impact speed, both strategies."""
    figure = Figure(figsize=(11, 7))
    axes = figure.subplots(2, 2).ravel()
    for strategy in ("v2v", "no_v2v"):
        rows = summary[summary["strategy"] == strategy].sort_values("speed_mph")
        if rows.empty:
            continue
        style = dict(color=COLOURS[strategy], linestyle=STYLES[strategy], marker="o", label=LABELS[strategy])
        axes[0].plot(rows["speed_mph"], rows["first_ttc_s"], **style)
        axes[1].plot(rows["speed_mph"], rows["strike_time_s"] - rows["detected_time_s"], **style)
        axes[2].plot(rows["speed_mph"], rows["max_pressure_bar"], **style)
        impact = rows["impact_speed_mps"].where(rows["collision"].astype(bool), 0.0)
        axes[3].plot(rows["speed_mph"], impact, **style)
    axes[0].set_ylabel("first TTC (s)")
    axes[1].set_ylabel("warning time before the unbraked strike (s)")
    axes[2].set_ylabel("peak brake pressure (bar)")
    axes[2].axhline(200.0, color="grey", linewidth=0.8, linestyle=":")
    axes[3].set_ylabel("impact speed (m/s; 0 = no collision)")
    for axis in axes:
        axis.set_xlabel("AV speed (mph)")
        axis.grid(alpha=0.3)
    axes[0].legend(loc="best")
    return _save(figure, path)
