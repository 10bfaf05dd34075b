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


def test_figure7_plots_no_value_where_there_is_no_ttc() -> None:
    """A strategy with no valid TTC (10000 s, NO_TTC_S) at most steps: its top line has gaps there,
    so the valid TTCs (a few seconds) set the scale."""
    import numpy as np

    from v2v_controller.ttc import NO_TTC_S

    t = np.arange(0.0, 10.0, 0.02)
    ttc = np.where((t > 6.0) & (t < 8.0), 3.0 - 0.2 * (t - 6.0), NO_TTC_S)
    series = pd.DataFrame({"t_s": t, "ttc_s": ttc, "contact": False})
    figure = plots.figure7_figure({"v2v": series, "no_v2v": series}, 45.0)
    top = figure.axes[0]
    drawn = np.concatenate([np.asarray(line.get_ydata(), dtype=float) for line in top.lines])
    assert np.nanmax(drawn) <= 3.0 and top.get_ylim()[1] < 10.0
    line = np.asarray(top.lines[0].get_ydata(), dtype=float)
    assert np.isnan(line[ttc >= NO_TTC_S]).all() and np.isfinite(line[ttc < NO_TTC_S]).all()
