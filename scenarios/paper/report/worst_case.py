"""The worst valid placement of the scene, searched (not assumed), with and without braking."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from analysis import plots
from analysis.report import (
    Image,
    Para,
    Section,
    SweepData,
    Table,
    failed_note,
    finished_runs,
    num,
    span_text,
    speeds_text,
    value_text,
)
from scenarios.paper.report.warning_map import full_braking_line, paper_points
from v2v_controller.units import MPH_TO_MPS, PED_WIDTH_M

BRAKING_KEY = "braking.enabled"
"""A sweep that runs each placement with the AV's braking off too is a worst-case search: the
braking-off run checks that an unbraked AV strikes the pedestrian there with its front."""


FRONT_STRIKE_SLACK_S = 0.02
"""A front strike: the braking-off run's first contact no later than the strike time plus the time
the front bumper takes to pass the pedestrian's half body along the road (its width: it walks
across) and one step. Later, the pedestrian walked into the AV's side or rear: no strike by the
unbraked AV's front, and no valid placement."""


def worst_rows(sweep: SweepData) -> tuple[pd.DataFrame, list[str]]:
    """Per speed and placement (every swept key but speed, strategy and braking): whether the
    unbraked AV struck, the AV's own warning without V2V, and both strategies' outcomes."""
    ok = finished_runs(sweep.summary)
    keys = [k for k in sweep.grid if k not in ("speed_mph", "strategy", BRAKING_KEY)]
    point = ["speed_mph", *keys]
    braking = ok[BRAKING_KEY].astype(bool)
    unbraked = ok[~braking]
    front_by_s = (
        unbraked["strike_time_s"]
        + PED_WIDTH_M / 2.0 / (unbraked["speed_mph"].astype(float) * MPH_TO_MPS)
        + FRONT_STRIKE_SLACK_S
    )
    unbraked = unbraked.assign(
        struck=unbraked["collision"].astype(bool) & (unbraked["collision_time_s"] <= front_by_s + 1e-9)
    )[[*point, "struck"]]
    own = ok[braking & (ok["strategy"] == "no_v2v")]
    v2v = ok[braking & (ok["strategy"] == "v2v")]
    own = own.assign(warning_s=own["strike_time_s"] - own["detected_time_s"])[
        [*point, "warning_s", "collision", "impact_speed_mps", "detected_time_s"]
    ]
    both = own.merge(unbraked, on=point).merge(
        v2v[[*point, "collision", "first_ttc_s", "detected_time_s", "max_pressure_bar"]], on=point,
        how="left", suffixes=("", "_v2v"),
    )  # fmt: skip
    both["lead_s"] = both["detected_time_s"] - both["detected_time_s_v2v"]
    return both.sort_values(point, kind="mergesort").reset_index(drop=True), keys


def _placement(row: pd.Series, keys: list[str]) -> str:
    return ", ".join(f"{k.split('.', 1)[1]} {value_text(row[k])}" for k in keys)


def worst_case_section(sweep: SweepData, figures: Path) -> Section:
    """The worst-case search: per speed, among the searched placements where an unbraked AV strikes
    the pedestrian, the one that leaves the AV's own sensor the least warning, and what each
    strategy does there; drawn on the warning-time map of every valid placement."""
    section = Section(sweep.title)
    section.blocks += failed_note(sweep)
    rows, keys = worst_rows(sweep)
    if rows.empty:
        section.blocks.append(Para("No finished runs with all three of no_v2v, v2v and braking off."))
        return section
    valid = rows[rows["struck"].astype(bool)]
    picked = []
    for speed in sorted(rows["speed_mph"].unique()):
        part = valid[valid["speed_mph"] == speed]
        if part.empty:
            continue
        picked.append(part.loc[part["warning_s"].idxmin()])
    worst = pd.DataFrame(picked)
    figure = _worst_map(sweep, valid, worst, figures)
    searched = rows.groupby("speed_mph").size()
    struck = valid.groupby("speed_mph").size()
    own_hits = worst[worst["collision"].astype(bool)]
    v2v_hits = worst[worst["collision_v2v"].astype(bool)]
    section.headlines += [
        f"{sweep.name}, `no_v2v`, paper scene, worst case of {int(searched.max())} placements searched per speed"
        f" (those where an unbraked AV's front strikes: {int(struck.min())}-{int(struck.max())}): the least own warning is "
        + "; ".join(
            f"{r.speed_mph:g} mph {r.warning_s:.2f} s"
            + (f" (a collision at {r.impact_speed_mps:.1f} m/s)" if r.collision else " (no collision)")
            for r in worst.itertuples()
        )
        + f"; collisions at {speeds_text(own_hits['speed_mph'].tolist()) or 'no'} mph.",
        f"{sweep.name}, `v2v`, paper scene, in each speed's worst placement: "
        + (
            "no collision at any speed"
            if v2v_hits.empty
            else f"collisions at {speeds_text(v2v_hits['speed_mph'].tolist())} mph"
        )
        + f"; first valid TTC {span_text(worst['first_ttc_s'].min(), worst['first_ttc_s'].max())}, lead over the"
        f" AV's own sensor {span_text(worst['lead_s'].min(), worst['lead_s'].max())}.",
    ]
    table = pd.DataFrame(
        {
            "speed (mph)": worst["speed_mph"].map(value_text),
            "worst placement": [_placement(r, keys) for _, r in worst.iterrows()],
            "own warning (s)": worst["warning_s"].map(lambda v: num(v)),
            "no-V2V outcome": [
                f"collision, {r.impact_speed_mps:.1f} m/s" if r.collision else "no collision"
                for r in worst.itertuples()
            ],
            "V2V outcome": ["collision" if r.collision_v2v else "no collision" for r in worst.itertuples()],
            "V2V first TTC (s)": worst["first_ttc_s"].map(lambda v: num(v)),
            "V2V lead (s)": worst["lead_s"].map(lambda v: num(v)),
            "placements struck unbraked": [
                f"{int(struck[s])} of {int(searched[s])}" for s in worst["speed_mph"]
            ],
        }
    )
    bounds = []
    for key in keys:
        values = [v for v in sweep.grid[key] if isinstance(v, int | float)]
        if not values:
            continue
        at = sorted({value_text(v) for v in worst[key] if v in (min(values), max(values))})
        if at:
            bounds.append(
                f"`{key}` at {', '.join(at)} (searched {value_text(min(values))} to {value_text(max(values))})"
            )
    section.blocks += [
        Para(
            ("The worst placements sit at the edge of the searched space in " + "; ".join(bounds) + ": a wider"
             " space could leave less warning there; the search supports 'worst' only within these bounds.")
            if bounds else "Every worst placement lies inside the searched space."
        ),
        Image(figure, "Each valid placement's no-V2V run: its speed and the AV's own warning (dot colour: impact speed; ring: no collision); circled: the worst placement per speed; dashed: the warning full braking needs, v/2a; crosses: the paper's PreScan runs at their first TTC."),
        Para(
            "Searched: every combination of "
            + "; ".join(f"`{k}` {', '.join(value_text(v) for v in sweep.grid[k])}" for k in keys)
            + "; a placement counts only if, with the AV's braking off, its front struck the pedestrian"
            " (not the pedestrian walking into its side or rear). The worst value of a dimension is only as"
            " fine as its grid: between two grid values a placement may leave a little less."
        ),
        Table(table),
    ]  # fmt: skip
    return section


def _worst_map(sweep: SweepData, valid: pd.DataFrame, worst: pd.DataFrame, figures: Path) -> Path:
    """The warning-time map of the search's valid placements (no V2V), the worst circled."""

    def points(rows: pd.DataFrame) -> pd.DataFrame:
        collided = rows["collision"].astype(bool)
        return pd.DataFrame(
            {
                "speed_mph": rows["speed_mph"].astype(float),
                "warning_s": rows["warning_s"].astype(float),
                "collision": collided,
                "impact_speed_mps": rows["impact_speed_mps"].astype(float).where(collided, 0.0),
            }
        )

    return plots.warning_map(
        points(valid), full_braking_line(sorted(valid["speed_mph"].unique()), sweep.full_decel_mps2),
        sweep.figure(figures, "worst_map"),
        title="Worst-case search without V2V: each valid placement's own warning and outcome",
        marked=points(worst), paper=paper_points(), marked_label="the worst placement per speed",
    )  # fmt: skip


def applies(sweep: SweepData) -> bool:
    """A placement search run with braking on and off."""
    return BRAKING_KEY in sweep.grid and {True, False} <= set(sweep.grid[BRAKING_KEY])


def section(sweep: SweepData, figures: Path) -> Section:
    return worst_case_section(sweep, figures)
