"""A sweep <name>_its_g5 beside its twin <name> on the ideal link: how each headline answer changes
from one channel to the other, one sentence each."""

from __future__ import annotations

from analysis.paired import (
    mcnemar_exact,
)
from analysis.report import (
    Para,
    Section,
    SweepData,
    finished_runs,
    md_unescape,
)
from scenarios.density.report.channel import FLOW, PENETRATION, is_channel_sweep
from scenarios.density.report.comparisons import COMPARISONS, Comparison
from scenarios.density.report.pairing import is_resolved, matched_runs, paired_cells
from scenarios.density.report.text import p_text, pp

TWIN_SUFFIX = "_its_g5"
"""A sweep named <name>_its_g5 is <name> again on the its_g5 channel (same grid and seeds)."""


def _answer(sweep: SweepData, c: Comparison) -> tuple[str, bool] | None:
    """One comparison's pooled paired answer in a sweep: its text (the difference per paired unit,
    the discordant pairs, McNemar's p) and whether it is resolved (density.report.is_resolved);
    None where it cannot pair (a strategy missing, no event tables, no trials)."""

    ok = finished_runs(sweep.summary)
    if c.a not in set(ok["strategy"]) or c.b not in set(ok["strategy"]):
        return None
    matched = matched_runs(sweep, ok, c.a, c.b)
    if matched is None or matched.empty:
        return None
    groups = [k for k in (PENETRATION, FLOW, "speed_mph") if k in matched]
    _, _, pooled = paired_cells(sweep, c, matched, groups, None)
    pairs, exact = pooled.pairs, pooled.exact
    if pairs is None:
        return None
    resolved = is_resolved(pairs, exact, matched["seed"])
    if exact is None:
        text = f"no difference ({pairs.n} paired units, none discordant)"
    else:
        text = (
            f"{pp(exact.difference, 2)} points per paired unit ({pairs.b} / {pairs.c} discordant of"
            f" {pairs.n}, exact McNemar p {p_text(mcnemar_exact(pairs.b, pairs.c), '= ')})"
        )
    return text + (", resolved" if resolved else ", not resolved"), resolved


def twin_sentences(ideal: SweepData, twin: SweepData) -> list[str]:
    """One sentence per comparison both sweeps answer: how its paired answer changes from the ideal
    link (`ideal`) to its_g5 (`twin`)."""

    sentences = []
    for c in COMPARISONS:
        left, right = _answer(ideal, c), _answer(twin, c)
        if left is None or right is None:
            continue
        change = (
            "the same verdict on both channels"
            if left[1] == right[1]
            else ("resolved on the ideal link only" if left[1] else "resolved on its_g5 only")
        )
        sentences.append(
            f"{twin.name} against {ideal.name}, {c.what}, `{c.a}` minus `{c.b}`: on the ideal link {left[0]};"
            f" on its_g5 {right[0]}: {change}."
        )
    return sentences


def twin_sections(sweeps: list[SweepData]) -> list[Section]:
    """A section per sweep <name>_its_g5 whose twin <name> (not on its_g5) is in the report: the
    findings of the two channels side by side."""
    by_name = {md_unescape(s.name): s for s in sweeps}  # names are Markdown-escaped for the text
    sections = []
    for twin in sweeps:
        name = md_unescape(twin.name)
        if not name.endswith(TWIN_SUFFIX) or not is_channel_sweep(twin):
            continue
        ideal = by_name.get(name.removesuffix(TWIN_SUFFIX))
        if ideal is None or is_channel_sweep(ideal):
            continue
        section = Section(f"{twin.name} against {ideal.name}: the same runs on its_g5 and on the ideal link")
        sentences = twin_sentences(ideal, twin)
        section.headlines += sentences
        section.blocks.append(
            Para(
                "The same runs (seeds, traffic, pedestrians) on both channels; each comparison's answer on"
                " the two, one sentence each, is under Findings."
            )
            if sentences
            else Para("No comparison pairs on both channels (a strategy or the runs' event tables missing).")
        )
        sections.append(section)
    return sections
