"""Writes each family's measures table into its document (ScenarioFamily.measures_doc) from its
declarations: `python -m scenarios.docgen.measures`. A test holds the documents current."""

from __future__ import annotations

from pathlib import Path

from analysis.metrics import with_table
from scenarios.families import FAMILIES

ROOT = Path(__file__).resolve().parents[2]


def rendered() -> dict[Path, str]:
    """Each family document as it should read (documents shared by families get every table)."""
    texts: dict[Path, str] = {}
    for family in FAMILIES.values():
        if family.measures_doc is None:
            continue
        path = ROOT / family.measures_doc
        texts[path] = with_table(texts.get(path) or path.read_text(), family.name, family.metrics)
    return texts


if __name__ == "__main__":  # pragma: no cover - a maintainer's command
    for path, text in rendered().items():
        path.write_text(text)
        print(f"wrote {path}")
