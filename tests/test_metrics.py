"""Declared measures (analysis.metrics): their aggregation on planted values, their validation,
and the documentation table generated from the density family's declarations."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest

from analysis.metrics import Metric, aggregate, columns, with_table
from scenarios.density import measures

ROOT = Path(__file__).resolve().parents[1]


def test_a_mean_a_count_and_a_pooled_rate_aggregate_to_their_known_answers() -> None:
    runs = pd.DataFrame(
        {"speed_mph": [30.0] * 3, "strategy": ["v2v"] * 3, "gap_m": [1.0, 2.0, 3.0],
         "lead_s": [-1.0, -1.0, -1.3], "hits": [1, 2, 0], "tries": [10, 10, 10], "error": ["", "", ""]}
    )  # fmt: skip
    declared = (
        Metric("gap_m", "m", "mean", "a gap"),
        Metric("lead_s", "s", "mean", "a lead", signed=True),
        Metric("hits", "1", "count", "hits"),
        Metric("hit_rate", "1", "rate", "hits per try", "hits", "tries", column=False),
        Metric("tries", "1", "none", "tries"),
    )
    row = aggregate(runs, ["speed_mph", "strategy"], declared).iloc[0]
    # Mean 2, t(0.975, 2) = 4.303, s = 1: 2 -+ 4.303 / sqrt(3), the low end cut off at 0 (a gap).
    assert row["gap_m_mean"] == 2.0 and row["gap_m_low"] == 0.0
    assert row["gap_m_high"] == pytest.approx(2.0 + 4.3027 / math.sqrt(3), abs=1e-3)
    assert row["lead_s_low"] < -1.0  # signed: not cut off at 0
    assert row["hit_rate"] == pytest.approx(0.1) and (row["hit_rate_events"], row["hit_rate_trials"]) == (
        3,
        30,
    )
    assert row["hits_mean"] == 1.0 and row["hits_low"] >= 0.0
    assert "tries_mean" not in row  # a per-run quantity is not aggregated
    assert columns(declared) == ("gap_m", "lead_s", "hits", "tries")


def test_a_metric_names_its_mistake() -> None:
    with pytest.raises(ValueError, match="aggregation"):
        Metric("x", "1", "median", "x")
    with pytest.raises(ValueError, match="events and trials"):
        Metric("x_rate", "1", "rate", "x")


def test_each_familys_measures_table_is_generated_from_its_declarations() -> None:
    from scenarios.docgen.measures import rendered
    from scenarios.families import FAMILIES

    texts = rendered()
    assert len(texts) == len(
        FAMILIES
    )  # one document each: docs/model.md, traffic-experiments.md, real-scenarios.md
    for path, text in texts.items():
        assert path.read_text() == text, "run: python -m scenarios.docgen.measures"
    for family in FAMILIES.values():
        assert all(f"`{m.name}`" in texts[ROOT / family.measures_doc] for m in family.metrics)


def test_a_document_without_the_markers_is_refused() -> None:
    with pytest.raises(ValueError, match="measures of toy"):
        with_table("no markers here", "toy", ())


def test_the_density_columns_follow_from_the_declarations() -> None:
    assert measures.all_columns()[: len(measures.IDENTITY)] == measures.IDENTITY
    assert measures.all_columns()[-1] == "error"
    assert len(set(measures.all_columns())) == len(measures.all_columns())


def test_aggregated_tables_list_strategies_in_the_registrys_order() -> None:
    from v2v_controller.strategy import uses_v2v

    names = ["v2v_full_brake", "zzz_other", "no_v2v", "v2v", "aaa_other"]
    runs = pd.DataFrame({"speed_mph": [30.0] * 5, "strategy": names, "hits": [0] * 5, "error": [""] * 5})
    table = aggregate(runs, ["speed_mph", "strategy"], (Metric("hits", "1", "count", "hits"),))
    assert list(table["strategy"]) == ["no_v2v", "v2v", "v2v_full_brake", "aaa_other", "zzz_other"]
    assert [uses_v2v(n) for n in ("no_v2v", "v2v", "v2v_full_brake", "zzz_other")] == [
        False,
        True,
        True,
        False,
    ]
