"""Build a RoadSpec into a .net.xml with netconvert (the PyPI eclipse-sumo binary, found by sumolib).

Built networks are cached under a key that hashes what netconvert is given (the generated plain XML
files and the options) and the SUMO version, so a sweep of thousands of runs builds the road once
and a change to the generator or to SUMO never reuses a stale network. A cached network is checked
against its spec when first used in a process (lanes, widths, crossings, length: the checks the
tests make); one that does not parse or does not match is rebuilt, with a warning. The build is
atomic: netconvert writes into a private temporary folder that is renamed into place, so a
concurrent or killed build never leaves a half-written network behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import sumolib

from sumo_net.plainxml import connections_xml, edges_xml, nodes_xml
from sumo_net.spec import RoadSpec

NET_FILE = "road.net.xml"
NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--no-turnarounds", "true",
    "--crossings.guess", "false",
    "--offset.disable-normalization", "true",
    "--no-warnings", "true",
)  # fmt: skip
GEOMETRY_TOLERANCE_M = 0.01
_verified: set[tuple[str, int, int]] = set()


class NetworkBuildError(RuntimeError):
    """netconvert failed; the message carries its stderr."""


def default_cache_dir() -> Path:
    """`$V2V_SIM_CACHE` if set, else `~/.cache/v2v-sim`."""
    env = os.environ.get("V2V_SIM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "v2v-sim"


def sumo_version() -> str:
    """The installed SUMO (eclipse-sumo wheel) version; part of the cache key."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("eclipse-sumo")
    except PackageNotFoundError:  # pragma: no cover - the package is a hard dependency
        return "unknown"


def _plain_files(spec: RoadSpec) -> dict[str, str]:
    return {
        "road.nod.xml": nodes_xml(spec),
        "road.edg.xml": edges_xml(spec),
        "road.con.xml": connections_xml(spec),
    }


def cache_key(spec: RoadSpec) -> str:
    """The cache folder's name: a hash of netconvert's input files and options, and SUMO's version."""
    digest = hashlib.sha256()
    for name, text in sorted(_plain_files(spec).items()):
        digest.update(f"{name}\0{text}\0".encode())
    digest.update("\0".join(NETCONVERT_OPTIONS).encode())
    return f"{digest.hexdigest()[:16]}-sumo{sumo_version()}"


def verify_geometry(net_path: Path, spec: RoadSpec) -> list[str]:
    """What in the network at `net_path` does not match `spec` (empty if all does): the lanes per
    direction, lane and sidewalk widths, crossing positions and width, and the road's length.
    A network that does not parse gives its parse error.
    """
    from sumo_net.geometry import read_geometry

    try:
        geometry = read_geometry(net_path)
    except Exception as error:  # any parse failure means: not a network built from this spec
        return [f"does not parse ({type(error).__name__}: {str(error)[:120]})"]
    problems = []

    def differs(a: float, b: float) -> bool:
        return abs(a - b) > GEOMETRY_TOLERANCE_M

    for name, lanes in (("eastbound", geometry.eastbound_lanes), ("westbound", geometry.westbound_lanes)):
        if len(lanes) != spec.lanes_per_direction + 1:
            problems.append(f"{name}: {len(lanes) - 1} car lanes, not {spec.lanes_per_direction}")
            continue
        if differs(lanes[0].width_m, spec.sidewalk_width_m):
            problems.append(f"{name}: sidewalk {lanes[0].width_m:g} m wide, not {spec.sidewalk_width_m:g}")
        for lane in lanes[1:]:
            if differs(lane.width_m, spec.lane_width_m):
                problems.append(
                    f"{name}: lane {lane.index} {lane.width_m:g} m wide, not {spec.lane_width_m:g}"
                )
    expected_x = sorted((spec.crossing_x_m, *spec.extra_crossings_x_m))
    found_x = [c.x_m for c in geometry.crossings]
    if len(found_x) != len(expected_x) or any(
        differs(a, b) for a, b in zip(found_x, expected_x, strict=False)
    ):
        problems.append(f"crossings at x = {found_x}, not {expected_x}")
    if any(differs(c.width_m, spec.crossing_width_m) for c in geometry.crossings):
        problems.append(f"a crossing is not {spec.crossing_width_m:g} m wide")
    if differs(geometry.road_start_x_m, 0.0) or differs(geometry.road_end_x_m, spec.length_m):
        span = f"{geometry.road_start_x_m:g}-{geometry.road_end_x_m:g}"
        problems.append(f"the road spans x = {span} m, not 0-{spec.length_m:g}")
    return problems


def _usable(net_path: Path, spec: RoadSpec) -> bool:
    """Whether a cached network matches its spec (checked once per file and process)."""
    info = net_path.stat()
    mark = (str(net_path), info.st_mtime_ns, info.st_size)
    if mark in _verified:
        return True
    problems = verify_geometry(net_path, spec)
    if problems:
        print(
            f"v2v-sim: warning: cached network {net_path} does not match its road ({problems[0]});"
            " rebuilding",
            file=sys.stderr,
            flush=True,
        )
        return False
    _verified.add(mark)
    return True


def build_network(spec: RoadSpec, cache_dir: Path | None = None) -> Path:
    """Return the path of the built network for `spec`, building it on a cache miss (or when the
    cached one does not match the spec).

    Raises NetworkBuildError if netconvert fails.
    """
    root = (cache_dir or default_cache_dir()) / "nets"
    target = root / cache_key(spec)
    net_path = target / NET_FILE
    if net_path.is_file():
        if _usable(net_path, spec):
            return net_path
        # Move the bad network aside (atomically) before removing it, so no reader sees it half gone.
        aside = Path(tempfile.mkdtemp(prefix=".stale-", dir=root))
        with contextlib.suppress(OSError):  # another process moved it first
            target.rename(aside / "net")
        shutil.rmtree(aside, ignore_errors=True)
    root.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        for name, text in _plain_files(spec).items():
            (work / name).write_text(text)
        command = [
            sumolib.checkBinary("netconvert"),
            "--node-files", str(work / "road.nod.xml"),
            "--edge-files", str(work / "road.edg.xml"),
            "--connection-files", str(work / "road.con.xml"),
            "--output-file", str(work / NET_FILE),
            *NETCONVERT_OPTIONS,
        ]  # fmt: skip
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0 or not (work / NET_FILE).is_file():
            raise NetworkBuildError(f"netconvert failed ({result.returncode}): {result.stderr.strip()}")
        try:
            work.rename(target)
        except OSError:
            # Another process won the race and its network is complete (renames are atomic).
            if not net_path.is_file():
                raise
        return net_path
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
