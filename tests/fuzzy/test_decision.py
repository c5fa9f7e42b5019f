"""Decision validation and the command rates (fuzzy/decision.py)."""

from __future__ import annotations

import pytest

from fuzzy import CommandRates, Decision


def test_continuous_decision_has_no_letter() -> None:
    d = Decision(None, 0.25, -0.5)
    assert d.command is None


@pytest.mark.parametrize(
    ("cmd", "left", "right", "match"),
    [
        ("X", 0, 0, "command"),
        ("F", 1.2, 0, "left_rate"),
        ("F", 0, -1.01, "right_rate"),
        (None, float("nan"), 0, "left_rate"),
    ],
)
def test_bad_decisions(cmd: str | None, left: float, right: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Decision(cmd, left, right)  # type: ignore[arg-type]


def test_rates_are_documented_directions() -> None:
    r = CommandRates()
    assert r.F[0] > 0 and r.F[1] > 0  # forward
    assert r.B[0] < 0 and r.B[1] < 0  # back
    assert r.L[0] < r.L[1]  # left turn: right wheel faster
    assert r.R[0] > r.R[1]
    assert r.S == (0.0, 0.0)
    assert r.P[0] == -r.P[1] != 0  # spin in place


def test_bad_rates() -> None:
    with pytest.raises(ValueError, match=r"CommandRates\.F"):
        CommandRates(F=(1.5, 0.0))
