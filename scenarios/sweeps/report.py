"""The report of one or more sweep folders, each sweep analysed by its scenario family.

analysis.report renders and aggregates without knowing any family; this module hands it each
family's section (ScenarioFamily.report_section) and writes the family's own outputs into a
sweep's folder (ScenarioFamily.figures: the paper family's Table 2 and figures).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from analysis.io import SUMMARY_FILE, read_manifest, read_summary
from analysis.report import Section, SweepData, find_sweeps, generic_section, scenario_of, write_report
from scenarios.families import FAMILIES


def section_for(sweep: SweepData, figures: Path) -> Section:
    """The sweep's section by its family's analysis (a folder of an unknown family: its table)."""
    family = FAMILIES.get(sweep.scenario)
    return family.report_section(sweep, figures) if family is not None else generic_section(sweep)


def across(sweeps: list[SweepData], figures: Path) -> list[Section]:
    """Each family's sections over several of its sweeps (ScenarioFamily.across_sections)."""
    sections: list[Section] = []
    for name, family in FAMILIES.items():
        own = [s for s in sweeps if s.scenario == name]
        if own:
            sections += family.across_sections(own, figures)
    return sections


def family_outputs(out_dir: Path) -> list[Path]:
    """What the folder's family writes into it besides the report (none for most families)."""
    family = FAMILIES.get(scenario_of(read_manifest(out_dir), read_summary(out_dir)))
    return family.figures(out_dir) if family is not None else []


def report(root: Path, progress: Callable[[str], None] | None = None, *, outputs: bool = True) -> list[Path]:
    """Write root/report.md and report.html (and, if root is one sweep's folder and `outputs`, its
    family's own outputs first); return the paths written. FileNotFoundError when root holds no
    sweep output."""
    if not find_sweeps(root):
        raise FileNotFoundError(f"{root} holds no summary.csv, neither itself nor in a subfolder")
    written = family_outputs(root) if outputs and (root / SUMMARY_FILE).is_file() else []
    return written + write_report(root, section_for, progress, across=across)
