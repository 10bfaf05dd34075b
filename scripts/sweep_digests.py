"""Digests of the shipped sweeps' results on a sample of their runs, to show that a change moves no
result (issue 27: a faster controller must give every shipped sweep's numbers bit for bit).

For each shipped sweep (or those named) it runs `--runs` of its configurations spread over the grid
(the first, the last and evenly between), in this process, and writes one JSON object per sweep:
the run ids, and SHA-256 digests of the summary rows and of the series (the paper's per-step
series, the density and sumocfg families' event tables), each as pandas writes it to CSV (every
float in its shortest round-trip form, so equal digests mean equal values).

    python scripts/sweep_digests.py before.json             # on the old commit's checkout
    python scripts/sweep_digests.py after.json              # on the new one
    python scripts/sweep_digests.py --compare before.json after.json   # exit 1 if any differs

Run it from the checkout to digest (its packages come first on the path). `real_city` is left out
unless named: one of its runs takes about 45 minutes; `examples/fokr.toml` on its first 120 s
stands in for the sumocfg family.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - types only
    import pandas as pd

SLOW = ("real_city",)


def _digest(frames: list[pd.DataFrame]) -> str:
    sha = hashlib.sha256()
    for frame in frames:
        sha.update(frame.to_csv(index=False).encode())
    return sha.hexdigest()


def _sample(count: int, runs: int) -> list[int]:
    """`runs` indices spread over range(count), first and last included."""
    if count <= runs:
        return list(range(count))
    return sorted({round(k * (count - 1) / (runs - 1)) for k in range(runs)}) if runs > 1 else [0]


def digest_sweep(name: str, runs: int) -> dict[str, object]:
    """Run the sample of the sweep `name` and digest its results."""
    import pandas as pd

    import scenarios
    from scenarios.sweeps.spec import resolve_sweep

    configs = resolve_sweep(name).configs()
    rows, series, ids = [], [], []
    for index in _sample(len(configs), runs):
        result = scenarios.run(configs[index])
        ids.append(result.run_id)
        rows.append(result.summary)
        series.append(result.series)
    return {
        "runs": ids,
        "summary_sha256": _digest([pd.DataFrame(rows)]),
        "series_sha256": _digest(series),
    }


def digest_fokr(root: Path) -> dict[str, object]:
    """examples/fokr.toml on 120 s of SUMO's own demo (the sumocfg family), without the SUMO-alone
    baseline run."""
    import pandas as pd

    import scenarios
    from scenarios.config import apply_overrides, load_config

    config = apply_overrides(
        load_config(root / "examples" / "fokr.toml"),
        {"sumocfg": {"begin_s": 54120.0, "warmup_s": 0.0, "end_s": 54240.0, "time_loss_baseline": False}},
    )
    result = scenarios.run(config)
    return {
        "runs": [result.run_id],
        "summary_sha256": _digest([pd.DataFrame([result.summary])]),
        "series_sha256": _digest([result.series]),
    }


def _load(path: Path) -> dict[str, dict[str, object]]:
    """A digest file: what this script writes, or the same under "digests" (docs/sweep_digests.json,
    which also names its commits). Exits 2 with one line if it is neither."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        print(f"error: {path}: not a readable JSON file ({error})", file=sys.stderr)
        raise SystemExit(2) from None
    if isinstance(data, dict) and isinstance(data.get("digests"), dict):
        data = data["digests"]
    if not isinstance(data, dict) or not all(
        isinstance(entry, dict) and "summary_sha256" in entry for entry in data.values()
    ):
        print(f"error: {path}: not a digest file (each sweep needs a summary_sha256)", file=sys.stderr)
        raise SystemExit(2)
    return data


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", help="JSON file to write")
    parser.add_argument("names", nargs="*", help="shipped sweeps (default: all but real_city)")
    parser.add_argument("--runs", type=int, default=3, help="runs per sweep (default 3)")
    parser.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"), help="compare two digest files")
    args = parser.parse_args(argv)
    if args.compare:
        before, after = (_load(Path(p)) for p in args.compare)
        differing = [name for name in before if before[name] != after.get(name)]
        for name in before:
            verdict = "DIFFERS" if name in differing else "same   "
            print(f"{verdict} {name} {before[name]['summary_sha256'][:16]}")
        return 1 if differing or set(after) != set(before) else 0
    if not args.out:
        parser.error("give the JSON file to write, or --compare BEFORE AFTER")
    sys.path.insert(0, str(Path.cwd()))  # the checkout run from, before any installed copy
    import scenarios
    from scenarios.sweeps.spec import builtin_sweeps

    root = Path(scenarios.__file__).resolve().parent.parent
    names = args.names or [name for name in builtin_sweeps() if name not in SLOW]
    result: dict[str, object] = {}
    for name in names:
        started = time.process_time()
        result[name] = digest_sweep(name, args.runs)
        print(f"{name}: {time.process_time() - started:.0f} CPU s", file=sys.stderr, flush=True)
    if not args.names:
        result["fokr (examples/fokr.toml, 120 s)"] = digest_fokr(root)
    Path(args.out).write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
