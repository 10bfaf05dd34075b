"""`v2v-sim channel curve`: the published curves through the command, its JSON, its bad inputs."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from scenarios.cli import main
from scenarios.cli.channel import curve_record, parse_distances

# Through the console script's entry point (which can start SUMO for other commands; this one does not).
pytestmark = pytest.mark.sumo

REFERENCE = Path(__file__).parent / "data" / "sepulcre2022_simulations.csv"
SETTING = ["density_veh_per_m", "data_rate_mbps", "rate_hz", "tx_power_dbm", "payload_bytes"]


def test_the_command_writes_the_curve_and_its_figure(tmp_path: Path, capsys) -> None:
    out, png = tmp_path / "c.json", tmp_path / "c.png"
    code = main(
        ["channel", "curve", "--density-veh-per-km", "120", "--rate-hz", "10", "--payload-bytes", "190",
         "--distances", "0:400:50", "--json", str(out), "--png", str(png)]
    )  # fmt: skip
    assert code == 0 and png.stat().st_size > 10_000
    record = json.loads(out.read_text())
    assert set(record) == {
        "distance_m", "pdr", "delta_sen", "delta_rxb", "delta_pro", "delta_col", "cbr", "offered_load",
        "latency_ms", "inputs",
    }  # fmt: skip
    assert record["distance_m"] == [0, 50, 100, 150, 200, 250, 300, 350, 400]
    # The specification's reference row (120 veh/km, 10 Hz, 190 B, 23 dBm, 6 Mb/s).
    np.testing.assert_allclose(
        [record["pdr"][i] for i in (0, 1, 2, 3, 4, 5, 6, 8)],
        [0.9736, 0.9641, 0.9397, 0.8740, 0.7591, 0.5293, 0.2412, 0.0146],
        atol=1.5e-4,
    )
    assert record["cbr"] == pytest.approx(0.2036, abs=1e-4)
    parts = np.array([record[k] for k in ("pdr", "delta_sen", "delta_rxb", "delta_pro", "delta_col")])
    np.testing.assert_allclose(parts.sum(axis=0), 1.0, atol=1e-5)
    # One hop at CBR 0.20: AC_BE access delay (~0.21 ms) plus 333 us on air.
    assert 0.5 < record["latency_ms"] < 0.6
    assert "CBR 0.204" in capsys.readouterr().out


def test_every_published_setting_through_the_command() -> None:
    """The 22 simulated PDR curves, each within 0.03 mean absolute error."""
    table = pd.read_csv(REFERENCE)
    pdr = table[table["figure"] == "PDR"]
    worst = 0.0
    for (density, mbps, rate, power, size), rows in pdr.groupby(SETTING):
        record = curve_record(density * 1000, rate, size, list(rows["x"]), power, mbps)
        worst = max(worst, float(np.abs(np.array(record["pdr"]) - rows["y"].to_numpy()).mean()))
    assert pdr.groupby(SETTING).ngroups == 22 and worst <= 0.03


def test_the_cbr_rises_with_the_load() -> None:
    cbr = [curve_record(d, 10, 300, [0.0])["cbr"] for d in (10, 50, 100, 200, 400)]
    assert all(b > a for a, b in itertools.pairwise(cbr))
    latency = [curve_record(d, 10, 300, [0.0])["latency_ms"] for d in (10, 50, 100, 200, 400)]
    assert all(b > a for a, b in itertools.pairwise(latency))


@pytest.mark.parametrize(
    ("options", "field"),
    [
        (["--density-veh-per-km", "-1"], "--density-veh-per-km"),
        (["--rate-hz", "0"], "--rate-hz"),
        (["--payload-bytes", "2305"], "--payload-bytes"),
        (["--distances", "100,50"], "--distances"),
        (["--distances", "0:300:-50"], "--distances"),
        (["--distances", "a,b"], "--distances"),
        (["--data-rate-mbps", "0"], "--data-rate-mbps"),
        (["--power-dbm", "nan"], "--power-dbm"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path: Path, capsys, options: list[str], field: str) -> None:
    base = {"--density-veh-per-km": "60", "--rate-hz": "10", "--payload-bytes": "190"}
    argv = ["channel", "curve", "--json", str(tmp_path / "c.json")]
    given = dict(zip(options[::2], options[1::2], strict=True))
    for key, value in {**base, **given}.items():
        argv += [key, value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0], err
    assert not (tmp_path / "c.json").exists()


def test_distances_parse() -> None:
    assert parse_distances("0:100:25") == [0, 25, 50, 75, 100]
    assert parse_distances("0, 10,300") == [0, 10, 300]
    assert main(["channel"]) == 2
