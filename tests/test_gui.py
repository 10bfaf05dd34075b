"""sumo-gui through TraCI with the overlay, on a real (virtual) display: same results as libsumo,
the overlay draws what the AV knows, and --gui without a display is a one-line usage error.

The display is an Xvfb server started for this module (skipped if Xvfb is not installed).
"""

from __future__ import annotations

import csv
import os
import select
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from scenarios.cli import main
from scenarios.config import RunConfig, apply_overrides
from scenarios.paper.run import run_paper_scene
from scenarios.paper.timeline import AV_ID, PED_ID, TRANSMITTER_ID
from scenarios.sumo.adapter import GuiOptions
from scenarios.sumo.gui import RAY_BLOCKED, RAY_VISIBLE, GuiOverlay
from v2v_controller.geometry import outline_points, pedestrian_box
from v2v_controller.sensor import sensor_origin

pytestmark = pytest.mark.sumo  # runs real SUMO

RUN_ARGS = ["run", "--speed-mph", "45", "--strategy", "v2v", "--quiet"]


@pytest.fixture(scope="module")
def xvfb() -> Iterator[str]:
    """An Xvfb server on a free display number (Xvfb picks it: -displayfd); its DISPLAY value."""
    binary = shutil.which("Xvfb")
    if binary is None:
        pytest.skip("Xvfb not installed: apt-get install xvfb to run the sumo-gui tests")
    read_end, write_end = os.pipe()
    process = subprocess.Popen(
        [binary, "-displayfd", str(write_end), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
        pass_fds=(write_end,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_end)
    try:
        number = b""
        while not number.endswith(b"\n"):
            ready, _, _ = select.select([read_end], [], [], 10.0)
            chunk = os.read(read_end, 16) if ready else b""
            if not chunk:
                pytest.fail(f"Xvfb did not report its display (exit code {process.poll()})")
            number += chunk
        yield f":{number.decode().strip()}"
    finally:
        os.close(read_end)
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover - Xvfb ignores SIGTERM
            process.kill()
            process.wait()


@pytest.fixture
def display(xvfb: str, monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setenv("DISPLAY", xvfb)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    return xvfb


def _summary_row(out: Path) -> dict[str, str]:
    with (out / "summary.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 1
    return rows[0]


def _config() -> RunConfig:
    return apply_overrides(RunConfig(), {"scene": {"av_speed_mph": 45.0}, "run": {"strategy": "v2v"}}, "test")


@pytest.mark.slow
def test_gui_run_gives_the_libsumo_results(display: str, tmp_path: Path) -> None:
    gui_out, plain_out = tmp_path / "gui", tmp_path / "plain"
    assert main([*RUN_ARGS, "--out", str(gui_out), "--gui", "--gui-delay-ms", "0"]) == 0
    assert main([*RUN_ARGS, "--out", str(plain_out)]) == 0
    gui_row, plain_row = _summary_row(gui_out), _summary_row(plain_out)
    assert gui_row["error"] == ""
    # No column is a wall-clock time (end_time_s is simulated), so the rows are equal as written.
    assert gui_row == plain_row
    run_file = Path("runs") / f"{gui_row['run_id']}.parquet"
    pd.testing.assert_frame_equal(pd.read_parquet(gui_out / run_file), pd.read_parquet(plain_out / run_file))


class _CheckingObserver:
    """Runs the overlay, then reads back from sumo-gui what it drew at the steps that matter."""

    def __init__(self, overlay: GuiOverlay, screenshot: Path) -> None:
        self.overlay = overlay
        self.screenshot = screenshot
        self.blocked_checks = 0
        self.visible_checks = 0
        self.message_checks = 0
        self.first_seen_s: float | None = None
        self.screenshot_time_s: float | None = None

    def __call__(self, sim: Any, snapshot: Any, outcome: Any, cosim: Any) -> None:
        self.overlay(sim, snapshot, outcome, cosim)
        api = sim.api
        assert self.overlay.fov_id(AV_ID) in api.polygon.getIDList()
        if not snapshot.pedestrians:
            assert not any("_ray_" in p for p in api.polygon.getIDList())
            return
        ped = snapshot.pedestrians[0]
        av = snapshot.vehicle(AV_ID)
        sensor = cosim.sensors[AV_ID]
        share = sensor.last_shares.get(PED_ID, 0.0)  # not listed: out of range
        count = sensor.config.outline_points
        rays = [self.overlay.ray_id(AV_ID, PED_ID, i) for i in range(count)]
        origin = np.array(sensor_origin(av, sensor.config))
        in_range = np.hypot(ped.x_m - origin[0], ped.y_m - origin[1]) < sensor.config.range_m - 5.0
        seen = share == 1.0
        if seen and self.first_seen_s is None:
            self.first_seen_s = snapshot.time_s
        # Before the AV first sees it, the pedestrian waits (and starts walking) behind the transmitter.
        blocked = share == 0.0 and in_range and self.first_seen_s is None
        if (blocked and self.blocked_checks < 3) or (seen and self.visible_checks < 3):
            ids = set(api.polygon.getIDList())
            assert set(rays) <= ids
            assert {self.overlay.ray_id(TRANSMITTER_ID, PED_ID, i) for i in range(count)} <= ids
            expected = RAY_BLOCKED if blocked else RAY_VISIBLE
            assert [tuple(api.polygon.getColor(r)) for r in rays] == [expected] * count
            points = outline_points(*pedestrian_box(ped), count)
            for ray, point in zip(rays, points, strict=True):
                start, end = api.polygon.getShape(ray)
                assert np.allclose(start, origin, atol=0.01) and np.allclose(end, point, atol=0.01)
            if blocked:
                self.blocked_checks += 1
            else:
                self.visible_checks += 1
        if seen and self.screenshot_time_s is None and snapshot.time_s >= self.first_seen_s + 0.3:
            api.gui.screenshot("View #0", str(self.screenshot))  # written at the next step
            self.screenshot_time_s = snapshot.time_s
        messages = outcome.delivered.get(AV_ID, [])
        if messages and self.message_checks < 3:
            message = messages[0]
            assert self.overlay.message_line_id(message.sender_id, AV_ID) in api.polygon.getIDList()
            poi = self.overlay.report_poi_id(message.sender_id, AV_ID, message.payload.object_id)
            assert poi in api.poi.getIDList()
            reported = message.payload
            assert np.allclose(api.poi.getPosition(poi), (reported.x_m, reported.y_m), atol=0.01)
            self.message_checks += 1


@pytest.mark.slow
def test_overlay_draws_what_the_av_knows(display: str, tmp_path: Path) -> None:
    config = _config()
    checker = _CheckingObserver(GuiOverlay(), tmp_path / "view.png")
    result = run_paper_scene(config, backend="traci", gui=GuiOptions(delay_ms=0), observer=checker)
    # Red while the pedestrian waits hidden behind the stopped transmitter, green once the AV sees
    # it, and the V2V messages drawn as they arrive.
    assert checker.blocked_checks == 3
    assert checker.visible_checks == 3
    assert checker.message_checks == 3
    assert checker.overlay.steps_drawn == result.summary["steps"]
    assert checker.screenshot_time_s is not None
    header = (tmp_path / "view.png").read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(header[16:20], "big") > 100 and int.from_bytes(header[20:24], "big") > 100
    # Drawing changed nothing (repr: exact, and NaN equals NaN).
    plain = run_paper_scene(config).summary
    assert {k: repr(v) for k, v in result.summary.items()} == {k: repr(v) for k, v in plain.items()}


def test_overlay_on_libsumo_draws_and_changes_nothing() -> None:
    # Without sumo-gui the overlay still draws (libsumo keeps polygons too) but leaves the view alone.
    config = _config()
    overlay = GuiOverlay()
    drawn: set[str] = set()

    def observer(sim: Any, snapshot: Any, outcome: Any, cosim: Any) -> None:
        overlay(sim, snapshot, outcome, cosim)
        drawn.update(sim.api.polygon.getIDList())

    result = run_paper_scene(config, observer=observer)
    assert overlay.fov_id(AV_ID) in drawn and overlay.ray_id(AV_ID, PED_ID, 0) in drawn
    assert overlay.message_line_id(TRANSMITTER_ID, AV_ID) in drawn
    plain = run_paper_scene(config).summary
    assert {k: repr(v) for k, v in result.summary.items()} == {k: repr(v) for k, v in plain.items()}


def test_gui_without_display_is_a_one_line_usage_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main([*RUN_ARGS, "--out", str(tmp_path / "out"), "--gui"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and "DISPLAY" in lines[0]
    assert captured.out == ""
