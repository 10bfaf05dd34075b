"""Result files: written atomically (aside, then renamed), read back for reports.

Layout of an output folder:
    summary.csv              one row per run (analysis.summary.SUMMARY_COLUMNS or DENSITY_COLUMNS)
    manifest.json            configuration(s), seeds, package versions
    runs/<run_id>.parquet    per-step series of each run (a density run: its event table)
    runs/<run_id>.trajectories.parquet   every body of every step, where recorded
                                         (scenarios.trajectories documents the columns)
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
from collections.abc import Callable, Iterable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.summary import table_columns

SUMMARY_FILE = "summary.csv"
MANIFEST_FILE = "manifest.json"
RUNS_DIR = "runs"


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Call `write(tmp)` on a temporary file beside `path` (with its suffix, for writers that pick
    the format by it), then rename it onto `path`.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(handle)
    tmp = Path(name)
    try:
        write(tmp)
        # mkstemp creates 0600; results are meant to be read by others (a shared folder): 0666 - umask.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomic(path: Path, text: str) -> None:
    """Write text atomically."""
    atomic_write(path, lambda tmp: tmp.write_text(text))


def series_path(out_dir: Path, run_id: str) -> Path:
    """Where a run's per-step series lives."""
    return out_dir / RUNS_DIR / f"{run_id}.parquet"


def write_series(out_dir: Path, run_id: str, series: pd.DataFrame) -> Path:
    """Write a run's per-step series as Parquet, atomically."""
    path = series_path(out_dir, run_id)
    atomic_write(path, lambda tmp: series.to_parquet(tmp, index=False))
    return path


def trajectories_path(out_dir: Path, run_id: str) -> Path:
    """Where a run's trajectories live."""
    return out_dir / RUNS_DIR / f"{run_id}.trajectories.parquet"


def write_trajectories(out_dir: Path, run_id: str, trajectories: pd.DataFrame) -> Path:
    """Write a run's trajectories as Parquet, atomically."""
    path = trajectories_path(out_dir, run_id)
    atomic_write(path, lambda tmp: trajectories.to_parquet(tmp, index=False))
    return path


def read_series(out_dir: Path, run_id: str) -> pd.DataFrame:
    """Read a run's per-step series back."""
    return pd.read_parquet(series_path(out_dir, run_id))


def write_summary(out_dir: Path, rows: Iterable[dict[str, Any]]) -> Path:
    """Write summary.csv: rows sorted by speed then strategy, columns in SUMMARY_COLUMNS order (or
    DENSITY_COLUMNS for density runs; see analysis.summary.table_columns).
    """
    rows = list(rows)
    table = pd.DataFrame(rows, columns=list(table_columns(rows)))
    table = table.sort_values(["speed_mph", "strategy", "run_id"], kind="mergesort").reset_index(drop=True)
    path = out_dir / SUMMARY_FILE
    atomic_write(path, lambda tmp: table.to_csv(tmp, index=False, lineterminator="\n"))
    return path


def read_summary(out_dir: Path) -> pd.DataFrame:
    """Read summary.csv back (FileNotFoundError if the folder holds no results)."""
    return pd.read_csv(out_dir / SUMMARY_FILE, keep_default_na=True, dtype={"error": str})


def package_versions() -> dict[str, str]:
    """Versions of Python and of every package that can change a result."""
    found = {"python": platform.python_version()}
    for name in ("v2v-sim", "eclipse-sumo", "libsumo", "sumolib", "numpy", "pandas", "pyarrow", "matplotlib"):
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = "not installed"
    return found


def write_manifest(out_dir: Path, content: dict[str, Any]) -> Path:
    """Write manifest.json (content plus package versions)."""
    document = {**content, "package_versions": package_versions()}
    path = out_dir / MANIFEST_FILE
    write_text_atomic(path, json.dumps(document, indent=2, sort_keys=True, default=str) + "\n")
    return path
