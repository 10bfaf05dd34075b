"""docs/configuration.md, generated from the configuration's dataclasses: every table, every key
with its type and default, and each table's own account of its defaults' sources (its docstring).

`python -m scenarios.docgen.configuration` rewrites the file; a test checks it is current.
"""

from __future__ import annotations

import dataclasses
import inspect
import sys
from pathlib import Path

from scenarios.config import from_dict, known_tables
from scenarios.families import FAMILIES
from scenarios.run_config import _toml_value, is_tables, table_entry_toml

DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"


def _type_name(annotation: object) -> str:
    text = getattr(annotation, "__name__", None) or str(annotation)
    return text.replace("typing.", "")


def render() -> str:
    """The text of docs/configuration.md."""
    defaults = from_dict({}).to_dict()
    for family in FAMILIES.values():  # each family's own tables at their defaults
        held = from_dict({"run": {"scenario": family.name}}).to_dict()
        defaults.update((name, held[name]) for name in family.tables)
    out = [
        "# Configuration: every table, key, default and its source",
        "",
        "Generated from the dataclasses by `python -m scenarios.docgen.configuration`"
        " (a test keeps it current).",
        "A `--config` file holds any of these tables; a key left out keeps its default;",
        "`v2v-sim config show` prints a resolved configuration in this form.",
        "",
    ]
    for table, cls in known_tables().items():
        hints = cls.__annotations__
        out += [f"## [{table}]", "", "| key | type | default |", "|---|---|---|"]
        for item in dataclasses.fields(cls):
            if not item.init:
                continue
            value = defaults[table][item.name]
            shown = "unset" if value is None else _toml_value(value) if not is_tables(value) else "see below"
            out.append(f"| `{item.name}` | `{_type_name(hints.get(item.name, ''))}` | `{shown}` |")
        out += ["", inspect.cleandoc(cls.__doc__ or ""), ""]
        for key, value in defaults[table].items():
            if is_tables(value):
                out += [f"Default `{key}`:", "", "```toml"]
                for entry in value:
                    out += table_entry_toml(table, key, entry)
                out += ["```", ""]
    return "\n".join(out).rstrip() + "\n"


if __name__ == "__main__":
    DOC_PATH.write_text(render())
    print(f"wrote {DOC_PATH}", file=sys.stderr)
