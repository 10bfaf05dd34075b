"""An animated top-down replay of one saved run, drawn from its per-step series.

Top panel: the road around the crossing at equal scale (lanes, sidewalks, the crossing, the stop line),
the AV and the transmitter as rectangles, the pedestrian as a dot, the AV's line of sight from its
front bumper to the pedestrian (green when the AV's sensor sees at least `sensor.visible_share` of
the pedestrian's outline, red dashed below) and, in a step where V2V messages reach the AV, the
transmitter -> AV link. Bottom panel: TTC and brake pressure over the replayed window with a moving
cursor and the first own-sensor detection / first V2V information marked; beside it, the step's
numbers. Uses matplotlib's object API with the Agg canvas (no pyplot), like `analysis.plots`.

Inputs are the files of an output folder (`runs/<run_id>.parquet`, `manifest.json`, and
`summary.csv` if present); the road is rebuilt from the run's configuration.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.animation import FFMpegWriter, PillowWriter
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, Rectangle
from matplotlib.transforms import ScaledTranslation
from PIL import Image

from analysis.io import MANIFEST_FILE, atomic_write, read_series, read_summary, series_path
from sumo_net import build_network, read_geometry
from sumo_net.geometry import RoadGeometry
from v2v_controller.controller import INFO_NONE, INFO_SENSOR, INFO_V2V
from v2v_controller.strategy import STRATEGIES
from v2v_controller.ttc import NO_TTC_S
from v2v_controller.units import MPH_TO_MPS
from v2v_controller.validation import ConfigError

# Default replay window: from this long before the pedestrian first appears (s).
LEAD_IN_S = 1.5

FIGSIZE_IN = (12.0, 6.6)
# Where the panels sit, in figure fractions (left, bottom, width, height). The road panel's y range
# is chosen so that its scale equals its x scale.
ROAD_AXES_RECT = (0.03, 0.565, 0.94, 0.33)
SERIES_AXES_RECT = (0.06, 0.08, 0.55, 0.39)
INFO_AXES_RECT = (0.685, 0.03, 0.305, 0.45)

# Colours. The line of sight's green and red appear nowhere else in the road panel before a collision
# (tests rely on it).
LOS_CLEAR = "#00b400"
LOS_BLOCKED = "#e00000"
AV_COLOUR = "tab:blue"
TX_COLOUR = "tab:orange"
PED_COLOUR = "#c800c8"
V2V_COLOUR = "#1f5fff"
V2V_IGNORED = "#9a9a9a"
SENSOR_MARK = "teal"
TX_EDGE_COLOUR = "#8a4a00"
ROAD_COLOUR = "#5a5a5a"
CROSSING_COLOUR = "#7a7a7a"
GRASS_COLOUR = "#e9f2e4"
INFO_BOX_COLOUR = "#f7f7f7"
SIDEWALK_COLOUR = "#cfcfcf"
LINE_COLOUR = "white"
CENTRE_COLOUR = "#e6be00"
TTC_COLOUR = "black"
PRESSURE_COLOUR = "tab:purple"

# For the GIF's palette: what moves, and what it moves over.
MOVING_COLOURS = (
    LOS_CLEAR, LOS_BLOCKED, AV_COLOUR, TX_COLOUR, PED_COLOUR, V2V_COLOUR, V2V_IGNORED, SENSOR_MARK,
    TX_EDGE_COLOUR, "black", "white",
)  # fmt: skip
SURFACE_COLOURS = (ROAD_COLOUR, SIDEWALK_COLOUR, GRASS_COLOUR, CROSSING_COLOUR, "white", INFO_BOX_COLOUR)

SUFFIXES = (".gif", ".mp4")

# The V2V link is drawn as an arc this high (m) at most.
LINK_BULGE_M = 4.0
_ARC = np.linspace(0.0, 1.0, 25)

# The columns of the per-step series (scenarios.paper.run.SERIES_COLUMNS) a replay reads.
SERIES_NEEDED = (
    "t_s", "av_x_m", "av_y_m", "av_speed_mps", "ttc_s", "pressure_bar", "applied_pressure_bar",
    "info_source", "info_ped_x_m", "info_ped_y_m", "av_visible_share", "av_sensor_detects",
    "v2v_messages", "tx_x_m", "tx_y_m", "ped_present", "ped_x_m", "ped_y_m", "gap_m", "contact",
)  # fmt: skip

# The numbers beside the chart: labels (drawn once) and values (per frame), monospaced.
INFO_FONT: dict[str, Any] = dict(family="monospace", fontsize=8.5, va="top", ha="left")
INFO_LABELS = ("t", "AV speed", "info", "TTC", "pressure", "AV sees", "gap", "V2V msgs", "")
INFO_INDENT = 11
INFO_WIDTH = 48


@dataclass(frozen=True)
class Replay:
    """What a replay is drawn from: the run's id, configuration, series, summary row and road."""

    run_id: str
    config: Any  # the run's scenarios.config.RunConfig (analysis knows no scenario code)
    series: pd.DataFrame
    summary: dict[str, Any] | None
    geometry: RoadGeometry


ReadConfig = Callable[[dict[str, Any], str], Any]
"""Turns a run's configuration tables (as its manifest holds them) into its validated configuration;
`source` names where they came from. Given by the caller (scenarios.sweeps.replay): analysis reads no
scenario code."""


def load_replay(out_dir: Path, run_id: str, read_config: ReadConfig, cache_dir: Path | None = None) -> Replay:
    """Read one run of an output folder. ConfigError if the folder, the run or its files are missing.

    `summary.csv` is optional (without it the title uses the series' own SUMO contact flag).
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ConfigError("dir", str(out_dir), "is not a folder")
    manifest_path = out_dir / MANIFEST_FILE
    try:
        manifest = json.loads(manifest_path.read_text())
    except FileNotFoundError:
        raise ConfigError("dir", str(out_dir), f"holds no {MANIFEST_FILE}") from None
    except (OSError, ValueError) as error:
        raise ConfigError("dir", str(out_dir), f"unreadable {MANIFEST_FILE}: {error}") from None
    runs = manifest.get("runs") if isinstance(manifest, dict) else None
    if not isinstance(runs, dict):
        raise ConfigError("dir", str(out_dir), f"{MANIFEST_FILE} has no 'runs' table")
    summary = _summary_row(out_dir, run_id)
    if run_id not in runs:
        known = sorted(runs)
        shown = ", ".join(known[:6]) + (f", ... ({len(known)} runs)" if len(known) > 6 else "")
        raise ConfigError("run_id", run_id, f"not in {manifest_path}; known: {shown or 'none'}")
    config = read_config(runs[run_id], f"{MANIFEST_FILE} runs.{run_id}")
    path = series_path(out_dir, run_id)
    if not path.is_file():
        failed = summary.get("error") if summary else None
        reason = f"the run failed: {failed}" if isinstance(failed, str) and failed else "file missing"
        raise ConfigError("run_id", run_id, f"has no series {path} ({reason})")
    series = read_series(out_dir, run_id)
    if series.empty:
        raise ConfigError("run_id", run_id, f"series {path} is empty")
    missing = [name for name in SERIES_NEEDED if name not in series.columns]
    if missing:
        raise ConfigError("run_id", run_id, f"series {path} lacks columns {', '.join(missing)}")
    geometry = read_geometry(build_network(config.road, cache_dir))
    return Replay(run_id=run_id, config=config, series=series, summary=summary, geometry=geometry)


def _summary_row(out_dir: Path, run_id: str) -> dict[str, Any] | None:
    try:
        summary = read_summary(out_dir)
    except (FileNotFoundError, ValueError, KeyError):
        return None
    rows = summary[summary["run_id"] == run_id]
    if rows.empty:
        return None
    return {key: (None if _is_missing(value) else value) for key, value in rows.iloc[0].to_dict().items()}


def _is_missing(value: Any) -> bool:
    try:
        return bool(pd.isna(value))
    except (TypeError, ValueError):
        return False


def frame_rows(
    series: pd.DataFrame, start_s: float | None = None, end_s: float | None = None, frame_step: int = 2
) -> np.ndarray:
    """Row positions of `series` to draw, one per frame.

    Default window: from LEAD_IN_S before the pedestrian first appears (or the series' start) to the
    series' end; a window overlapping the series is clamped to it, one that misses it is a ConfigError
    showing the series' span. Every `frame_step`-th step is drawn.
    """
    if isinstance(frame_step, bool) or not isinstance(frame_step, int) or frame_step < 1:
        raise ConfigError("--frame-step", frame_step, "must be an integer >= 1")
    times = series["t_s"].to_numpy(dtype=float)
    first_t, last_t = float(times[0]), float(times[-1])
    for field, value in (("--start-s", start_s), ("--end-s", end_s)):
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value)
        ):
            raise ConfigError(field, value, "must be a finite number")
    if start_s is None:
        present = np.flatnonzero(series["ped_present"].to_numpy(dtype=bool))
        start = float(times[present[0]]) - LEAD_IN_S if present.size else first_t
    else:
        start = float(start_s)
    end = last_t if end_s is None else float(end_s)
    span = f"the series spans {first_t:g}-{last_t:g} s"
    # A window that misses the series is the user's mistake, not a one-frame replay.
    if start_s is not None and start > last_t:
        raise ConfigError("--start-s", start_s, f"after the series' end ({span})")
    if end_s is not None and end < first_t:
        raise ConfigError("--end-s", end_s, f"before the series' start ({span})")
    start, end = min(max(start, first_t), last_t), min(max(end, first_t), last_t)
    if end < start:
        raise ConfigError(
            "--end-s", end_s, f"must not be before the start ({start:g} s; the series spans "
            f"{first_t:g}-{last_t:g} s)",
        )  # fmt: skip
    tolerance = 1e-9
    rows = np.flatnonzero((times >= start - tolerance) & (times <= end + tolerance))
    return rows[::frame_step]


def _first_time(series: pd.DataFrame, mask: pd.Series) -> float | None:
    index = np.flatnonzero(mask.to_numpy(dtype=bool))
    return float(series["t_s"].iloc[index[0]]) if index.size else None


class _PalettePillowWriter(PillowWriter):
    """matplotlib's PillowWriter, holding each frame as a 256-colour image of one shared palette.

    One byte per pixel instead of three, and, as the still parts of every frame map to the same
    colours, Pillow's GIF encoder stores only what moved. Without a palette it quantizes per frame.
    """

    def __init__(self, *args: Any, palette: Image.Image | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.palette = palette

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        super().grab_frame(**savefig_kwargs)
        frame = self._frames[-1]
        if frame.mode == "RGB":
            self._frames[-1] = (
                frame.quantize(palette=self.palette, dither=Image.Dither.NONE)
                if self.palette is not None
                else frame.quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
            )


def _gif_palette(background: np.ndarray, moving: tuple[str, ...], bases: tuple[str, ...]) -> Image.Image:
    """A 256-colour palette: the moving artists' colours, their half blends (antialiased edges) with
    the surfaces they cross and with black, and the rest quantized from the still background.
    """
    solid = [np.array(to_rgb(colour)) * 255 for colour in moving]
    under = [np.array(to_rgb(colour)) * 255 for colour in (*bases, "black")]
    extra = list(solid) + [(top + base) / 2 for top in solid for base in under]
    colours = list(dict.fromkeys(tuple(int(v + 0.5) for v in colour) for colour in extra))[:192]
    still = Image.fromarray(background[..., :3]).quantize(256 - len(colours), dither=Image.Dither.NONE)
    table = still.getpalette()[: 3 * (256 - len(colours))]
    table += [value for colour in colours for value in colour]
    palette = Image.new("P", (1, 1))
    palette.putpalette(table)
    return palette


class _Background(Artist):
    """A pre-rendered RGBA image covering the whole figure, drawn pixel for pixel (no resampling)."""

    def __init__(self, image: np.ndarray) -> None:
        super().__init__()
        self.image = image
        self.set_zorder(-10)

    def draw(self, renderer: Any) -> None:
        if not self.get_visible():
            return
        gc = renderer.new_gc()
        renderer.draw_image(gc, 0, 0, self.image[::-1])
        gc.restore()


class _Scene:
    """The replay's drawing, in two layers.

    Everything that does not move (road, axes, ticks, curves, legends, title) is drawn once into a
    background image; the frame figure holds that image and, on transparent axes at the same places
    and limits, the moving artists. `update(row)` moves them to one step of the series, so a frame
    costs a few lines and texts instead of the whole figure.
    """

    def __init__(
        self,
        replay: Replay,
        rows: np.ndarray,
        *,
        view_back_m: float,
        view_ahead_m: float,
        fps: int,
        frame_step: int,
        dpi: int,
    ) -> None:
        self.replay = replay
        config, series = replay.config, replay.series
        self.series = series
        self.threshold = config.sensor.visible_share
        self.use_v2v = STRATEGIES[config.run.strategy].use_v2v
        scene = config.scene
        self.av_size = (scene.av_length_m, scene.av_width_m)
        self.tx_size = (scene.transmitter_length_m, scene.transmitter_width_m)
        self.ped_size = (scene.ped_width_m, scene.ped_length_m)  # walking north: width along x
        self.col = {name: series[name].to_numpy() for name in series.columns}
        self.messages_total = np.cumsum(series["v2v_messages"].to_numpy(dtype=int))
        self.contact_t = _first_time(series, series["contact"])
        contact_rows = np.flatnonzero(series["contact"].to_numpy(dtype=bool))
        self.contact_xy = (
            (float(series["ped_x_m"].iloc[contact_rows[0]]), float(series["ped_y_m"].iloc[contact_rows[0]]))
            if contact_rows.size
            else None
        )
        self.sensor_t = _first_time(series, series["av_sensor_detects"])
        self.v2v_t = _first_time(series, series["info_source"] == INFO_V2V)
        self.v2v_arrival_t = _first_time(series, series["v2v_messages"] > 0)
        self.speed_factor = fps * frame_step * config.run.step_length_s

        background = Figure(figsize=FIGSIZE_IN, dpi=dpi, facecolor="white")
        FigureCanvasAgg(background)
        background.suptitle(self._title(), fontsize=12, fontweight="bold", y=0.975)
        road = background.add_axes(ROAD_AXES_RECT)
        self.view, self.road_ylim = self._draw_road(road, replay.geometry, view_back_m, view_ahead_m)
        ts = background.add_axes(SERIES_AXES_RECT)
        self.ts_xlim = self._draw_series(ts, rows)
        self._draw_legend(background.add_axes(INFO_AXES_RECT))
        background.canvas.draw()
        # Where the values start right of the labels (pixels): INFO_INDENT monospaced characters.
        probe = background.text(0, 0, "0" * INFO_INDENT, **INFO_FONT)
        self.info_indent_px = probe.get_window_extent(background.canvas.get_renderer()).width
        probe.remove()
        image = np.asarray(background.canvas.buffer_rgba()).copy()
        self.palette = _gif_palette(image, MOVING_COLOURS, SURFACE_COLOURS)
        background.clear()

        self.figure = Figure(figsize=FIGSIZE_IN, dpi=dpi, facecolor="white")
        FigureCanvasAgg(self.figure)
        self.figure.add_artist(_Background(image))
        self.road = self._overlay(ROAD_AXES_RECT, self.view, self.road_ylim)
        self.ts = self._overlay(SERIES_AXES_RECT, self.ts_xlim, (0.0, 1.0))
        self.info = self._overlay(INFO_AXES_RECT, (0.0, 1.0), (0.0, 1.0))
        self._make_moving_artists()

    def _overlay(self, rect: tuple[float, float, float, float], xlim: Any, ylim: Any) -> Axes:
        axis = self.figure.add_axes(rect)
        axis.set_xlim(*xlim)
        axis.set_ylim(*ylim)
        axis.set_axis_off()
        axis.patch.set_visible(False)
        return axis

    # --- the background -----------------------------------------------------------------------

    def _title(self) -> str:
        config, summary = self.replay.config, self.replay.summary
        if summary is not None and summary.get("collision") is not None:
            collided = bool(summary["collision"])
            when = summary.get("collision_time_s")
        else:
            collided, when = self.contact_t is not None, self.contact_t
        if collided:
            outcome = f"COLLISION at {float(when):.2f} s" if when is not None else "COLLISION"
        else:
            outcome = "no collision"
        return (
            f"{self.replay.run_id}: {config.scene.av_speed_mph:g} mph, strategy {config.run.strategy}"
            f" - {outcome}"
        )

    @staticmethod
    def _draw_road(
        axis: Axes, geometry: RoadGeometry, view_back_m: float, view_ahead_m: float
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        x0 = geometry.crossing_x_m - view_back_m
        x1 = geometry.crossing_x_m + view_ahead_m
        lanes = [*geometry.eastbound_lanes, *geometry.westbound_lanes]
        low = min(lane.centre_y_m - lane.width_m / 2 for lane in lanes)
        high = max(lane.centre_y_m + lane.width_m / 2 for lane in lanes)
        # Equal scale: the y span the panel's shape gives to the x span, at least the road's width.
        width_in = ROAD_AXES_RECT[2] * FIGSIZE_IN[0]
        height_in = ROAD_AXES_RECT[3] * FIGSIZE_IN[1]
        half = max((x1 - x0) * height_in / width_in, high - low + 1.0) / 2
        middle = (low + high) / 2
        ylim = (middle - half, middle + half)
        axis.set_xlim(x0, x1)
        axis.set_ylim(*ylim)
        axis.set_facecolor(GRASS_COLOUR)
        axis.set_xlabel("x (m)", fontsize=8, labelpad=1)
        axis.tick_params(labelsize=7, pad=1)
        axis.set_yticks([])
        left, length = x0 - 50.0, x1 - x0 + 100.0
        for group in (geometry.eastbound_lanes, geometry.westbound_lanes):
            sidewalk, car_lanes = group[0], group[1:]
            axis.add_patch(
                Rectangle(
                    (left, sidewalk.centre_y_m - sidewalk.width_m / 2), length, sidewalk.width_m,
                    facecolor=SIDEWALK_COLOUR, edgecolor="none", zorder=1,
                )
            )  # fmt: skip
            for lane in car_lanes:
                axis.add_patch(
                    Rectangle(
                        (left, lane.centre_y_m - lane.width_m / 2), length, lane.width_m,
                        facecolor=ROAD_COLOUR, edgecolor="none", zorder=1,
                    )
                )  # fmt: skip
            outer = car_lanes[0]
            kerb_y = outer.centre_y_m + math.copysign(outer.width_m / 2, outer.centre_y_m)
            axis.axhline(kerb_y, color=LINE_COLOUR, linewidth=1.0, zorder=2)
            for inner, outer_lane in zip(car_lanes[1:], car_lanes[:-1], strict=True):
                y = (inner.centre_y_m + outer_lane.centre_y_m) / 2
                axis.axhline(y, color=LINE_COLOUR, linewidth=0.8, linestyle=(0, (6, 6)), zorder=2)
        inner_east = geometry.eastbound_lanes[-1]
        centre_y = inner_east.centre_y_m - math.copysign(inner_east.width_m / 2, inner_east.centre_y_m)
        for offset in (-0.12, 0.12):
            axis.axhline(centre_y + offset, color=CENTRE_COLOUR, linewidth=0.8, zorder=2)
        half_width = geometry.crossing_width_m / 2
        axis.add_patch(
            Rectangle(
                (geometry.crossing_x_m - half_width, geometry.crossing_south_y_m), geometry.crossing_width_m,
                geometry.crossing_north_y_m - geometry.crossing_south_y_m,
                facecolor=CROSSING_COLOUR, edgecolor="#eeeeee", linewidth=0.8, linestyle="--", zorder=2,
            )
        )  # fmt: skip
        axis.text(
            geometry.crossing_x_m + half_width + 0.6, geometry.crossing_north_y_m + 0.3,
            "crossing (unmarked)", fontsize=7, color="#333333", va="bottom", zorder=3,
        )  # fmt: skip
        east = geometry.eastbound_lanes[1:]
        east_low = min(lane.centre_y_m - lane.width_m / 2 for lane in east)
        east_high = max(lane.centre_y_m + lane.width_m / 2 for lane in east)
        axis.plot(
            [geometry.stop_line_x_m] * 2, [east_low, east_high], color=LINE_COLOUR, linewidth=1.6, zorder=2
        )
        axis.text(
            geometry.stop_line_x_m - 0.5, east_low - 0.3, "stop line", fontsize=6, color="#333333",
            ha="right", va="top", zorder=3,
        )  # fmt: skip
        axis.text(
            x0 + 0.5, ylim[0] + 0.4, "eastbound -> (y = 0: road centreline)", fontsize=7, color="#333333",
            va="bottom", zorder=3,
        )  # fmt: skip
        return (x0, x1), ylim

    def _draw_series(self, axis: Axes, rows: np.ndarray) -> tuple[float, float]:
        config = self.replay.config
        window = self.series.iloc[rows[0] : rows[-1] + 1]
        t = window["t_s"].to_numpy(dtype=float)
        xlim = (float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + config.run.step_length_s)
        ttc_max = config.braking.ttc_max_s
        ttc = window["ttc_s"].to_numpy(dtype=float)
        shown = np.where(ttc < NO_TTC_S, np.minimum(ttc, ttc_max), np.nan)
        axis.plot(t, shown, color=TTC_COLOUR, linewidth=1.3, label="TTC (s)")
        axis.set_ylim(0.0, ttc_max * 1.05)
        axis.set_xlim(*xlim)
        axis.set_xlabel("time (s)", fontsize=8)
        axis.set_ylabel(f"TTC (s; clipped to {ttc_max:g}; gap = no TTC)", fontsize=8)
        axis.tick_params(labelsize=7)
        axis.grid(alpha=0.3)
        twin = axis.twinx()
        p_max = config.braking.p_max_bar
        twin.plot(
            t, window["pressure_bar"], color=PRESSURE_COLOUR, linewidth=1.2, drawstyle="steps-post",
            label="pressure command (bar)",
        )  # fmt: skip
        twin.plot(
            t, window["applied_pressure_bar"], color=PRESSURE_COLOUR, linewidth=1.0, linestyle=":",
            drawstyle="steps-post", label="applied pressure (bar)",
        )  # fmt: skip
        twin.set_ylim(0.0, p_max * 1.05)
        twin.set_ylabel("brake pressure (bar)", fontsize=8, color=PRESSURE_COLOUR)
        twin.tick_params(labelsize=7, colors=PRESSURE_COLOUR)
        v2v_time = self.v2v_t if self.use_v2v else self.v2v_arrival_t
        marks = [
            (self.sensor_t, SENSOR_MARK, "--", "own sensor detects"),
            (
                v2v_time,
                V2V_COLOUR if self.use_v2v else V2V_IGNORED,
                "-.",
                "first V2V information" if self.use_v2v else "first V2V message (ignored)",
            ),
            (self.contact_t, LOS_BLOCKED, "-", "collision (SUMO)"),
        ]
        for when, colour, style, label in marks:
            if when is None:
                continue
            inside = xlim[0] <= when <= xlim[1]
            if inside:  # on the pressure axes, which are drawn above the TTC's
                twin.axvline(when, color=colour, linestyle=style, linewidth=1.2)
            where = "" if inside else (" (before)" if when < xlim[0] else " (after)")
            axis.plot([], [], color=colour, linestyle=style, label=f"{label}: {when:.2f} s{where}")
        lines, labels = axis.get_legend_handles_labels()
        more_lines, more_labels = twin.get_legend_handles_labels()
        twin.legend(lines + more_lines, labels + more_labels, loc="upper left", fontsize=7, framealpha=0.85)
        return xlim

    def _draw_legend(self, axis: Axes) -> None:
        axis.set_axis_off()
        # The numbers' labels and box; the numbers themselves are drawn per frame at the same place.
        labels = "\n".join(label.ljust(INFO_WIDTH) for label in INFO_LABELS)
        axis.text(
            0.0, 1.0, labels, transform=axis.transAxes, **INFO_FONT,
            bbox=dict(boxstyle="round,pad=0.5", facecolor=INFO_BOX_COLOUR, edgecolor="#999999"),
        )  # fmt: skip
        share = f"{self.threshold:.0%}"
        v2v = V2V_COLOUR if self.use_v2v else V2V_IGNORED
        handles = [
            Line2D([], [], color=AV_COLOUR, marker="s", linestyle="none", markersize=8, label="AV"),
            Line2D([], [], color=TX_COLOUR, marker="s", linestyle="none", markersize=8, label="transmitter"),
            Line2D([], [], color=PED_COLOUR, marker="o", linestyle="none", label="pedestrian"),
            Line2D([], [], color="#555555", linestyle="-", label=f"AV line of sight, sees >= {share}"),
            Line2D([], [], color="#555555", linestyle="--", label=f"AV line of sight, sees < {share}"),
            Line2D(
                [], [], color=v2v, linestyle=(0, (2, 2)), marker=(8, 2, 0),
                label="V2V message reaches the AV" + ("" if self.use_v2v else " (ignored)"),
            ),
            Line2D(
                [], [], marker="o", markerfacecolor="none", markeredgecolor="#555555", linestyle="none",
                markersize=9, label="pedestrian as the AV knows it",
            ),
        ]  # fmt: skip
        axis.legend(handles=handles, loc="lower left", fontsize=7, frameon=False, borderaxespad=0.0)

    # --- the moving layer ---------------------------------------------------------------------

    def _make_moving_artists(self) -> None:
        axis = self.road
        self.tx_box = Rectangle(
            (0, 0), *self.tx_size, facecolor=TX_COLOUR, edgecolor="black", lw=0.6, zorder=5
        )
        self.av_box = Rectangle(
            (0, 0), *self.av_size, facecolor=AV_COLOUR, edgecolor="black", lw=0.6, zorder=6
        )
        axis.add_patch(self.tx_box)
        axis.add_patch(self.av_box)
        label = dict(fontsize=7, fontweight="bold", ha="center", va="center", color="white", zorder=7)
        self.tx_label = axis.text(0, 0, "TX", **label)
        self.av_label = axis.text(0, 0, "AV", **label)
        edge = dict(
            fontsize=8, fontweight="bold", va="center", zorder=8,
            bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.85),
        )  # fmt: skip
        self.av_edge = axis.text(0, 0, "", color=AV_COLOUR, **edge)
        self.tx_edge = axis.text(0, 0, "", color=TX_EDGE_COLOUR, **edge)
        self.ped_body = Ellipse((0, 0), *self.ped_size, facecolor=PED_COLOUR, edgecolor="none", zorder=7)
        axis.add_patch(self.ped_body)
        (self.ped_dot,) = axis.plot(
            [], [], marker="o", markersize=6, color=PED_COLOUR, markeredgecolor="black",
            markeredgewidth=0.6, linestyle="none", zorder=8,
        )  # fmt: skip
        (self.info_dot,) = axis.plot(
            [], [], marker="o", markersize=10, markerfacecolor="none", markeredgewidth=1.2,
            linestyle="none", zorder=8,
        )  # fmt: skip
        (self.los,) = axis.plot([], [], linewidth=1.6, zorder=9, solid_capstyle="round")
        (self.link,) = axis.plot([], [], linewidth=1.8, linestyle=(0, (2, 2)), zorder=9)
        (self.link_mark,) = axis.plot(
            [], [], marker=(8, 2, 0), markersize=11, markeredgewidth=1.4, linestyle="none", zorder=10
        )
        # Where the collision happened: a cross, and a label beside it.
        (self.contact_dot,) = axis.plot(
            [], [], marker="X", markersize=9, color=LOS_BLOCKED, markeredgecolor="white",
            markeredgewidth=0.6, linestyle="none", zorder=11,
        )  # fmt: skip
        self.contact_mark = axis.annotate(
            "collision", (0, 0), xytext=(-7, -7), textcoords="offset points", color=LOS_BLOCKED, fontsize=9,
            fontweight="bold", ha="right", va="top", zorder=11,
        )  # fmt: skip
        self.contact_mark.set_visible(False)
        self.cursor = self.ts.axvline(self.ts_xlim[0], color="black", linewidth=1.0, alpha=0.8)
        shift = ScaledTranslation(self.info_indent_px / self.figure.dpi, 0.0, self.figure.dpi_scale_trans)
        self.info_text = self.info.text(0.0, 1.0, "", transform=self.info.transAxes + shift, **INFO_FONT)

    def update(self, row: int) -> None:
        c = self.col
        t = float(c["t_s"][row])
        av_x, av_y = float(c["av_x_m"][row]), float(c["av_y_m"][row])
        tx_x, tx_y = float(c["tx_x_m"][row]), float(c["tx_y_m"][row])
        self._place(self.av_box, self.av_label, self.av_edge, "AV", av_x, av_y, self.av_size)
        tx_ok = math.isfinite(tx_x) and math.isfinite(tx_y)
        self.tx_box.set_visible(tx_ok)
        self.tx_label.set_visible(tx_ok)
        self.tx_edge.set_visible(tx_ok)
        if tx_ok:
            self._place(self.tx_box, self.tx_label, self.tx_edge, "TX", tx_x, tx_y, self.tx_size)

        ped = bool(c["ped_present"][row])
        share = float(c["av_visible_share"][row])
        clear = share >= self.threshold
        px, py = float(c["ped_x_m"][row]), float(c["ped_y_m"][row])
        for artist in (self.ped_body, self.ped_dot, self.los):
            artist.set_visible(ped)
        if ped:
            self.ped_body.set_center((px, py))
            self.ped_dot.set_data([px], [py])
            self.los.set_data([av_x, px], [av_y, py])
            self.los.set_color(LOS_CLEAR if clear else LOS_BLOCKED)
            self.los.set_linestyle("-" if clear else (0, (4, 2.5)))

        source = str(c["info_source"][row])
        info_x, info_y = float(c["info_ped_x_m"][row]), float(c["info_ped_y_m"][row])
        believed = source != INFO_NONE and math.isfinite(info_x) and math.isfinite(info_y)
        self.info_dot.set_visible(believed)
        if believed:
            self.info_dot.set_data([info_x], [info_y])
            self.info_dot.set_markeredgecolor(V2V_COLOUR if source == INFO_V2V else SENSOR_MARK)

        messages = int(c["v2v_messages"][row])
        flash = messages > 0 and tx_ok
        self.link.set_visible(flash)
        self.link_mark.set_visible(flash)
        if flash:
            colour = V2V_COLOUR if self.use_v2v else V2V_IGNORED
            tx_mid, av_mid = tx_x - self.tx_size[0] / 2, av_x - self.av_size[0] / 2
            # An arc bulging north, so that it does not hide the line of sight below it.
            bulge = min(LINK_BULGE_M, 0.1 * abs(tx_mid - av_mid) + 0.5)
            self.link.set_data(
                tx_mid + (av_mid - tx_mid) * _ARC, tx_y + (av_y - tx_y) * _ARC + bulge * 4 * _ARC * (1 - _ARC)
            )
            self.link.set_color(colour)
            self.link_mark.set_data([tx_mid], [tx_y])
            self.link_mark.set_color(colour)

        # The collision is marked where it happened, from then on.
        contact = self.contact_t is not None and self.contact_xy is not None and t >= self.contact_t - 1e-9
        self.contact_mark.set_visible(contact)
        self.contact_dot.set_visible(contact)
        if contact and self.contact_xy is not None:
            self.contact_mark.xy = self.contact_xy
            self.contact_dot.set_data([self.contact_xy[0]], [self.contact_xy[1]])

        self.cursor.set_xdata([t, t])
        self.info_text.set_text(self._numbers(row, ped, share, clear, messages))

    def _place(
        self, box: Rectangle, label: Any, edge: Any, name: str, x: float, y: float, size: tuple[float, float]
    ) -> None:
        """Put a vehicle's body behind its front bumper (x, y); mark it at the edge when out of view."""
        length, width = size
        box.set_xy((x - length, y - width / 2))
        label.set_position((x - length / 2, y))
        x0, x1 = self.view
        if x < x0:
            edge.set_text(f"< {name} {x0 - x:.0f} m")
            edge.set_position((x0 + 0.5, y))
            edge.set_horizontalalignment("left")
        elif x - length > x1:
            edge.set_text(f"{name} {x - length - x1:.0f} m >")
            edge.set_position((x1 - 0.5, y))
            edge.set_horizontalalignment("right")
        else:
            edge.set_text("")

    def _numbers(self, row: int, ped: bool, share: float, clear: bool, messages: int) -> str:
        c = self.col
        speed = float(c["av_speed_mps"][row])
        ttc = float(c["ttc_s"][row])
        gap = float(c["gap_m"][row])
        source = str(c["info_source"][row])
        sources = {INFO_NONE: "none", INFO_V2V: "V2V", INFO_SENSOR: "own sensor"}
        pressure, applied = float(c["pressure_bar"][row]), float(c["applied_pressure_bar"][row])
        values = [
            f"{float(c['t_s'][row]):.2f} s (replay x{self.speed_factor:.3g})",
            f"{speed:.2f} m/s ({speed / MPH_TO_MPS:.1f} mph)",
            sources.get(source, source),
            f"{ttc:.3f} s" if ttc < NO_TTC_S else "none",
            f"{pressure:.1f} bar (applied {applied:.1f})",
            f"{share:.0%} of ped ({'>=' if clear else '<'} {self.threshold:.0%})" if ped else "no pedestrian",
            f"{gap:.2f} m" if math.isfinite(gap) else "-",
            f"{int(self.messages_total[row])} received" + ("" if self.use_v2v else ", ignored"),
            f"{messages} this step",
        ]
        return "\n".join(values)


def animate_run(
    out_dir: Path,
    run_id: str,
    out_file: Path,
    *,
    read_config: ReadConfig,
    fps: int = 25,
    start_s: float | None = None,
    end_s: float | None = None,
    frame_step: int = 2,
    dpi: int = 100,
    view_back_m: float = 100.0,
    view_ahead_m: float = 25.0,
    cache_dir: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Render a top-down replay of run `run_id` of the output folder `out_dir` into `out_file`.

    `.gif` is written with matplotlib's PillowWriter; `.mp4` with FFMpegWriter if ffmpeg is
    available. The default window starts 1.5 s before the pedestrian appears and ends with the
    series; `frame_step` draws every n-th 0.02 s step (2 at 25 fps is real time). The road panel
    shows x from `view_back_m` before to `view_ahead_m` past the crossing; a vehicle outside it is
    marked at the panel's edge with its distance. The file is written atomically (beside `out_file`,
    then renamed); `progress(frame, total)` is called per frame. Raises ConfigError for a missing
    folder, run or file, an unsupported suffix or an invalid option. Returns `out_file`.
    """
    out_file = Path(out_file)
    suffix = out_file.suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigError("--out", str(out_file), "must end in .gif or .mp4")
    if suffix == ".mp4" and not FFMpegWriter.isAvailable():
        raise ConfigError("--out", str(out_file), "mp4 needs ffmpeg; use .gif")
    for field, value in (("--fps", fps), ("--dpi", dpi)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(field, value, "must be an integer >= 1")
    for field, value in (("view_back_m", view_back_m), ("view_ahead_m", view_ahead_m)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(field, value, "must be a finite number")
    if view_back_m + view_ahead_m <= 0:
        raise ConfigError("view_ahead_m", view_ahead_m, "the view must have a positive width")
    replay = load_replay(out_dir, run_id, read_config, cache_dir)
    rows = frame_rows(replay.series, start_s, end_s, frame_step)
    if rows.size == 0:
        raise ConfigError("--start-s", start_s, "the window holds no step of the series")
    scene = _Scene(
        replay, rows, view_back_m=float(view_back_m), view_ahead_m=float(view_ahead_m), fps=fps,
        frame_step=frame_step, dpi=dpi,
    )  # fmt: skip
    writer: PillowWriter | FFMpegWriter
    if suffix == ".gif":
        writer = _PalettePillowWriter(fps=fps, palette=scene.palette)
    else:  # h264 in yuv420p (matplotlib's default) needs even frame sizes: pad by a pixel if odd
        writer = FFMpegWriter(fps=fps, extra_args=["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])

    def render(tmp: Path) -> None:
        # The writer is driven directly (matplotlib's MovieWriter protocol): FuncAnimation.save would
        # draw every frame twice on an Agg canvas (draw_idle after the update, then the grab).
        with writer.saving(scene.figure, str(tmp), dpi):
            for number, row in enumerate(rows, start=1):
                scene.update(int(row))
                writer.grab_frame()
                if progress is not None:
                    progress(number, len(rows))

    try:
        atomic_write(out_file, render)
    finally:
        scene.figure.clear()
    return out_file
