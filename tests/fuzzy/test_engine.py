"""The inference engine: paths that must agree, broadcasting, weights, NOT, hedges,
chained outputs and the no-rule-fired policies.

Expected values are worked out by hand from the definitions in fuzzy/system.py and
fuzzy/engine.py (Mamdani
inference with the centroid over the output samples; Takagi-Sugeno weighted average).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fuzzy import (
    Conclusion,
    Connective,
    Defuzzifier,
    FuzzySystem,
    InputVariable,
    NoRuleFiredError,
    OutputVariable,
    Proposition,
    Rule,
    RuleBlock,
    Term,
    default_rules_path,
    load,
)
from fuzzy.engine import hedge
from tests.tolerances import FUZZY_EXACT_TOL, FUZZY_PATHS_TOL


def _sampled_only(system: FuzzySystem) -> FuzzySystem:
    """A copy whose plan has the exact centroid shortcut and the scalar path switched off."""
    twin = dataclasses.replace(system)
    plan = twin._plan()
    plan.tables = [None] * len(plan.tables)
    plan.scalar_ok = False
    return twin


def _one_input_system(**output_options: object) -> FuzzySystem:
    x = InputVariable("x", (0, 10), (Term("low", "trimf", (0, 0, 5)), Term("high", "trimf", (5, 10, 10))))
    y = OutputVariable(
        "y",
        (0, 10),
        (Term("small", "trimf", (0, 2, 4)), Term("big", "trimf", (6, 8, 10))),
        **output_options,  # type: ignore[arg-type]
    )
    rules = (
        Rule(Proposition("x", "low"), (Conclusion("y", "small"),)),
        Rule(Proposition("x", "high"), (Conclusion("y", "big"),)),
    )
    return FuzzySystem("one", (x,), (y,), (RuleBlock(rules),))


def test_single_rule_gives_the_term_centroid() -> None:
    s = _one_input_system()
    # x = 0: only 'small' fires fully; its samples are symmetric about 2.
    assert float(s.evaluate(x=0.0)["y"]) == pytest.approx(2.0, abs=FUZZY_EXACT_TOL)
    assert float(s.evaluate(x=10.0)["y"]) == pytest.approx(8.0, abs=FUZZY_EXACT_TOL)
    # x = 2.5: small cut at 0.5 -> still symmetric about 2
    assert float(s.evaluate(x=2.5)["y"]) == pytest.approx(2.0, abs=FUZZY_EXACT_TOL)


def test_default_rule_base_paths_agree() -> None:
    s = load(default_rules_path())
    slow = _sampled_only(load(default_rules_path()))
    rng = np.random.default_rng(4)
    x = rng.uniform(-400, 400, 3000)
    b = rng.uniform(-20, 600, 3000)
    fast = s.evaluate(x_offset_px=x, box_size_px=b)
    ref = slow.evaluate(x_offset_px=x, box_size_px=b)
    for k in fast:
        np.testing.assert_allclose(fast[k], ref[k], atol=FUZZY_PATHS_TOL, rtol=0)
    for i in range(0, 3000, 97):
        point = s.evaluate(x_offset_px=float(x[i]), box_size_px=float(b[i]))
        for k in fast:
            assert float(point[k]) == pytest.approx(float(fast[k][i]), abs=FUZZY_PATHS_TOL)


def test_broadcasting_and_scalars() -> None:
    s = load(default_rules_path())
    x = np.linspace(-320, 320, 4)[:, None]
    b = np.linspace(0, 480, 5)[None, :]
    out = s.evaluate(x_offset_px=x, box_size_px=b)
    assert out["left_rate"].shape == (4, 5)
    assert s.evaluate(x_offset_px=0, box_size_px=100)["left_rate"].shape == ()
    assert float(out["left_rate"][1, 2]) == pytest.approx(
        float(s.evaluate(x_offset_px=float(x[1, 0]), box_size_px=float(b[0, 2]))["left_rate"])
    )
    acts = s.activations(x_offset_px=x, box_size_px=b)
    assert acts.shape == (len(s.rules), 4, 5)
    assert np.all((acts >= 0) & (acts <= 1))


def test_activations_are_products_of_memberships() -> None:
    s = load(default_rules_path())
    acts = s.activations(x_offset_px=-30.0, box_size_px=100.0)
    xin, bin_ = s.inputs
    for k, rule in enumerate(s.rules):
        props = list(rule.propositions())
        mx = float(xin.term(props[0].term).membership(-30.0))
        mb = float(bin_.term(props[1].term).membership(100.0))
        assert float(acts[k]) == pytest.approx(mx * mb, abs=FUZZY_EXACT_TOL)


def test_bad_inputs() -> None:
    s = load(default_rules_path())
    with pytest.raises(ValueError, match="missing input 'box_size_px'"):
        s.evaluate(x_offset_px=1.0)
    with pytest.raises(ValueError, match="no input 'speed'"):
        s.evaluate(x_offset_px=1.0, box_size_px=2.0, speed=3.0)
    with pytest.raises(ValueError, match="do not broadcast"):
        s.evaluate(x_offset_px=np.zeros(3), box_size_px=np.zeros(4))


def test_weights_not_and_or() -> None:
    x = InputVariable("x", (0, 10), (Term("low", "trimf", (0, 0, 10)),))
    z = InputVariable("z", (0, 10), (Term("low", "trimf", (0, 0, 10)),))
    y = OutputVariable(
        "y",
        (0, 1),
        (Term("one", "constant", (1.0,)), Term("zero", "constant", (0.0,))),
        Defuzzifier("wtaver"),
    )
    rules = (
        # strength 0.5 * not(low(x)) = 0.5 * x / 10
        Rule(Proposition("x", "low", ("not",)), (Conclusion("y", "one"),), weight=0.5),
        # strength max(low(x), low(z)) with OR = max
        Rule(
            Connective("or", (Proposition("x", "low"), Proposition("z", "low"))), (Conclusion("y", "zero"),)
        ),
    )
    s = FuzzySystem("w", (x, z), (y,), (RuleBlock(rules),), "sugeno")
    w1 = 0.5 * 0.4  # x = 4: not low = 0.4
    w2 = max(0.6, 0.2)  # low(4) = 0.6, low(8) = 0.2
    assert float(s.evaluate(x=4.0, z=8.0)["y"]) == pytest.approx(w1 / (w1 + w2), abs=FUZZY_EXACT_TOL)
    np.testing.assert_allclose(s.activations(x=4.0, z=8.0), [w1, w2])
    wtsum = dataclasses.replace(s, outputs=(dataclasses.replace(y, defuzzifier=Defuzzifier("wtsum")),))
    assert float(wtsum.evaluate(x=4.0, z=8.0)["y"]) == pytest.approx(w1, abs=FUZZY_EXACT_TOL)


def test_nested_antecedent_and_hedges() -> None:
    x = InputVariable("x", (0, 1), (Term("a", "ramp", (0, 1)),))
    y = OutputVariable(
        "y", (0, 1), (Term("c", "constant", (1.0,)), Term("d", "constant", (0.0,))), Defuzzifier("wtaver")
    )
    nested = Connective(
        "or",
        (
            Connective("and", (Proposition("x", "a", ("very",)), Proposition("x", "a"))),
            Proposition("x", "a", ("not",)),
        ),
    )
    rules = (Rule(nested, (Conclusion("y", "c"),)), Rule(Proposition("x", "a"), (Conclusion("y", "d"),)))
    s = FuzzySystem("n", (x,), (y,), (RuleBlock(rules, conjunction="prod"),), "sugeno")
    a = 0.6
    w1 = max(a * a * a, 1 - a)
    assert float(s.activations(x=a)[0]) == pytest.approx(w1)
    assert float(s.evaluate(x=a)["y"]) == pytest.approx(w1 / (w1 + a))


def test_linear_outputs_and_tsukamoto() -> None:
    x = InputVariable("x", (0, 1), (Term("a", "ramp", (0, 1)), Term("b", "ramp", (1, 0))))
    y = OutputVariable(
        "y",
        (-10, 10),
        (Term("p", "linear", (2.0, 1.0)), Term("q", "linear", (-1.0, 0.0))),
        Defuzzifier("wtaver"),
    )
    z = OutputVariable(
        "z", (0, 1), (Term("up", "ramp", (0, 1)), Term("down", "ramp", (1, 0))), Defuzzifier("wtaver")
    )
    rules = (
        Rule(Proposition("x", "a"), (Conclusion("y", "p"), Conclusion("z", "up"))),
        Rule(Proposition("x", "b"), (Conclusion("y", "q"), Conclusion("z", "down"))),
    )
    s = FuzzySystem("ts", (x,), (y, z), (RuleBlock(rules),), "sugeno")
    out = s.evaluate(x=0.25)
    # weights 0.25 and 0.75; p = 2x + 1 = 1.5, q = -x = -0.25
    assert float(out["y"]) == pytest.approx(0.25 * 1.5 + 0.75 * -0.25)
    # Tsukamoto: up(z) = 0.25 -> z = 0.25; down(z) = 0.75 -> z = 0.25
    assert float(out["z"]) == pytest.approx(0.25)


def test_no_rule_policy_default() -> None:
    s = _one_input_system(default=-1.0)
    x = InputVariable("x", (0, 10), (Term("low", "trimf", (0, 0, 4)),))
    s = dataclasses.replace(s, inputs=(x,), blocks=(RuleBlock((s.blocks[0].rules[0],)),))
    out = s.evaluate(x=np.array([1.0, 6.0]))["y"]
    assert out[0] == pytest.approx(2.0) and out[1] == -1.0
    nan_default = dataclasses.replace(s, outputs=(dataclasses.replace(s.outputs[0], default=math.nan),))
    assert math.isnan(float(nan_default.evaluate(x=6.0)["y"]))


def test_no_rule_policy_hold_and_raise() -> None:
    base = _one_input_system(no_rule="hold", default=5.0)
    x = InputVariable("x", (0, 10), (Term("low", "trimf", (0, 0, 4)), Term("mid", "trimf", (0, 3, 6))))
    rules = (
        Rule(Proposition("x", "low"), (Conclusion("y", "small"),)),
        Rule(Proposition("x", "mid"), (Conclusion("y", "big"),)),
    )
    s = dataclasses.replace(base, inputs=(x,), blocks=(RuleBlock(rules),))
    seq = s.evaluate(x=np.array([8.0, 0.0, 9.0, 3.0, 7.0]))["y"]
    assert seq[0] == 5.0  # nothing held yet: the default
    assert seq[2] == seq[1] and seq[4] == seq[3]  # points of one call form a time sequence
    assert float(s.evaluate(x=9.5)["y"]) == seq[3]  # held across calls
    s.reset()
    assert float(s.evaluate(x=9.5)["y"]) == 5.0
    strict = dataclasses.replace(s, outputs=(dataclasses.replace(s.outputs[0], no_rule="raise"),))
    with pytest.raises(NoRuleFiredError, match="no rule fired for output 'y' at 2 input point"):
        strict.evaluate(x=np.array([8.0, 1.0, 9.0]))


def test_lock_range_clips() -> None:
    x = InputVariable("x", (0, 1), (Term("a", "ramp", (0, 1)),))
    y = OutputVariable(
        "y", (0, 1), (Term("p", "linear", (3.0, 0.0)),), Defuzzifier("wtaver"), lock_range=True
    )
    s = FuzzySystem(
        "l", (x,), (y,), (RuleBlock((Rule(Proposition("x", "a"), (Conclusion("y", "p"),)),)),), "sugeno"
    )
    assert float(s.evaluate(x=0.9)["y"]) == 1.0
    assert float(s.evaluate(x=0.2)["y"]) == pytest.approx(0.6)


def test_chained_output_in_antecedent() -> None:
    x = InputVariable("x", (0, 1), (Term("a", "ramp", (0, 1)),))
    p = OutputVariable("p", (0, 1), (Term("hi", "constant", (1.0,)),), Defuzzifier("wtaver"))
    q = OutputVariable("q", (0, 1), (Term("c", "constant", (0.5,)),), Defuzzifier("wtsum"))
    rules = (
        Rule(Proposition("x", "a"), (Conclusion("p", "hi"),)),
        Rule(Proposition("p", "hi", ("very",)), (Conclusion("q", "c"),)),
    )
    s = FuzzySystem("chain", (x,), (p, q), (RuleBlock(rules),), "sugeno")
    # rule 2 reads the activation of p.hi by rule 1 (0.4), squared by 'very'
    assert float(s.evaluate(x=0.4)["q"]) == pytest.approx(0.5 * 0.16)


def test_system_validation() -> None:
    # The checks across variables and rules (fuzzy/system.py); a class's own: test_model.py.
    x = InputVariable("x", (0, 1), (Term("a", "ramp", (0, 1)),))
    y = OutputVariable("y", (0, 1), (Term("c", "trimf", (0, 0.5, 1)),))
    with pytest.raises(ValueError, match="has no term 'b'"):
        FuzzySystem("v", (x,), (y,), (RuleBlock((Rule(Proposition("x", "b"), (Conclusion("y", "c"),)),)),))
    with pytest.raises(ValueError, match="used twice"):
        FuzzySystem("v", (x, x), (y,), ())


def test_input_lock_range_clips_without_touching_the_callers_array() -> None:
    x = InputVariable("x", (0, 1), (Term("a", "ramp", (0, 1)),), lock_range=True)
    y = OutputVariable("y", (0, 10), (Term("p", "linear", (10.0, 0.0)),), Defuzzifier("wtaver"))
    s = FuzzySystem(
        "c", (x,), (y,), (RuleBlock((Rule(Proposition("x", "a"), (Conclusion("y", "p"),)),)),), "sugeno"
    )
    values = np.array([0.5, 3.0])
    np.testing.assert_allclose(s.evaluate(x=values)["y"], [5.0, 10.0])
    assert values[1] == 3.0
    assert float(s.evaluate(x=3.0)["y"]) == 10.0


def test_hedges() -> None:
    x = np.array([0.25, 0.81])
    np.testing.assert_allclose(hedge("not", x), [0.75, 0.19])
    np.testing.assert_allclose(hedge("very", x), [0.0625, 0.6561])
    np.testing.assert_allclose(hedge("somewhat", x), [0.5, 0.9])
    np.testing.assert_allclose(hedge("extremely", x), [2 * 0.0625, 1 - 2 * 0.19**2])
    np.testing.assert_allclose(hedge("seldom", x), [np.sqrt(0.125), 1 - np.sqrt(0.19 / 2)])
    np.testing.assert_allclose(hedge("any", x), [1.0, 1.0])
