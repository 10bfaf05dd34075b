"""Figures' scales: a rare rate gets a scale of its own, not one sized for rates near 1."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from analysis import plots


def _ylim(monkeypatch: pytest.MonkeyPatch, table: pd.DataFrame) -> tuple[float, float]:
    seen = {}

    def keep(figure, path: Path) -> Path:
        seen["ylim"] = figure.axes[0].get_ylim()
        return path

    monkeypatch.setattr(plots, "_save", keep)
    plots.rate_lines(table, "x", "rate", "series", Path("unused.png"), x_label="x", y_label="y", title="t")
    return seen["ylim"]


def _table(rates: list[float], highs: list[float]) -> pd.DataFrame:
    return pd.DataFrame(
        {"x": [0.25, 1.0], "series": ["a", "a"], "rate": rates, "rate_low": [0.0, 0.0], "rate_high": highs}
    )


def test_a_rare_rate_is_drawn_on_its_own_scale(monkeypatch) -> None:
    # Highest band end 0.015: top 1.1 x 0.015, and a margin below 0 of 3 % of that.
    low, high = _ylim(monkeypatch, _table([0.012, 0.010], [0.015, 0.013]))
    assert high == pytest.approx(0.0165) and low == pytest.approx(-0.03 * 0.0165)


def test_a_large_rate_keeps_the_whole_unit_scale(monkeypatch) -> None:
    assert _ylim(monkeypatch, _table([0.6, 0.4], [0.7, 0.5])) == pytest.approx((-0.03, 1.03))
