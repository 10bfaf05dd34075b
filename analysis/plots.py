"""Every figure of the project. Uses matplotlib's object API with the Agg canvas (no pyplot, no
global backend switch, no display needed). Each function writes one PNG atomically.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from analysis.io import atomic_write
from v2v_controller.strategy import STRATEGIES, Strategy, ordered
from v2v_controller.ttc import NO_TTC_S


def looks(name: str) -> Strategy:
    """A strategy's registry entry (its label, colour and line style); for a name that is no
    registered strategy, a neutral look labelled with the name."""
    return STRATEGIES.get(name) or Strategy(name, False, "", label=name)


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
    """The paper's Figure 7 (figure7_figure), saved to `path`."""
    return _save(figure7_figure(series_by_strategy, speed_mph), path)


def figure7_figure(series_by_strategy: dict[str, pd.DataFrame], speed_mph: float) -> Figure:
    """The paper's Figure 7: TTC over time for both strategies (top, whole run; where a strategy has
    no valid TTC its line has a gap and a tick under the axis, where the paper plots 10000 s, which
    would flatten the rest), and each strategy's TTC after its first detection (bottom, own scales).
    """
    figure = Figure(figsize=(11, 7.5))
    grid = figure.add_gridspec(2, 2, height_ratios=[1.0, 1.0], hspace=0.35, wspace=0.25)
    top = figure.add_subplot(grid[0, :])
    for strategy in ("v2v", "no_v2v"):
        series = series_by_strategy.get(strategy)
        if series is None:
            continue
        valid = series["ttc_s"] < NO_TTC_S
        top.plot(
            series["t_s"],
            series["ttc_s"].where(valid),
            looks(strategy).line_style,
            color=looks(strategy).colour,
            label=looks(strategy).shown_as,
        )
        none = series.loc[~valid, "t_s"]
        top.plot(
            none, np.zeros(len(none)), "|", color=looks(strategy).colour, markersize=4, alpha=0.4,
            transform=top.get_xaxis_transform(), clip_on=False,
        )  # fmt: skip
    top.set_xlabel("time (s)")
    top.set_ylabel("TTC (s)")
    top.set_ylim(bottom=0.0)
    top.set_title(f"TTC over time at {speed_mph:g} mph (ticks on the axis: no valid TTC)")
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
                zoom["t_s"],
                finite,
                looks(strategy).line_style,
                color=looks(strategy).colour,
                marker=".",
                markersize=3,
            )
            first = zoom.iloc[0]
            axis.annotate(
                f"first: {first['ttc_s']:.3f} s at {first['t_s']:.2f} s",
                (first["t_s"], first["ttc_s"]), textcoords="offset points", xytext=(8, 8), fontsize=8,
            )  # fmt: skip
            contact = series[series["contact"]] if series is not None else pd.DataFrame()
            if not contact.empty:
                axis.axvline(contact["t_s"].iloc[0], color="red", linewidth=1, label="collision")
                axis.legend(loc="best", fontsize=8)
        axis.set_xlabel("time (s)")
        axis.set_ylabel("TTC (s)")
        axis.set_title(f"{looks(strategy).shown_as}: after first detection")
    return figure


def speed_pressure(series_by_strategy: dict[str, pd.DataFrame], speed_mph: float, path: Path) -> Path:
    """AV speed, brake pressure and deceleration over time for both strategies, around the encounter."""
    figure = Figure(figsize=(10, 8))
    axes = figure.subplots(3, 1, sharex=True)
    start = np.inf
    collided = False
    for strategy, series in series_by_strategy.items():
        valid = series[series["ttc_s"] < NO_TTC_S]
        if not valid.empty:
            start = min(start, float(valid["t_s"].iloc[0]) - 3.0)
        axes[0].plot(
            series["t_s"],
            series["av_speed_mps"],
            looks(strategy).line_style,
            color=looks(strategy).colour,
            label=looks(strategy).shown_as,
        )
        axes[1].plot(
            series["t_s"], series["pressure_bar"], looks(strategy).line_style, color=looks(strategy).colour
        )
        axes[2].plot(
            series["t_s"], -series["av_accel_mps2"], looks(strategy).line_style, color=looks(strategy).colour
        )
        contact = series[series["contact"]]
        collided = collided or not contact.empty
        for axis in axes:
            if not contact.empty:
                axis.axvline(
                    contact["t_s"].iloc[0], color=looks(strategy).colour, linewidth=0.8, linestyle=":"
                )
    if np.isfinite(start):
        end = max(float(s["t_s"].iloc[-1]) for s in series_by_strategy.values())
        axes[0].set_xlim(max(0.0, start), end)
    axes[0].set_ylabel("AV speed (m/s)")
    axes[1].set_ylabel("brake pressure (bar)")
    axes[1].axhline(200.0, color="grey", linewidth=0.8, linestyle=":")
    axes[2].set_ylabel("deceleration (m/s²)")
    axes[2].set_xlabel("time (s)")
    axes[0].legend(loc="best")
    # The title promises the collision line only where one is drawn.
    told = " (dotted vertical: collision)" if collided else " (no collision)"
    axes[0].set_title(f"AV speed and braking at {speed_mph:g} mph{told}")
    return _save(figure, path)


def sweep_overview(summary: pd.DataFrame, path: Path) -> Path:
    """Per speed: first TTC, warning time, peak pressure and impact speed, every strategy (in the
    registry's order)."""
    figure = Figure(figsize=(11, 7))
    axes = figure.subplots(2, 2).ravel()
    for strategy in ordered(set(summary["strategy"].dropna())):
        rows = summary[summary["strategy"] == strategy].sort_values("speed_mph")
        if rows.empty:
            continue
        style = dict(
            color=looks(strategy).colour,
            linestyle=looks(strategy).line_style,
            marker="o",
            label=looks(strategy).shown_as,
        )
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


def scene_param_panels(rows: pd.DataFrame, param: str, path: Path, *, x_label: str, title: str) -> Path:
    """One line per speed against a swept scene quantity: V2V's first TTC, its lead over the AV's
    own sensor, the V2V AV's peak pressure, and the no-V2V AV's impact speed (0: no collision).
    `rows`: per speed and value, columns first_ttc_s, lead_s, max_pressure_bar, impact_speed_mps."""
    figure = Figure(figsize=(11, 7))
    axes = figure.subplots(2, 2).ravel()
    speeds = sorted(rows["speed_mph"].unique())
    colours = _palette(speeds)
    panels = (
        ("first_ttc_s", "V2V: first valid TTC (s)"),
        ("lead_s", "V2V lead over the AV's own sensor (s)"),
        ("max_pressure_bar", "V2V: peak brake pressure (bar)"),
        ("impact_speed_mps", "no V2V: impact speed (m/s; 0 = no collision)"),
    )
    for axis, (column, label) in zip(axes, panels, strict=True):
        for speed in speeds:
            part = rows[rows["speed_mph"] == speed].sort_values(param)
            axis.plot(part[param], part[column], "-o", ms=3.5, color=colours[speed], label=f"{speed:g} mph")
        axis.set_ylabel(label)
        axis.set_xlabel(x_label)
        axis.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    figure.suptitle(title)
    return _save(figure, path)


def warning_map(
    points: pd.DataFrame,
    boundary: pd.DataFrame,
    path: Path,
    *,
    title: str,
    marked: pd.DataFrame | None = None,
    paper: pd.DataFrame | None = None,
    marked_label: str = "our default scene",
) -> Path:
    """The no-V2V outcome over speed (x) and the AV's own warning time (y): each run a dot, its
    colour the impact speed (a ring: no collision); `boundary` (speed_mph, warning_s) the line
    below which even full braking cannot stop in time; `marked` runs circled (`marked_label`);
    `paper` (speed_mph, warning_s, collision) the paper's PreScan runs. A run whose AV had its
    first valid TTC only after the strike time, or never, is drawn at 0."""
    figure = Figure(figsize=(9, 6))
    axes = figure.add_subplot()
    # Detected only after the strike time, or never: no own warning, drawn at 0.
    points = points.assign(warning_s=points["warning_s"].fillna(0.0).clip(lower=0.0))
    hit = points[points["collision"].astype(bool)]
    clear = points[~points["collision"].astype(bool)]
    axes.scatter(clear["speed_mph"], clear["warning_s"], s=40, facecolors="none", edgecolors="tab:green",
                 label="no collision")  # fmt: skip
    top = max(1.0, float(points["impact_speed_mps"].max()))
    dots = axes.scatter(hit["speed_mph"], hit["warning_s"], s=40, c=hit["impact_speed_mps"], cmap="Reds",
                        vmin=0.0, vmax=top, label="collision")  # fmt: skip
    figure.colorbar(dots, ax=axes, label="impact speed (m/s)")
    line = boundary.sort_values("speed_mph")
    axes.plot(line["speed_mph"], line["warning_s"], "k--", linewidth=1.0, label="full braking's limit v/2a")
    if marked is not None and len(marked):
        marked = marked.assign(warning_s=marked["warning_s"].fillna(0.0).clip(lower=0.0))
        axes.scatter(marked["speed_mph"], marked["warning_s"], s=160, facecolors="none",
                     edgecolors="tab:blue", linewidths=1.5, label=marked_label)  # fmt: skip
    if paper is not None and len(paper):
        axes.scatter(paper["speed_mph"], paper["warning_s"], marker="x", s=50, color="black",
                     label="the paper's PreScan runs (first TTC)")  # fmt: skip
    axes.set_xlabel("AV speed (mph)")
    axes.set_ylabel("the AV's own warning before the unbraked strike (s)")
    axes.set_title(title)
    axes.grid(alpha=0.3)
    # Below the axes: inside, it would hide the runs at the lowest speed and longest warning.
    axes.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8)
    return _save(figure, path)


# Extension figures (the report of the sensitivity sweeps). Each takes an aggregated table with a
# rate column and its `_low` / `_high` Wilson bounds (analysis.aggregate).


def rate_lines(
    table: pd.DataFrame,
    x: str,
    rate: str,
    series: str,
    path: Path,
    *,
    x_label: str,
    y_label: str,
    title: str,
    markers: dict[float, float] | None = None,
    series_label: str = "{}",
    bands: bool = True,
) -> Path:
    """One line per value of `series` (e.g. speed), `rate` against `x`, with its 95 % band (unless
    `bands` is False, e.g. for a deterministic scene run once per point, where a one-trial interval
    says nothing). `markers` {series value: x}: a marker at each series' tolerance (at rate 0).
    """
    figure = Figure(figsize=(8.5, 5.0))
    axes = figure.add_subplot()
    values = sorted(table[series].unique(), key=lambda v: (isinstance(v, str), v))
    colours = _palette(values)
    for value in values:
        part = table[table[series] == value].sort_values(x)
        colour = colours[value]
        axes.plot(part[x], part[rate], "-o", ms=3.5, color=colour, label=series_label.format(value))
        if bands and f"{rate}_low" in part:
            axes.fill_between(part[x], part[f"{rate}_low"], part[f"{rate}_high"], color=colour, alpha=0.12)
        if markers and value in markers and np.isfinite(markers[value]):
            axes.plot([markers[value]], [0.0], marker="v", ms=9, color=colour, markeredgecolor="black")
    axes.set_xlabel(x_label)
    axes.set_ylabel(y_label)
    axes.set_title(title)
    # A 0-1 scale for large rates; rare ones (a few per cent) get a scale of their own, so a 1 %
    # rate is not drawn against a margin three times its size. The margin below 0 keeps the
    # tolerance markers (at rate 0) visible.
    shown = [column for column in (rate, f"{rate}_high") if column in table]
    highest = float(np.nanmax(table[shown].to_numpy(dtype=float), initial=0.0))
    top = 1.03 if highest > 0.5 else max(1.1 * highest, 0.01)
    axes.set_ylim(-0.03 * min(top, 1.0), top)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8, ncol=2 if len(values) > 6 else 1, loc="best")
    return _save(figure, path)


def _palette(values: list[Any]) -> dict[Any, Any]:
    """A colour per value: strategies keep their colours, numbers run along viridis."""
    if all(v in STRATEGIES for v in values):
        return {v: looks(v).colour for v in values}
    cmap = colormaps["viridis"]
    count = max(1, len(values) - 1)
    return {v: cmap(0.9 * k / count) for k, v in enumerate(values)}


def rate_heatmap(
    table: pd.DataFrame, x: str, y: str, rate: str, path: Path, *, x_label: str, y_label: str, title: str
) -> Path:
    """`rate` over the grid of `x` (columns) and `y` (rows), each cell annotated with its value."""
    grid = table.pivot_table(index=y, columns=x, values=rate, aggfunc="first").sort_index()
    figure = Figure(figsize=(1.0 + 0.75 * max(4, grid.shape[1]), 1.2 + 0.42 * max(4, grid.shape[0])))
    axes = figure.add_subplot()
    values = grid.to_numpy(dtype=float)
    peak = float(np.nanmax(values)) if np.isfinite(values).any() else 1.0
    # Rare events (a few per cent) would vanish on a 0-1 scale: zoom the scale, label in per cent.
    vmax = 1.0 if peak > 0.5 else max(0.05, peak)
    image = axes.imshow(values, cmap="magma_r", vmin=0.0, vmax=vmax, aspect="auto", origin="lower")
    axes.set_xticks(range(grid.shape[1]), [f"{v:g}" for v in grid.columns])
    axes.set_yticks(range(grid.shape[0]), [f"{v:g}" for v in grid.index])
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            value = grid.iat[i, j]
            if np.isfinite(value):
                label = f"{value:.2f}" if vmax == 1.0 else f"{100 * value:.1f} %"
                axes.text(j, i, label, ha="center", va="center", fontsize=7,
                          color="white" if value > 0.55 * vmax else "black")  # fmt: skip
    axes.set_xlabel(x_label)
    axes.set_ylabel(y_label)
    axes.set_title(title)
    figure.colorbar(image, ax=axes, label=rate.replace("_", " "))
    return _save(figure, path)


def strategy_panels(table: pd.DataFrame, path: Path, *, title: str) -> Path:
    """By strategy against speed: pedestrian collision rate, rear-end conflict rate (both pooled,
    95 % intervals), a braking AV's peak deceleration and the smallest follower TTC (means, 95 % t bands).
    """
    panels = (
        ("collision_rate", "AV-pedestrian collisions per encounter"),
        ("rear_end_conflict_rate", "rear-end conflicts per followed braking episode"),
        ("peak_decel_mean_mps2_mean", "a braking AV's peak deceleration (m/s$^2$)"),
        ("follower_min_ttc_s_mean", "follower's smallest TTC (s)"),
    )
    figure = Figure(figsize=(12, 8.5))
    grid = figure.add_gridspec(2, 2, hspace=0.3, wspace=0.22)
    for k, (column, label) in enumerate(panels):
        axes = figure.add_subplot(grid[k // 2, k % 2])
        base = column.removesuffix("_mean")
        for strategy in ordered(set(table["strategy"])):
            part = table[table["strategy"] == strategy].sort_values("speed_mph")
            axes.plot(part["speed_mph"], part[column], looks(strategy).line_style, marker="o", ms=3.5,
                      color=looks(strategy).colour, label=looks(strategy).shown_as)  # fmt: skip
            low, high = f"{base}_low", f"{base}_high"
            if low in part:
                axes.fill_between(
                    part["speed_mph"], part[low], part[high], color=looks(strategy).colour, alpha=0.12
                )
        axes.set_xlabel("speed (mph)")
        axes.set_ylabel(label)
        axes.grid(alpha=0.3)
        if k == 0:
            axes.legend(fontsize=8)
    figure.suptitle(title)
    return _save(figure, path)


def grouped_bars(
    table: pd.DataFrame, group: str, column: str, path: Path, *, x_label: str, y_label: str, title: str
) -> Path:
    """Bars of `column` (with its `_low` / `_high` interval) per value of `group`, one bar per strategy."""
    figure = Figure(figsize=(8.5, 4.8))
    axes = figure.add_subplot()
    groups = sorted(table[group].unique())
    strategies = ordered(set(table["strategy"]))
    width = 0.8 / max(1, len(strategies))
    base = column.removesuffix("_mean")
    for k, strategy in enumerate(strategies):
        part = table[table["strategy"] == strategy].set_index(group).reindex(groups)
        xs = np.arange(len(groups)) + (k - (len(strategies) - 1) / 2) * width
        values = part[column].to_numpy(dtype=float)
        errors = None
        if f"{base}_low" in part:
            errors = np.vstack([values - part[f"{base}_low"], part[f"{base}_high"] - values])
            errors = np.where(np.isfinite(errors), np.maximum(errors, 0.0), 0.0)
        axes.bar(
            xs,
            values,
            width,
            yerr=errors,
            capsize=3,
            color=looks(strategy).colour,
            label=looks(strategy).shown_as,
        )
    axes.set_xticks(range(len(groups)), [f"{g:g}" for g in groups])
    axes.set_xlabel(x_label)
    axes.set_ylabel(y_label)
    axes.set_title(title)
    axes.grid(alpha=0.3, axis="y")
    axes.legend(fontsize=8)
    return _save(figure, path)


LINK_SERIES: tuple[tuple[str, str], ...] = (
    ("PDR", "packet delivery ratio"),
    ("SEN", "SEN: below the sensing threshold"),
    ("RXB", "RXB: receiver busy"),
    ("PRO", "PRO: too weak against noise"),
    ("COL", "COL: collisions, hidden terminals"),
)
"""The link model's curves, in the order the figures show them: the PDR, then its four losses."""


def channel_validation(curves: pd.DataFrame, cbr: pd.DataFrame, path: Path) -> Path:
    """The ITS-G5 link model against published simulations. One panel per series of LINK_SERIES
    (`curves`: label, series, distance_m, simulated, model; simulated as dots, the model as lines,
    one colour per setting), and each setting's mean simulated CBR against the model's (`cbr`:
    simulated, model)."""
    figure = Figure(figsize=(15, 8.5), layout="constrained")
    axes = figure.subplots(2, 3).ravel()
    labels = sorted(curves["label"].unique())
    for ax, (series, title) in zip(axes, LINK_SERIES, strict=False):
        part = curves[curves["series"] == series]
        for index, label in enumerate(labels):
            rows = part[part["label"] == label]
            colour = colormaps["tab10"](index % 10)
            ax.plot(
                rows["distance_m"], rows["simulated"], "o", color=colour, markersize=3.5, label=f"{label}"
            )
            ax.plot(rows["distance_m"], rows["model"], "-", color=colour, linewidth=1.2)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("transmitter-receiver distance (m)")
        ax.set_ylabel("share of packets")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, title="simulated (dots), model (lines)", title_fontsize=7)
    right = axes[5]
    right.plot([0, 1], [0, 1], "k--", linewidth=1.0, label="equal")
    right.plot(cbr["simulated"], cbr["model"], "o", color="tab:blue", label="one setting")
    top = float(max(cbr["simulated"].max(), cbr["model"].max())) * 1.05
    right.set_xlim(0, top)
    right.set_ylim(0, top)
    right.set_xlabel("mean CBR, simulated")
    right.set_ylabel("CBR from the offered load (model)")
    right.set_title(f"CBR over {len(cbr)} published settings", fontsize=10)
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    figure.suptitle("The its_g5 link model against the simulations published with Sepulcre et al. (2022)")
    return _save(figure, path)


def channel_curve(curve: dict[str, Any], path: Path) -> Path:
    """One link curve (the JSON of `v2v-sim channel curve`): the PDR and its four losses against
    distance, with the inputs, CBR and latency in the title."""
    figure = Figure(figsize=(8, 5))
    ax = figure.subplots()
    keys = {"PDR": "pdr", "SEN": "delta_sen", "RXB": "delta_rxb", "PRO": "delta_pro", "COL": "delta_col"}
    for index, (series, title) in enumerate(LINK_SERIES):
        style = "-" if series == "PDR" else "--"
        width = 2.2 if series == "PDR" else 1.2
        ax.plot(
            curve["distance_m"],
            curve[keys[series]],
            style,
            linewidth=width,
            color=colormaps["tab10"](index),
            label=title,
        )
    inputs = curve["inputs"]
    ax.set_title(
        f"{inputs['density_veh_per_km']:g} veh/km, {inputs['rate_hz']:g} Hz, {inputs['payload_bytes']:g} B,"
        f" {inputs['power_dbm']:g} dBm, {inputs['data_rate_mbps']:g} Mb/s:"
        f" CBR {curve['cbr']:.3f}, latency {curve['latency_ms']:.2f} ms",
        fontsize=9,
    )
    ax.set_xlabel("transmitter-receiver distance (m)")
    ax.set_ylabel("share of packets")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(figure, path)


def channel_load(
    table: pd.DataFrame, x: str, series: str | None, path: Path, *, x_label: str, series_label: str
) -> Path:
    """The its_g5 channel's busy ratio against `x` (an aggregated table: cbr_mean_mean with its
    band, cbr_p95_mean), one colour per value of `series` (or one line): mean solid, 95th
    percentile dashed; DCC's active-state thresholds (Table A.1) as faint lines."""
    figure = Figure(figsize=(8.5, 5.0))
    axes = figure.add_subplot()
    values = sorted(table[series].unique()) if series else [None]
    colours = _palette(values)
    for value in values:
        part = (table[table[series] == value] if series else table).sort_values(x)
        colour = colours[value]
        label = f"{series_label} {value:g}" if series else "mean"
        axes.plot(part[x], part["cbr_mean_mean"], "-o", ms=3.5, color=colour, label=label)
        axes.fill_between(part[x], part["cbr_mean_low"], part["cbr_mean_high"], color=colour, alpha=0.12)
        axes.plot(part[x], part["cbr_p95_mean"], "--", color=colour, linewidth=1.0)
    for threshold in (0.30, 0.40, 0.50, 0.60):
        axes.axhline(threshold, color="grey", linewidth=0.6, alpha=0.5)
    axes.set_xlabel(x_label)
    axes.set_ylabel("channel busy ratio (mean solid, 95th percentile dashed)")
    axes.set_title("its_g5: channel load against traffic (grey: reactive DCC's state thresholds)")
    axes.set_ylim(
        0.0, max(0.7, float(np.nanmax(table["cbr_p95_mean"].to_numpy(dtype=float), initial=0.0)) * 1.1)
    )
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    return _save(figure, path)


def pdr_against_distance(curves: pd.DataFrame, path: Path) -> Path:
    """PDR against distance, one line per `label` (columns label, distance_m, pdr)."""
    figure = Figure(figsize=(8.5, 5.0))
    axes = figure.add_subplot()
    labels = list(dict.fromkeys(curves["label"]))
    for index, label in enumerate(labels):
        part = curves[curves["label"] == label]
        axes.plot(
            part["distance_m"],
            part["pdr"],
            "-",
            linewidth=1.2,
            color=colormaps["viridis"](index / max(1, len(labels) - 1)),
            label=label,
        )
    axes.set_xlabel("transmitter-receiver distance (m)")
    axes.set_ylabel("packet delivery ratio (link model)")
    axes.set_title("its_g5: PDR against distance at the loads each cell's packets met")
    axes.set_ylim(0.0, 1.02)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=6, ncol=2)
    return _save(figure, path)
