"""scripts/sweep_digests.py: the sample it runs and its comparison of two digest files, on planted
files (equal, one digest changed, not a digest file)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "sweep_digests.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("sweep_digests", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_sample_spreads_over_the_grid_first_and_last_included() -> None:
    sample = _script()._sample
    assert sample(26, 3) == [0, 12, 25]
    assert sample(3774, 3) == [0, 1886, 3773]
    assert sample(2, 3) == [0, 1]
    assert sample(10, 1) == [0]


def test_compare_says_equal_different_and_not_a_digest_file(tmp_path: Path) -> None:
    main = _script().main
    entry = {"runs": ["r1"], "summary_sha256": "a" * 64, "series_sha256": "b" * 64}
    before = tmp_path / "before.json"
    before.write_text(json.dumps({"paper": entry}))
    wrapped = tmp_path / "wrapped.json"  # as docs/sweep_digests.json holds them
    wrapped.write_text(json.dumps({"before_commit": "x", "digests": {"paper": entry}}))
    changed = tmp_path / "changed.json"
    changed.write_text(json.dumps({"paper": {**entry, "series_sha256": "c" * 64}}))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"paper": 1}))
    assert main(["--compare", str(before), str(wrapped)]) == 0
    assert main(["--compare", str(before), str(changed)]) == 1
    with pytest.raises(SystemExit) as error:
        main(["--compare", str(before), str(bad)])
    assert error.value.code == 2


def test_the_published_digests_are_a_digest_file() -> None:
    published = Path(__file__).resolve().parent.parent / "docs" / "sweep_digests.json"
    assert _script().main(["--compare", str(published), str(published)]) == 0
