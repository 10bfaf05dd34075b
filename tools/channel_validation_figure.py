"""Draw docs/channel_validation.png: the its_g5 link model against the simulations published with
Sepulcre et al. (2022) (tests/data/sepulcre2022_simulations.csv; tests/test_its_g5.py checks the
same numbers): PDR and its four losses over distance in four settings, from light to saturated
load, and the CBR in all 16.

    python tools/channel_validation_figure.py docs/channel_validation.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from analysis.plots import channel_validation
from v2v_controller.its_g5 import RadioConfig, channel_busy_ratio, link_curve, link_model

SETTING = ["density_veh_per_m", "data_rate_mbps", "rate_hz", "tx_power_dbm", "payload_bytes"]
DATA = Path(__file__).parents[1] / "tests" / "data" / "sepulcre2022_simulations.csv"
SHOWN = ((0.06, 6, 10, 23, 190), (0.12, 6, 25, 23, 190), (0.12, 6, 25, 23, 500), (0.06, 18, 25, 23, 500))
"""From light to saturated load (CBR 0.11, 0.45, 0.77) and a faster data rate (CBR 0.21)."""
COLUMNS = {"PDR": "pdr", "SEN": "delta_sen", "RXB": "delta_rxb", "SNR": "delta_pro", "COL": "delta_col"}


def main(target: Path) -> None:
    table = pd.read_csv(DATA)
    curves = []
    for key in SHOWN:
        density, mbps, rate, power, size = key
        radio = RadioConfig(tx_power_dbm=power, data_rate_mbps=mbps)
        label = f"{density * 1000:g} veh/km, {rate:g} Hz, {size:g} B, {mbps:g} Mb/s"
        for series, column in COLUMNS.items():
            figure = "PDR" if series == "PDR" else "ERRORS"
            rows = (
                table[(table["figure"] == figure) & (table["series"] == series)].set_index(SETTING).loc[key]
            )
            curve = link_curve(rows["x"].to_numpy(), density, rate, size, radio)
            for x, y, m in zip(rows["x"], rows["y"], getattr(curve, column), strict=True):
                name = "PRO" if series == "SNR" else series
                curves.append({"label": label, "series": name, "distance_m": x, "simulated": y, "model": m})
    cbr = []
    rows = table[(table["figure"] == "CBR") & (table["series"] == "CBR")]
    for (density, mbps, rate, power, size), part in rows.groupby(SETTING):
        model = link_model(RadioConfig(tx_power_dbm=float(power), data_rate_mbps=float(mbps)))
        simulated = float((part["x"] * part["y"]).sum() / part["y"].sum())
        cbr.append(
            {
                "simulated": simulated,
                "model": float(channel_busy_ratio(model.offered_load(density, rate, size))),
            }
        )
    print(channel_validation(pd.DataFrame(curves), pd.DataFrame(cbr), target))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
