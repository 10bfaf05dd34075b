"""Number lists on the command line (scenarios.cli.ranges): each malformed range names its reason."""

from __future__ import annotations

import pytest

from scenarios.cli.ranges import parse_values
from v2v_controller.validation import ConfigError


def test_ranges_and_lists() -> None:
    assert parse_values("10:30:10", "--x", "values", "units", 100) == [10.0, 20.0, 30.0]
    assert parse_values("0.1:0.3:0.1", "--x", "values", "units", 100) == [0.1, 0.2, 0.3]
    assert parse_values("5, 7,9", "--x", "values", "units", 100) == [5.0, 7.0, 9.0]
    assert parse_values("", "--x", "values", "units", 100) == []


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("a:b", "must be start:stop:step or a comma-separated list of units"),
        ("1:2", "must be start:stop:step or a comma-separated list of units"),
        ("10:5:1", "needs finite start <= stop and step > 0"),  # was swallowed by the usage line
        ("0:10:0", "needs finite start <= stop and step > 0"),
        ("0:inf:1", "needs finite start <= stop and step > 0"),
        ("0:1000:1", "lists 1,001 values, more than 100"),
        ("1,x", "must be start:stop:step or a comma-separated list of units"),
    ],
)
def test_each_malformed_range_names_its_reason(text: str, reason: str) -> None:
    with pytest.raises(ConfigError, match="--x") as raised:
        parse_values(text, "--x", "values", "units", 100)
    assert reason in str(raised.value)
