"""Build a RoadSpec into a .net.xml with netconvert (the PyPI eclipse-sumo binary, found by sumolib).

Built networks are cached by the spec's digest and the SUMO version, so a sweep of thousands of runs
builds the road once. The build is atomic: netconvert writes into a private temporary folder that is
renamed into place, so a concurrent or killed build never leaves a half-written network behind.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import sumolib

from sumo_net.plainxml import connections_xml, edges_xml, nodes_xml
from sumo_net.spec import RoadSpec

NET_FILE = "road.net.xml"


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


def build_network(spec: RoadSpec, cache_dir: Path | None = None) -> Path:
    """Return the path of the built network for `spec`, building it on a cache miss.

    Raises NetworkBuildError if netconvert fails.
    """
    root = (cache_dir or default_cache_dir()) / "nets"
    target = root / f"{spec.digest()}-sumo{sumo_version()}"
    net_path = target / NET_FILE
    if net_path.is_file():
        return net_path
    root.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        (work / "road.nod.xml").write_text(nodes_xml(spec))
        (work / "road.edg.xml").write_text(edges_xml(spec))
        (work / "road.con.xml").write_text(connections_xml(spec))
        command = [
            sumolib.checkBinary("netconvert"),
            "--node-files", str(work / "road.nod.xml"),
            "--edge-files", str(work / "road.edg.xml"),
            "--connection-files", str(work / "road.con.xml"),
            "--output-file", str(work / NET_FILE),
            "--no-turnarounds", "true",
            "--crossings.guess", "false",
            "--offset.disable-normalization", "true",
            "--no-warnings", "true",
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
