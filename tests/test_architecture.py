"""The layers, read from the source: which package may import which, and no import cycle.

v2v_controller (the pure core) imports nothing of ours but itself; sumo_net builds networks with
the core's validation and units, and imports nothing above it; analysis (aggregation, plots, reports)
imports no scenario code; scenarios (families, runs, sweeps, CLI) may import all of them. Every
import counts, in both checks: those inside functions (deferred only to keep start-up light) and
those for type checking. A registry sits above what it lists, and a configuration below what reads
it, so no import, deferred or not, goes round in a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("v2v_controller", "sumo_net", "analysis", "scenarios")
ALLOWED: dict[str, set[str]] = {
    "v2v_controller": {"v2v_controller"},
    "sumo_net": {"sumo_net", "v2v_controller"},
    "analysis": {"analysis", "v2v_controller", "sumo_net"},
    "scenarios": set(PACKAGES),
}


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


def _imports(path: Path, module_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    nodes = []
    if module_level_only:
        # Top-level statements only, `if TYPE_CHECKING:` included: a circle of type imports is a
        # circle of concepts (analysis.aggregate and analysis.metrics were one).
        for node in tree.body:
            nodes.extend(ast.walk(node) if not isinstance(node, ast.FunctionDef | ast.ClassDef) else ())
    else:
        nodes = list(ast.walk(tree))
    names = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return {n for n in names if n.split(".")[0] in PACKAGES}


def test_each_layer_imports_only_what_is_below_it() -> None:
    wrong = []
    for module, path in _modules().items():
        layer = module.split(".")[0]
        for imported in _imports(path, module_level_only=False):
            if imported.split(".")[0] not in ALLOWED[layer]:
                wrong.append(f"{module} imports {imported}")
    assert not wrong, "\n".join(wrong)


def test_there_is_no_import_cycle() -> None:
    modules = _modules()
    graph = {
        module: {m for m in _imports(path, module_level_only=False) if m in modules and m != module}
        for module, path in modules.items()
    }
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, trail: list[str]) -> bool:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle.extend([*trail, node, nxt])
                return True
            if nxt not in state and visit(nxt, [*trail, node]):
                return True
        state[node] = 2
        return False

    for module in sorted(graph):
        if module not in state and visit(module, []):
            break
    assert not cycle, " -> ".join(cycle)


def test_the_checker_sees_a_planted_wrong_import(tmp_path) -> None:
    planted = tmp_path / "planted.py"
    planted.write_text("def f():\n    from scenarios.config import RunConfig\n")
    assert "scenarios.config" in _imports(planted, module_level_only=False)


def test_the_cycle_check_counts_type_only_imports(tmp_path) -> None:
    planted = tmp_path / "typed.py"
    planted.write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from analysis.metrics import Metric\n"
    )
    assert "analysis.metrics" in _imports(planted, module_level_only=True)


def test_the_readme_lists_every_room_of_scenarios() -> None:
    # A newcomer must be able to tell the SUMO boundary from the sweep machinery from the command
    # line: every folder and every top-floor module of scenarios/ is named in README's layers.
    readme = (ROOT / "README.md").read_text()
    layers = readme[readme.index("## How it is built") :].split("\n## ", 1)[0]
    rooms = sorted(
        p.name + ("/" if p.is_dir() else "")
        for p in (ROOT / "scenarios").iterdir()
        if (p.is_dir() and (p / "__init__.py").is_file())
        or (p.suffix == ".py" and not p.name.startswith("__"))
    )
    missing = [room for room in rooms if f"`{room}`" not in layers]
    assert not missing, f"README's layers section does not name: {', '.join(missing)}"
