"""`v2v-sim channel curve`: one ITS-G5 link curve (v2v_controller.its_g5) as JSON and a figure."""

from __future__ import annotations

import argparse
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.cli.parsing import EXIT_OK, Parser, number
from scenarios.cli.ranges import parse_values
from v2v_controller.its_g5 import (
    RadioConfig,
    access_delay_s,
    airtime_s,
    link_curve,
    require_traffic,
)
from v2v_controller.validation import ConfigError

NAME = "channel"
MAX_DISTANCES = 10_000

HELP = (
    "The ITS-G5 (IEEE 802.11p) link of Sepulcre et al., IEEE Trans. Veh. Technol. 71(1), 2022,"
    " doi 10.1109/TVT.2021.3124708: on a straight road where every vehicle broadcasts, the packet"
    " delivery ratio against distance is 1 minus four losses (below the sensing threshold, receiver"
    " busy, too weak against noise, collisions with same-slot and hidden senders), and the channel"
    " busy ratio follows from the offered load. Latency here is the mean MAC access delay at that"
    " CBR (AC_BE, the project's first-principles addition) plus the airtime."
)


def parse_distances(text: str) -> list[float]:
    """'0:300:50' (start:stop:step, inclusive) or '0,25,100' -> distances (m): finite, >= 0 and
    rising; ConfigError naming --distances otherwise."""
    field = "--distances"
    distances = parse_values(text, field, "distances", "metres", MAX_DISTANCES)
    if not distances or any(not math.isfinite(d) or d < 0 for d in distances):
        raise ConfigError(field, text, "distances must be finite and >= 0 m")
    if any(b <= a for a, b in itertools.pairwise(distances)):
        raise ConfigError(field, text, "distances must rise (no repeats, in order)")
    return distances


def curve_record(
    density_veh_per_km: float,
    rate_hz: float,
    payload_bytes: float,
    distances_m: list[float],
    power_dbm: float = 23.0,
    data_rate_mbps: float = 6.0,
) -> dict[str, Any]:
    """The curve as the JSON of `v2v-sim channel curve`; ConfigError naming the option for bad input."""
    require_traffic(
        density_veh_per_km, rate_hz, payload_bytes, ("--density-veh-per-km", "--rate-hz", "--payload-bytes")
    )
    if not (math.isfinite(data_rate_mbps) and data_rate_mbps > 0):
        raise ConfigError("--data-rate-mbps", data_rate_mbps, "must be a number > 0")
    if not math.isfinite(power_dbm):
        raise ConfigError("--power-dbm", power_dbm, "must be a finite number")
    radio = RadioConfig(tx_power_dbm=power_dbm, data_rate_mbps=data_rate_mbps)
    curve = link_curve(np.asarray(distances_m), density_veh_per_km / 1000.0, rate_hz, payload_bytes, radio)
    airtime = airtime_s(payload_bytes, radio)
    latency_s = access_delay_s(curve.cbr, airtime, radio) + airtime

    def values(array: np.ndarray) -> list[float]:
        return [round(float(v), 6) for v in array]

    return {
        "distance_m": [float(d) for d in distances_m],
        "pdr": values(curve.pdr),
        "delta_sen": values(curve.delta_sen),
        "delta_rxb": values(curve.delta_rxb),
        "delta_pro": values(curve.delta_pro),
        "delta_col": values(curve.delta_col),
        "cbr": round(curve.cbr, 6),
        "offered_load": round(curve.offered_load, 6),
        "latency_ms": round(latency_s * 1e3, 6),
        "inputs": {
            "density_veh_per_km": density_veh_per_km,
            "rate_hz": rate_hz,
            "payload_bytes": payload_bytes,
            "power_dbm": power_dbm,
            "data_rate_mbps": data_rate_mbps,
            "airtime_us": round(airtime * 1e6, 3),
            "model": "Sepulcre et al. 2022, doi 10.1109/TVT.2021.3124708 (v2v_controller.its_g5)",
        },
    }


def to_json(record: dict[str, Any]) -> str:
    return json.dumps(record, indent=1) + "\n"


def add(commands: Any, argv: list[str]) -> None:
    """Add `channel` (and its `curve`) to the command parsers."""
    channel = commands.add_parser(
        "channel",
        help="the ITS-G5 link model: packet delivery against distance, CBR and latency",
        description=(
            "ITS-G5 link of Sepulcre et al., IEEE TVT 2022, doi 10.1109/TVT.2021.3124708: PDR(d) = 1"
            " - losses below sensing, receiver busy, noise, collisions; CBR from the offered load;"
            " latency = MAC access delay + airtime."
        ),
        epilog="example: v2v-sim channel curve --density-veh-per-km 120 --rate-hz 10 --payload-bytes 190"
        " --json curve.json --png curve.png",
    )
    channel_commands = channel.add_subparsers(dest="channel_command", parser_class=Parser, metavar="WHAT")
    channel_commands.required = True
    curve = channel_commands.add_parser(
        "curve",
        help="PDR and its four losses against distance on a uniform highway, with CBR and latency",
        description=HELP,
        epilog="example: v2v-sim channel curve --density-veh-per-km 120 --rate-hz 10 --payload-bytes 190"
        " --distances 0:500:25 --json curve.json --png curve.png",
    )
    curve.add_argument(
        "--density-veh-per-km", type=number("--density-veh-per-km"), required=True,
        help="vehicles per km, every one broadcasting",
    )  # fmt: skip
    curve.add_argument(
        "--rate-hz", type=number("--rate-hz"), required=True, help="packets a second per vehicle"
    )
    curve.add_argument(
        "--payload-bytes", type=number("--payload-bytes"), required=True, help="packet size (bytes)"
    )
    curve.add_argument("--power-dbm", type=number("--power-dbm"), default=23.0, help="transmit power (dBm)")
    curve.add_argument(
        "--data-rate-mbps", type=number("--data-rate-mbps"), default=6.0, help="PHY rate (Mb/s)"
    )
    curve.add_argument("--distances", default="0:500:25", help="start:stop:step or a list, metres")
    curve.add_argument("--json", type=Path, required=True, help="write the curve to this JSON file")
    curve.add_argument("--png", type=Path, help="also draw it (PDR and the four losses against distance)")


def handle(args: argparse.Namespace) -> int:
    from analysis.io import write_text_atomic

    for option, path in (("--json", args.json), ("--png", args.png)):
        if path is not None and not path.parent.is_dir():
            raise ConfigError(option, str(path), "its folder does not exist")
    distances = parse_distances(args.distances)
    record = curve_record(
        args.density_veh_per_km,
        args.rate_hz,
        args.payload_bytes,
        distances,
        args.power_dbm,
        args.data_rate_mbps,
    )
    write_text_atomic(args.json, to_json(record))
    print(f"CBR {record['cbr']:.3f}, latency {record['latency_ms']:.3f} ms; wrote {args.json}")
    if args.png is not None:
        from analysis.plots import channel_curve

        print(f"wrote {channel_curve(record, args.png)}")
    return EXIT_OK
