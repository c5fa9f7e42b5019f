"""scikit-fuzzy ``ControlSystem`` objects brought in by :func:`fuzzy.from_skfuzzy`.

The reference is scikit-fuzzy itself: ``ControlSystemSimulation.compute()`` in its array
mode (``fuzzy.skfuzzy_bridge.simulate``) on a dense grid of the same inputs.  The tipper
is scikit-fuzzy's documented example ("Fuzzy Control Systems: The Tipping Problem",
https://pythonhosted.org/scikit-fuzzy/auto_examples/plot_tipping_problem_newapi.html),
whose page prints 19.847607361963192 for quality 6.5, service 9.8.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from codegen import build_tables, parse_grid
from fuzzy import from_skfuzzy, load
from fuzzy.defuzz import INTEGRAL_METHODS
from fuzzy.io import hand_rules_path
from fuzzy.skfuzzy_bridge import simulate, to_skfuzzy
from fuzzy.skfuzzy_import import ShapeWarning, recognise_term
from tests.tolerances import SKFUZZY_GAUSS_INTERP_TOL, SKFUZZY_IMPORT_REL_TOL

TIPPER_DOC_VALUE = 19.847607361963192  # the documentation page's print(tipping.output['tip'])


def tipper(method: str = "centroid") -> ctrl.ControlSystem:
    """scikit-fuzzy's documented tipping ControlSystem, as the page writes it."""
    quality = ctrl.Antecedent(np.arange(0, 11, 1), "quality")
    service = ctrl.Antecedent(np.arange(0, 11, 1), "service")
    tip = ctrl.Consequent(np.arange(0, 26, 1), "tip", defuzzify_method=method)
    quality.automf(3)
    service.automf(3)
    tip["low"] = fuzz.trimf(tip.universe, [0, 0, 13])
    tip["medium"] = fuzz.trimf(tip.universe, [0, 13, 25])
    tip["high"] = fuzz.trimf(tip.universe, [13, 25, 25])
    rule1 = ctrl.Rule(quality["poor"] | service["poor"], tip["low"])
    rule2 = ctrl.Rule(service["average"], tip["medium"])
    rule3 = ctrl.Rule(service["good"] | quality["good"], tip["high"])
    return ctrl.ControlSystem([rule1, rule2, rule3])


def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(np.linspace(0, 10, n), np.linspace(0, 10, n))


def _max_rel_error(system, cs, name: str, span: float, **inputs: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    ours = system.evaluate(**inputs)[name]
    ref = simulate(cs, **inputs)[name]
    return float(np.max(np.abs(ours - ref)) / span)


def test_tipper_converts_to_its_documented_shapes_and_rules() -> None:
    system = from_skfuzzy(tipper(), name="tipper")
    assert system.input_names == ("quality", "service") and system.output_names == ("tip",)
    q = system.input("quality")
    assert q.range == (0.0, 10.0)
    # automf(3): poor/average/good triangles over the universe (skfuzzy's fuzzyvariable.py)
    assert [(t.name, t.kind, t.params) for t in q.terms] == [
        ("poor", "trimf", (0.0, 0.0, 5.0)),
        ("average", "trimf", (0.0, 5.0, 10.0)),
        ("good", "trimf", (5.0, 10.0, 10.0)),
    ]
    tip = system.output("tip")
    assert [t.params for t in tip.terms] == [(0.0, 0.0, 13.0), (0.0, 13.0, 25.0), (13.0, 25.0, 25.0)]
    assert (tip.defuzzifier.method, tip.defuzzifier.resolution, tip.defuzzifier.sampling) == (
        "centroid",
        26,
        "skfuzzy",
    )
    assert tip.no_rule == "raise"
    (block,) = system.blocks
    assert (block.conjunction, block.disjunction) == ("min", "max")
    first = block.rules[0].antecedent
    assert first.op == "or" and [p.term for p in first.operands] == ["poor", "poor"]  # type: ignore[union-attr]
    assert float(system.evaluate(quality=6.5, service=9.8)["tip"]) == pytest.approx(
        TIPPER_DOC_VALUE, abs=1e-9
    )


def test_tipper_evaluates_as_skfuzzy_compute_on_a_dense_grid() -> None:
    cs = tipper()
    system = from_skfuzzy(cs, name="tipper")
    q, s = _grid(41)
    assert _max_rel_error(system, cs, "tip", 25.0, quality=q, service=s) <= SKFUZZY_IMPORT_REL_TOL


@pytest.mark.parametrize("method", [m for m in INTEGRAL_METHODS if m != "centroid"])
def test_every_skfuzzy_defuzzifier_matches_compute(method: str) -> None:
    # Kept as samples, inputs are interpolated as scikit-fuzzy does to the last bit, which
    # its maxima and bisector need: they test floats for equality.
    cs = tipper(method)
    system = from_skfuzzy(cs, shapes=False)
    assert system.output("tip").defuzzifier.method == method
    assert [t.kind for t in system.input("quality").terms] == ["discrete"] * 3
    q, s = _grid(41)
    assert _max_rel_error(system, cs, "tip", 25.0, quality=q, service=s) <= SKFUZZY_IMPORT_REL_TOL


def _structured() -> ctrl.ControlSystem:
    """NOT, product AND / probabilistic OR, per-conclusion weights, two outputs, trapmf.

    Every output term is concluded somewhere: scikit-fuzzy's array mode fails on one
    that is not.
    """
    x = ctrl.Antecedent(np.linspace(-1, 1, 41), "x")
    y = ctrl.Antecedent(np.linspace(0, 4, 17), "y")
    u = ctrl.Consequent(np.linspace(-2, 2, 81), "u")
    v = ctrl.Consequent(np.linspace(0, 1, 21), "v", defuzzify_method="bisector")
    x["neg"] = fuzz.trapmf(x.universe, [-1, -1, -0.5, 0])
    x["zero"] = fuzz.trimf(x.universe, [-0.5, 0, 0.5])
    x["pos"] = fuzz.trapmf(x.universe, [0, 0.5, 1, 1])
    y.automf(3, names=["low", "mid", "high"])
    u.automf(5, names=["nb", "ns", "z", "ps", "pb"])
    v["off"] = fuzz.trimf(v.universe, [0, 0, 1])
    v["on"] = fuzz.trimf(v.universe, [0, 1, 1])

    def probor(a, b):  # type: ignore[no-untyped-def]
        return a + b - a * b

    kw = {"and_func": np.multiply, "or_func": probor}
    rules = [
        ctrl.Rule(x["neg"] & ~y["high"], (u["nb"] % 0.8, v["on"]), **kw),
        ctrl.Rule(~(x["zero"] | y["low"]), u["z"], **kw),
        ctrl.Rule(x["pos"] & (y["mid"] | y["high"]), (u["pb"], v["off"] % 0.5), **kw),
        ctrl.Rule(x["zero"] & y["low"], (u["ps"] % 0.3), **kw),
        ctrl.Rule(~~x["neg"] | y["low"], v["off"], **kw),
        # x's sets cover its universe: every output has a rule firing everywhere
        ctrl.Rule(x["neg"] | x["zero"] | x["pos"], (u["ns"] % 0.2, v["on"] % 0.1), **kw),
    ]
    return ctrl.ControlSystem(rules)


def test_structure_weights_and_norms_evaluate_as_compute() -> None:
    cs = _structured()
    system = from_skfuzzy(cs, name="structured", shapes=False)  # v is defuzzified by bisector
    assert from_skfuzzy(cs).input("x").terms[0].kind == "trapmf"
    (block,) = system.blocks
    assert (block.conjunction, block.disjunction) == ("prod", "probor")
    # (u nb % 0.8, v on) splits into two rules by weight; ~(a | b) becomes ~a & ~b
    assert [r.weight for r in block.rules[:2]] == [0.8, 1.0]
    demorgan = block.rules[2].antecedent
    assert demorgan.op == "and" and all(p.hedges == ("not",) for p in demorgan.operands)  # type: ignore[union-attr]
    assert block.rules[-3].antecedent.operands[0].hedges == ("not", "not")  # type: ignore[union-attr]
    x, y = np.meshgrid(np.linspace(-1, 1, 23), np.linspace(0, 4, 19))
    assert _max_rel_error(system, cs, "u", 4.0, x=x, y=y) <= SKFUZZY_IMPORT_REL_TOL
    assert _max_rel_error(system, cs, "v", 1.0, x=x, y=y) <= SKFUZZY_IMPORT_REL_TOL


def test_round_trip_to_skfuzzy_keeps_the_outputs() -> None:
    for cs, names, span in ((tipper(), ("tip",), 25.0), (_structured(), ("u", "v"), None)):
        system = from_skfuzzy(cs, shapes=names == ("tip",))
        again = to_skfuzzy(system)
        inputs = (
            dict(zip(("quality", "service"), _grid(21), strict=True))
            if names == ("tip",)
            else dict(
                zip(("x", "y"), np.meshgrid(np.linspace(-1, 1, 17), np.linspace(0, 4, 13)), strict=True)
            )
        )
        ref, back = simulate(cs, **inputs), simulate(again, **inputs)
        for n in names:
            width = span or (system.output(n).range[1] - system.output(n).range[0])
            assert np.max(np.abs(back[n] - ref[n])) / width <= SKFUZZY_IMPORT_REL_TOL, n


def test_curved_shapes_are_recognised_and_odd_ones_kept_piecewise_linear() -> None:
    x = np.linspace(0, 10, 101)
    gauss, ok = recognise_term("g", x, fuzz.gaussmf(x, 4.0, 1.5))
    assert ok and gauss.kind == "gaussmf" and gauss.params == pytest.approx((1.5, 4.0), abs=1e-9)
    bell, ok = recognise_term("b", x, fuzz.gbellmf(x, 2.0, 3.0, 6.0))
    assert ok and bell.kind == "gbellmf" and bell.params == pytest.approx((2.0, 3.0, 6.0), abs=1e-6)
    sig, ok = recognise_term("s", x, fuzz.sigmf(x, 5.0, 2.0))  # skfuzzy (x, centre b, slope c)
    assert ok and sig.kind == "sigmf" and sig.params == pytest.approx((2.0, 5.0), abs=1e-9)
    # A triangle whose peak lies between samples is still a triangle
    tri, ok = recognise_term("t", x, fuzz.trimf(x, [2.0, 5.05, 8.0]))
    assert ok and tri.kind == "trimf" and tri.params == pytest.approx((2.0, 5.05, 8.0), abs=1e-9)
    odd = np.clip(np.abs(np.sin(x)), 0, 1) * (x < 7)
    term, ok = recognise_term("odd", x, odd)
    assert not ok and term.kind == "discrete"
    assert np.max(np.abs(term.membership(x) - odd)) <= 1e-12


def test_gaussian_inputs_agree_within_the_interpolation_bound_and_warnings_name_the_term() -> None:
    a = ctrl.Antecedent(np.linspace(0, 10, 101), "a")
    out = ctrl.Consequent(np.linspace(0, 1, 51), "out")
    a["lo"] = fuzz.gaussmf(a.universe, 0.0, 2.0)
    a["hi"] = fuzz.gaussmf(a.universe, 10.0, 2.0)
    a["odd"] = np.clip(np.abs(np.sin(a.universe)), 0, 1)
    out["small"] = fuzz.trimf(out.universe, [0, 0, 1])
    out["big"] = fuzz.trimf(out.universe, [0, 1, 1])
    cs = ctrl.ControlSystem([ctrl.Rule(a["lo"], out["small"]), ctrl.Rule(a["hi"] | a["odd"], out["big"])])
    with pytest.warns(ShapeWarning, match="input 'a': term 'odd' fits none of"):
        system = from_skfuzzy(cs)
    assert [t.kind for t in system.input("a").terms] == ["gaussmf", "gaussmf", "discrete"]
    # scikit-fuzzy interpolates the Gaussians linearly between samples 0.1 apart
    grid = np.linspace(0, 10, 997)
    assert _max_rel_error(system, cs, "out", 1.0, a=grid) <= SKFUZZY_GAUSS_INTERP_TOL


@pytest.mark.slow
def test_hand_written_rules_through_skfuzzy_and_back_give_the_same_pic_tables() -> None:
    # The hand-written rule base: its vertices lie on scikit-fuzzy's sampled universes (every
    # pixel, 101 output points). The tuned default's output vertices do not (-0.7247...), and
    # a sampled universe cannot hold them.
    system = load(hand_rules_path())
    back = from_skfuzzy(to_skfuzzy(system), name=system.name)
    assert back.input_names == system.input_names and back.output_names == system.output_names
    assert [len(b.rules) for b in back.blocks] == [25]
    grid = parse_grid("17x17")
    ours, theirs = build_tables(system, grid), build_tables(back, grid)
    for name, nodes in ours.nodes.items():
        # MATLAB's summed centroid against scikit-fuzzy's exact one: at most one Q7 code
        assert np.max(np.abs(nodes - theirs.nodes[name])) <= 1, name


def _two_var() -> tuple[ctrl.Antecedent, ctrl.Consequent]:
    a = ctrl.Antecedent(np.linspace(0, 1, 11), "a")
    z = ctrl.Consequent(np.linspace(0, 1, 11), "z")
    a.automf(3, names=["l", "m", "h"])
    z.automf(3, names=["l", "m", "h"])
    return a, z


def _one_line_error(cs: object, match: str) -> None:
    with pytest.raises(ValueError, match=match) as info:
        from_skfuzzy(cs)
    assert "\n" not in str(info.value)


def test_what_cannot_be_converted_is_one_line_naming_the_variable_or_rule() -> None:
    _one_line_error(ctrl.ControlSystem(), "has no rules")
    _one_line_error("not a system", "expected a skfuzzy.control.ControlSystem, got str")
    a, z = _two_var()
    bad = ctrl.Antecedent(np.linspace(0, 1, 11), "b")
    bad["c"] = np.zeros(11)
    bad.terms["c"].mf = lambda x: x  # a Python callable, no samples on the universe
    _one_line_error(
        ctrl.ControlSystem([ctrl.Rule(bad["c"], z["l"])]),
        "input 'b': term 'c' is function, not membership samples",
    )
    a, z = _two_var()
    mid = ctrl.Consequent(np.linspace(0, 1, 11), "mid")
    mid.automf(3, names=["l", "m", "h"])
    chained = ctrl.ControlSystem(
        [ctrl.Rule(a["l"], mid["l"], label="first"), ctrl.Rule(mid["l"], z["h"], label="second")]
    )
    _one_line_error(chained, "rule 2 \\('second'\\) reads consequent 'mid'")
    a, z = _two_var()
    uneven = ctrl.Consequent(np.array([0, 0.1, 0.5, 1.0]), "w")
    uneven["all"] = np.array([0, 1, 1, 0.0])
    _one_line_error(
        ctrl.ControlSystem([ctrl.Rule(a["l"], uneven["all"])]), "output 'w': universe is not evenly spaced"
    )
    a, z = _two_var()
    _one_line_error(
        ctrl.ControlSystem([ctrl.Rule(~(a["l"] & a["m"]), z["l"], or_func=lambda p, q: np.fmin(1, p + q))]),
        "rule 1: NOT of an AND needs De Morgan",
    )
    a, z = _two_var()
    _one_line_error(
        ctrl.ControlSystem([ctrl.Rule(a["l"] & a["m"], z["l"], and_func=lambda p, q: p * q * 0.5)]),
        "rule 1: and_func <lambda> is none of min, prod",
    )


def test_a_rule_base_with_no_rule_firing_raises_as_skfuzzy_does() -> None:
    a, z = _two_var()
    system = from_skfuzzy(ctrl.ControlSystem([ctrl.Rule(a["h"], z["h"])]))
    assert dataclasses.replace(system.output("z")).no_rule == "raise"
    from fuzzy import NoRuleFiredError

    with pytest.raises(NoRuleFiredError):
        system.evaluate(a=0.0)
