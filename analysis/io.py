"""Result files: written atomically (aside, then renamed), read back for reports.

Layout of an output folder:
    summary.csv              one row per run (its family's declared columns: ScenarioFamily.columns)
    manifest.json            configuration(s), seeds, package versions
    runs/<run_id>.parquet    per-step series of each run (a density run: its event table)
    runs/<run_id>.trajectories.parquet   every body of every step, where recorded
                                         (scenarios.trajectories documents the columns)
"""

from __future__ import annotations

import json
import os
import platform
import re
import tempfile
from collections.abc import Callable, Iterable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.summary import table_columns
from v2v_controller.validation import ConfigError, InputFileError

SUMMARY_FILE = "summary.csv"
MANIFEST_FILE = "manifest.json"
RUNS_DIR = "runs"
FIGURES_DIR = "figures"
STORE_DIR = "store"
TEMP_MARK = ".tmp-"
"""Every temporary file of atomic_write starts with this, so a later start can find the ones a kill
left behind (remove_stray_temporaries)."""


def check_out_dir(out_dir: Path) -> None:
    """ConfigError (naming --out) unless `out_dir` can hold results: a folder or nothing yet, and
    its folders and files of results not something else. Called before anything runs.
    """
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("--out", str(out_dir), "exists and is not a folder")
    for name in (RUNS_DIR, FIGURES_DIR, STORE_DIR):
        if (out_dir / name).exists() and not (out_dir / name).is_dir():
            raise ConfigError("--out", str(out_dir), f"its {name} exists and is not a folder")
    for name in (SUMMARY_FILE, MANIFEST_FILE):
        if (out_dir / name).exists() and not (out_dir / name).is_file():
            raise ConfigError("--out", str(out_dir), f"its {name} exists and is not a file")
    probe = out_dir
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError("--out", str(out_dir), f"{probe} is not writable")


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Call `write(tmp)` on a temporary file beside `path` (with its suffix, for writers that pick
    the format by it), flush it to disk, rename it onto `path` and flush the folder: after a crash or
    a power loss `path` is the old file or the whole new one, never empty or half-written.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f"{TEMP_MARK}{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(handle)
    tmp = Path(name)
    try:
        write(tmp)
        # mkstemp creates 0600; results are meant to be read by others (a shared folder): 0666 - umask.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        _fsync(tmp, os.O_RDONLY)
        os.replace(tmp, path)
        _fsync(path.parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    finally:
        if tmp.exists():
            tmp.unlink()


def _fsync(path: Path, flags: int) -> None:
    try:
        handle = os.open(path, flags)
    except OSError:  # pragma: no cover - a platform that cannot open folders (Windows)
        return
    try:
        os.fsync(handle)
    except OSError:  # pragma: no cover - a file system without fsync on folders
        pass
    finally:
        os.close(handle)


def remove_stray_temporaries(out_dir: Path, older_than_s: float = 600.0) -> list[Path]:
    """Remove the temporary files a killed run left in `out_dir` and its results folders (those of
    atomic_write, older than `older_than_s`, so a concurrent writer's live ones stay). Returns them.
    """
    import time

    removed = []
    now = time.time()
    for folder in (out_dir, out_dir / RUNS_DIR, out_dir / STORE_DIR, out_dir / FIGURES_DIR):
        if not folder.is_dir():
            continue
        for path in folder.glob(f"{TEMP_MARK}*"):
            try:
                if path.is_file() and now - path.stat().st_mtime > older_than_s:
                    path.unlink()
                    removed.append(path)
            except OSError:
                continue
    return removed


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


SERIES_FILE = "series.parquet"
"""Every run's series in one file, with its run_id (a published folder's run-level data)."""


def write_all_series(out_dir: Path, run_ids: Iterable[str]) -> Path:
    """Write out_dir/series.parquet: the series of each of `run_ids` (from runs/, or from the
    series.parquet there already: a published folder has no runs/), each row with its run_id
    first, atomically; compact enough to publish beside a report."""
    frames = []
    for run_id in run_ids:
        frame = read_run_series(out_dir, run_id)
        if frame is not None:
            frame.insert(0, "run_id", run_id)
            frames.append(frame)
    table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame({"run_id": []})
    target = out_dir / SERIES_FILE
    atomic_write(target, lambda tmp: table.to_parquet(tmp, index=False, compression="zstd"))
    return target


def read_run_series(out_dir: Path, run_id: str) -> pd.DataFrame | None:
    """A run's series: runs/<run_id>.parquet, or else its rows of the folder's series.parquet (a
    published folder ships that one file); None if neither has it."""
    path = series_path(out_dir, run_id)
    if path.is_file():
        return pd.read_parquet(path)
    table = _all_series(out_dir / SERIES_FILE)
    if table is None:
        return None
    part = table[table["run_id"] == run_id]
    return part.drop(columns="run_id").reset_index(drop=True) if len(part) else None


_ALL_SERIES: dict[Path, tuple[float, pd.DataFrame]] = {}


def _all_series(path: Path) -> pd.DataFrame | None:
    """series.parquet, read once per file version (a report reads it for every run)."""
    try:
        stamp = path.stat().st_mtime
    except OSError:
        return None
    cached = _ALL_SERIES.get(path)
    if cached is None or cached[0] != stamp:
        cached = _ALL_SERIES[path] = (stamp, pd.read_parquet(path))
    return cached[1]


def sumo_log_path(out_dir: Path, run_id: str) -> Path:
    """Where what SUMO wrote to its error log in a run lives (only if it wrote anything)."""
    return out_dir / RUNS_DIR / f"{run_id}.sumo.log"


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
    """Write summary.csv: rows sorted by speed then strategy, columns in the rows' own order (each
    family's declared order; see analysis.summary.table_columns).
    """
    rows = list(rows)
    table = pd.DataFrame(rows, columns=list(table_columns(rows)))
    table = table.sort_values(["speed_mph", "strategy", "run_id"], kind="mergesort").reset_index(drop=True)
    path = out_dir / SUMMARY_FILE
    atomic_write(path, lambda tmp: table.to_csv(tmp, index=False, lineterminator="\n"))
    return path


SUMMARY_KEYS = ("run_id", "speed_mph", "strategy")
"""The columns every summary.csv has (analysis.summary lists the rest)."""

SAFE_TOKEN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")
"""What a run id, strategy or scenario in a summary may be: they name files and appear in reports."""


def read_summary(out_dir: Path) -> pd.DataFrame:
    """Read summary.csv back (FileNotFoundError if the folder holds no results). A file that is not
    a summary of runs (empty, header only, binary, foreign columns, an unsafe run id) is an
    InputFileError naming it and what is wrong.
    """
    path = out_dir / SUMMARY_FILE
    if not path.exists():
        raise FileNotFoundError(path)
    if not path.is_file():
        raise InputFileError(path, "not a file")
    try:
        table = pd.read_csv(path, keep_default_na=True, dtype={"error": str}, encoding="utf-8")
    except pd.errors.EmptyDataError:
        raise InputFileError(path, "empty: not a summary of runs") from None
    except (UnicodeDecodeError, pd.errors.ParserError, ValueError) as error:
        raise InputFileError(path, f"not a summary of runs ({type(error).__name__})") from None
    missing = [name for name in SUMMARY_KEYS if name not in table.columns]
    if missing:
        raise InputFileError(path, f"not a summary of runs: no column {', '.join(missing)}")
    if table.empty:
        raise InputFileError(path, "holds no runs (a header only)")
    if not pd.api.types.is_numeric_dtype(table["speed_mph"]):
        raise InputFileError(path, "its speed_mph column is not numeric")
    for column in ("run_id", "strategy", "scenario"):
        if column in table.columns:
            bad = [v for v in table[column].astype(str) if not SAFE_TOKEN.fullmatch(v)]
            if bad:
                raise InputFileError(path, f"its {column} {bad[0][:60]!r} is not a plain name")
    return table


def read_manifest(out_dir: Path) -> dict[str, Any]:
    """manifest.json as a dict ({} if the folder has none); InputFileError if it is not a JSON
    object."""
    path = out_dir / MANIFEST_FILE
    if not path.exists():
        return {}
    try:
        document = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as error:
        raise InputFileError(path, f"cannot be read ({error.strerror})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputFileError(path, f"not valid JSON ({type(error).__name__})") from None
    if not isinstance(document, dict):
        raise InputFileError(path, "not a JSON object")
    return document


def inside(root: Path, path: Path) -> Path:
    """`path`, after checking it resolves inside `root` (a written file never lands elsewhere,
    whatever a name read from a file says)."""
    if not path.resolve().is_relative_to(root.resolve()):
        raise InputFileError(path, f"would be written outside {root}")
    return path


def package_versions() -> dict[str, str]:
    """Versions of Python and of every package that can change a result."""
    found = {"python": platform.python_version()}
    for name in (
        "v2v-sim",
        "eclipse-sumo",
        "sumo-data",
        "libsumo",
        "sumolib",
        "numpy",
        "pandas",
        "pyarrow",
        "matplotlib",
    ):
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
