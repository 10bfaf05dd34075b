"""The density report's headline questions, as data: strategy a against strategy b on a pooled
rate, and how the event rows pair up between them on shared seeds. A new question is one line of
COMPARISONS."""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import pandas as pd


class PairRule(NamedTuple):
    """How one kind of event row pairs up between two strategies' runs of one seed: `unit` names
    a row's matched unit in the text; `units(rows)` gives its key columns "av" and "unit", the
    boolean "hit" and optionally "trial" (units that are trials on neither side are dropped), or
    None if the rows cannot pair (a row naming no AV or other party, or tables
    written before the column the hit is read from)."""

    kind: str
    unit: str
    units: Callable[[pd.DataFrame], pd.DataFrame | None]


def _encounter_units(rows: pd.DataFrame) -> pd.DataFrame | None:
    if rows["av_id"].isna().any() or rows["other_id"].isna().any():
        return None
    return pd.DataFrame({"av": rows["av_id"].to_numpy(dtype=object),
                         "unit": rows["other_id"].to_numpy(dtype=object),
                         "hit": rows["collision_s"].notna().to_numpy()})  # fmt: skip


def _episode_units(rows: pd.DataFrame) -> pd.DataFrame | None:
    """A braking AV's episodes in order: its k-th under one strategy pairs with its k-th under the
    other (the two strategies see the same pedestrians at the same times; the follower may differ
    once the braking differs, so it is not part of the key). Every episode keeps its place in the
    order, followed or not, so one followed on one side only does not shift the rest; a unit is a
    trial if it was followed on either side (`trial`)."""
    if "rear_end_conflict" not in rows or rows["av_id"].isna().any():
        return None
    ordered = rows.sort_values("t_s", kind="stable")
    return pd.DataFrame({"av": ordered["av_id"].to_numpy(dtype=object),
                         "unit": ordered.groupby("av_id").cumcount().to_numpy(),
                         "hit": ordered["rear_end_conflict"].astype(bool).to_numpy(),
                         "trial": (ordered["samples"].astype(float) > 0).to_numpy()})  # fmt: skip


ENCOUNTER_PAIRS = PairRule("encounter", "planned pedestrian and AV", _encounter_units)


EPISODE_PAIRS = PairRule("episode", "braking AV and its k-th braking episode", _episode_units)


class Comparison(NamedTuple):
    """Strategy `a` against `b` on the pooled rate events / trials, speed by speed; `braking`: the
    two differ in their braking law, so their braking AVs' peak decelerations are compared too;
    `pairs`: how the event rows pair up between the strategies (in the runs of one seed) for the
    exact McNemar test and the valid paired interval, or None."""

    a: str
    b: str
    events: str
    trials: str
    what: str
    braking: bool = False
    pairs: PairRule | None = None
    trials_noun: str = "encounters"
    verb: str = "collided"


COMPARISONS: tuple[Comparison, ...] = (
    Comparison(
        "v2v", "no_v2v", "collisions", "encounters", "Random traffic, AV-pedestrian collisions per encounter",
        pairs=ENCOUNTER_PAIRS,
    ),
    Comparison(
        "v2v", "v2v_full_brake", "rear_end_conflicts", "followed_episodes",
        "Does proportional braking lower the risk behind? Rear-end conflicts per followed braking episode",
        braking=True, pairs=EPISODE_PAIRS, trials_noun="followed episodes", verb="had a rear-end conflict",
    ),
)  # fmt: skip
"""The strategy section's headline comparisons, as data: a new one is one line."""
