"""The `sumo` marker is on every test module that starts SUMO, so `pytest -m "not sumo"` is the
fast pure suite: a module that names an entry point into SUMO must carry the mark."""

from __future__ import annotations

import re
from pathlib import Path

SUMO_ENTRY_POINTS = re.compile(
    r"run_paper_scene|run_density|run_many|run_crowd|run_bench|execute_run|build_network|SumoSession"
    # scenarios.cli, but not its pure parts (ranges, channel, parsing)
    r"|read_geometry|scenarios\.cli(?!\.(?:ranges|channel|parsing)\b)|subprocess"
)


def test_every_module_that_starts_sumo_is_marked() -> None:
    unmarked = []
    for path in sorted(Path(__file__).parent.glob("test_*.py")):
        text = path.read_text()
        starts_sumo = path.name != "test_markers.py" and SUMO_ENTRY_POINTS.search(text)
        if starts_sumo and "pytestmark = pytest.mark.sumo" not in text:
            unmarked.append(path.name)
    assert unmarked == []
