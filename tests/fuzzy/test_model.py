"""The model classes (fuzzy/model.py) check themselves on construction, each naming what is wrong."""

from __future__ import annotations

import pytest

from fuzzy import Conclusion, InputVariable, OutputVariable, Proposition, Rule, RuleBlock, Term
from fuzzy.model import HEDGES, unique_names


def test_variables() -> None:
    with pytest.raises(ValueError, match="range"):
        InputVariable("x", (1, 0), ())
    with pytest.raises(ValueError, match="weighted"):
        OutputVariable("y", (0, 1), (Term("c", "constant", (1,)),))
    with pytest.raises(ValueError, match="aggregation"):
        OutputVariable("y", (0, 1), (), aggregation="avg")
    x = InputVariable("x", [0, 1], [Term("a", "ramp", (0, 1))])  # type: ignore[arg-type]
    assert x.range == (0.0, 1.0) and isinstance(x.terms, tuple) and x.term("a").name == "a"


def test_propositions_rules_and_blocks() -> None:
    assert "very" in HEDGES
    with pytest.raises(ValueError, match="unknown hedge 'really'"):
        Proposition("x", "a", ("really",))
    rule = Rule(Proposition("x", "a", ("very",)), (Conclusion("y", "c"),))
    assert [p.term for p in rule.propositions()] == ["a"]
    with pytest.raises(ValueError, match="unknown conjunction 'avg'"):
        RuleBlock((rule,), conjunction="avg")
    with pytest.raises(ValueError, match="activation_threshold"):
        RuleBlock((rule,), activation_threshold=1.0)


def test_unique_names() -> None:
    unique_names("system", ["a", "b"])
    with pytest.raises(ValueError, match="system: name 'a' is used twice"):
        unique_names("system", ["a", "b", "a"])
