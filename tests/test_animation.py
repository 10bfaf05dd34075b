"""The animated replay: real runs through SUMO (no mock), rendered to GIFs and inspected with PIL."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib.animation import FFMpegWriter
from PIL import Image

from analysis.animation import LEAD_IN_S, ROAD_AXES_RECT, frame_rows
from analysis.io import MANIFEST_FILE, read_series, series_path, write_manifest, write_summary
from scenarios.config import RunConfig, apply_overrides
from scenarios.sweeps.engine import execute_run
from scenarios.sweeps.replay import animate_run, load_replay
from v2v_controller.validation import ConfigError

pytestmark = pytest.mark.sumo  # runs real SUMO


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory, _private_cache: Path) -> tuple[Path, dict[str, str]]:
    """An output folder holding the 45 mph runs of both strategies, written as `v2v-sim run` does."""
    out = tmp_path_factory.mktemp("anim-results")
    rows, runs, ids = [], {}, {}
    for strategy in ("no_v2v", "v2v"):
        config = apply_overrides(
            RunConfig(), {"scene": {"av_speed_mph": 45.0}, "run": {"strategy": strategy}}
        )
        row = execute_run(config, out)
        assert not row.get("error"), row["error"]
        rows.append(row)
        runs[row["run_id"]] = config.to_dict()
        ids[strategy] = row["run_id"]
    write_summary(out, rows)
    write_manifest(out, {"command": "run", "seed": 0, "runs": runs})
    return out, ids


def _road_pixels(frame: Image.Image) -> np.ndarray:
    """The road panel of a frame as an (h, w, 3) int array, the axes' frame line cut off."""
    rgb = np.asarray(frame.convert("RGB"), dtype=int)
    height, width = rgb.shape[:2]
    left, bottom, w, h = ROAD_AXES_RECT
    x0, x1 = int(left * width) + 3, int((left + w) * width) - 3
    y0, y1 = int((1 - bottom - h) * height) + 3, int((1 - bottom) * height) - 3
    return rgb[y0:y1, x0:x1]


def _count(pixels: np.ndarray, colour: str) -> int:
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    masks = {
        "red": (r > 170) & (g < 90) & (b < 90),
        "green": (g > 140) & (r < 90) & (b < 90),
        "v2v_blue": (b > 220) & (r < 90) & (g > 60) & (g < 140),
    }
    return int(masks[colour].sum())


def _frames(path: Path) -> list[Image.Image]:
    with Image.open(path) as gif:
        frames = []
        for index in range(gif.n_frames):
            gif.seek(index)
            frames.append(gif.convert("RGB"))
        return frames


@pytest.fixture(scope="module")
def detection_gif(results, tmp_path_factory) -> tuple[Path, np.ndarray, object]:
    """A short no-V2V replay around the AV's own first detection: blocked, then clear line of sight."""
    out, ids = results
    series = read_series(out, ids["no_v2v"])
    detected = float(series.loc[series["av_sensor_detects"], "t_s"].iloc[0])
    start, end, step = detected - 0.6, detected + 0.4, 5
    target = tmp_path_factory.mktemp("anim-gif") / "replay.gif"
    assert animate_run(out, ids["no_v2v"], target, start_s=start, end_s=end, frame_step=step) == target
    return target, frame_rows(series, start, end, step), series


def test_gif_replay_has_one_frame_per_drawn_step_and_no_leftovers(detection_gif) -> None:
    target, rows, _ = detection_gif
    assert target.is_file()
    with Image.open(target) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames > 1
        assert gif.n_frames == len(rows)  # every frame differs (its clock at least)
        assert gif.size == (1200, 660)
    assert [p.name for p in target.parent.iterdir()] == [target.name]  # no temporary file left


def test_line_of_sight_is_red_when_blocked_and_green_when_clear(detection_gif, results) -> None:
    target, rows, series = detection_gif
    out, ids = results
    visible_share = load_replay(out, ids["no_v2v"]).config.sensor.visible_share
    share = series["av_visible_share"].to_numpy()[rows]
    assert share[0] < visible_share <= share[-1], "the window must go from blocked to clear"
    assert bool(series["ped_present"].to_numpy()[rows].all())
    frames = _frames(target)
    blocked, clear = _road_pixels(frames[0]), _road_pixels(frames[-1])
    assert _count(blocked, "red") > 30
    assert _count(blocked, "green") == 0
    assert _count(clear, "green") > 30
    assert _count(clear, "red") == 0


def test_v2v_messages_are_drawn_in_a_v2v_run(results, tmp_path) -> None:
    out, ids = results
    series = read_series(out, ids["v2v"])
    first = float(series.loc[series["v2v_messages"] > 0, "t_s"].iloc[0])
    target = tmp_path / "v2v.gif"
    back, ahead = 100.0, 25.0
    animate_run(
        out, ids["v2v"], target, start_s=first - 0.1, end_s=first + 0.1, frame_step=5,
        view_back_m=back, view_ahead_m=ahead,
    )  # fmt: skip
    frames = _frames(target)
    assert len(frames) == 3
    # Before the first message no V2V colour anywhere; from it on, the transmitter -> AV link in the
    # road's first 60 m (away from the pedestrian, where the AV's V2V knowledge is ringed).
    assert _count(_road_pixels(frames[0]), "v2v_blue") == 0
    last = _road_pixels(frames[-1])
    link_part = last[:, : int(last.shape[1] * 60.0 / (back + ahead))]
    assert _count(link_part, "v2v_blue") > 20


def test_default_window_starts_before_the_pedestrian_and_ends_with_the_series(results) -> None:
    out, ids = results
    series = read_series(out, ids["no_v2v"])
    times = series["t_s"].to_numpy()
    appears = float(series.loc[series["ped_present"], "t_s"].iloc[0])
    rows = frame_rows(series, frame_step=1)
    assert times[rows[0]] == pytest.approx(appears - LEAD_IN_S, abs=0.011)
    assert rows[-1] == len(series) - 1
    assert np.all(np.diff(frame_rows(series, frame_step=3)) == 3)
    clamped = frame_rows(series, start_s=-50.0, end_s=1e6, frame_step=1)
    assert clamped[0] == 0 and clamped[-1] == len(series) - 1
    with pytest.raises(ConfigError) as error:
        frame_rows(series, start_s=20.0, end_s=10.0)
    assert error.value.field == "--end-s"
    with pytest.raises(ConfigError):
        frame_rows(series, frame_step=0)


def test_unknown_run_id_is_a_config_error_naming_it(results, tmp_path) -> None:
    out, _ = results
    target = tmp_path / "replay.gif"
    with pytest.raises(ConfigError) as error:
        animate_run(out, "45mph_nosuchrun_00000000", target)
    assert error.value.field == "run_id"
    assert "45mph_nosuchrun_00000000" in str(error.value)
    assert not target.exists()


@pytest.mark.parametrize("name", ["replay.png", "replay.avi", "replay"])
def test_unsupported_suffix_is_a_config_error(results, tmp_path, name) -> None:
    out, ids = results
    with pytest.raises(ConfigError) as error:
        animate_run(out, ids["v2v"], tmp_path / name)
    assert error.value.field == "--out"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(FFMpegWriter.isAvailable(), reason="ffmpeg is installed: mp4 works")
def test_mp4_without_ffmpeg_is_a_config_error(results, tmp_path) -> None:
    out, ids = results
    with pytest.raises(ConfigError, match="ffmpeg"):
        animate_run(out, ids["v2v"], tmp_path / "replay.mp4")
    assert list(tmp_path.iterdir()) == []


def test_missing_files_are_config_errors(results, tmp_path) -> None:
    out, ids = results
    with pytest.raises(ConfigError) as error:
        animate_run(tmp_path / "nowhere", ids["v2v"], tmp_path / "a.gif")
    assert error.value.field == "dir"
    # A folder with the manifest but without the series.
    partial = tmp_path / "partial"
    partial.mkdir()
    shutil.copy(out / MANIFEST_FILE, partial / MANIFEST_FILE)
    with pytest.raises(ConfigError) as error:
        animate_run(partial, ids["v2v"], tmp_path / "b.gif")
    assert error.value.field == "run_id"
    assert str(series_path(partial, ids["v2v"])) in str(error.value)
    # A manifest that is not JSON.
    (partial / MANIFEST_FILE).write_text("{not json")
    with pytest.raises(ConfigError) as error:
        animate_run(partial, ids["v2v"], tmp_path / "c.gif")
    assert error.value.field == "dir"
    assert json.loads((out / MANIFEST_FILE).read_text())["runs"]  # the original is untouched
    assert not any(p.suffix == ".gif" for p in tmp_path.iterdir())


def test_a_render_that_fails_midway_leaves_no_file(results, tmp_path) -> None:
    out, ids = results
    target = tmp_path / "replay.gif"
    target.write_bytes(b"previous")

    def interrupt(done: int, total: int) -> None:
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        animate_run(out, ids["v2v"], target, start_s=20.0, end_s=21.0, frame_step=5, progress=interrupt)
    assert [p.name for p in tmp_path.iterdir()] == [target.name]
    assert target.read_bytes() == b"previous"  # the old file stays whole
