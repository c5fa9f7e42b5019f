"""Build the scikit-fuzzy ``ControlSystem`` equivalent to a :class:`fuzzy.FuzzySystem`.

scikit-fuzzy is the project's reference engine.  Its semantics are narrower than
fuzzytrack's, so only systems it can express convert (anything else raises ValueError
naming what it cannot hold): Mamdani outputs with an integral defuzzifier, ``min``
implication, ``max`` aggregation, no consequent hedges or complements, one pair of
AND/OR norms (``min``/``prod`` and ``max``/``probor``), and antecedent hedges limited
to ``not``.

Two differences remain and set the tolerance of any comparison:

* input membership is read by linear interpolation of the sampled term over the
  Antecedent's universe; the universe built here contains every vertex of the
  piecewise-linear terms, so that reading is exact for trimf/trapmf;
* the centroid integrates the piecewise-linear aggregated set exactly (scikit-fuzzy
  adds the points where each term crosses its cut), whereas MATLAB and fuzzytrack sum
  it over the output samples.  With MATLAB's 101 samples the two differ by a small
  fraction of the range; ``tests/fuzzy/test_skfuzzy.py`` states and checks the bound.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from functools import reduce
from typing import Any

import numpy as np
import numpy.typing as npt

from fuzzy.model import Connective, Expression, Proposition
from fuzzy.system import FuzzySystem

__all__ = ["compute", "input_universe", "simulate", "to_skfuzzy"]

_AND: dict[str, Callable[..., Any]] = {"min": np.fmin, "prod": np.multiply}
_OR: dict[str, Callable[..., Any]] = {"max": np.fmax, "probor": lambda a, b: a + b - a * b}


def input_universe(
    lo: float, hi: float, knots: list[float], *, points: int = 1001
) -> npt.NDArray[np.float64]:
    """``points`` evenly spaced samples of ``[lo, hi]`` plus every term vertex inside it."""
    inside = [k for k in knots if lo <= k <= hi]
    return np.unique(np.concatenate([np.linspace(lo, hi, points), inside]))


def to_skfuzzy(system: FuzzySystem, *, resolution: int | None = None) -> Any:
    """The scikit-fuzzy ``skfuzzy.control.ControlSystem`` of ``system``.

    Parameters
    ----------
    system : FuzzySystem
        A Mamdani system within scikit-fuzzy's semantics (module docstring).
    resolution : int, optional
        Samples of each output universe; the output's own defuzzifier samples (MATLAB's
        101 end points for a ``.fis``) when omitted.  Inputs are sampled at 1001
        points plus every term vertex.

    Raises
    ------
    ValueError
        For a feature scikit-fuzzy cannot express.
    """
    from skfuzzy import control as ctrl

    blocks = system.blocks
    if not blocks:
        raise ValueError("scikit-fuzzy needs at least one rule")
    norms = {(b.conjunction, b.disjunction) for b in blocks}
    if len(norms) != 1:
        raise ValueError("scikit-fuzzy rules share one AND/OR pair; the rule blocks differ")
    conj, disj = norms.pop()
    if conj not in _AND or disj not in _OR:
        raise ValueError(f"scikit-fuzzy supports AND min/prod and OR max/probor, not {conj}/{disj}")
    if any(b.implication != "min" for b in blocks):
        raise ValueError("scikit-fuzzy implies by min only")
    antecedents: dict[str, Any] = {}
    for v in system.inputs:
        knots: list[float] = []
        for t in v.terms:
            pw = t.piecewise_linear()
            if pw is not None:
                knots.extend(pw.xs)
        universe = input_universe(v.range[0], v.range[1], knots)
        ant = ctrl.Antecedent(universe, v.name)
        for t in v.terms:
            ant[t.name] = t.membership(universe)
        antecedents[v.name] = ant
    consequents: dict[str, Any] = {}
    for o in system.outputs:
        d = o.defuzzifier
        if not d.is_integral:
            raise ValueError(f"output {o.name!r}: scikit-fuzzy has no {d.method} (Takagi-Sugeno) outputs")
        if o.aggregation != "max":
            raise ValueError(f"output {o.name!r}: scikit-fuzzy aggregates by max only, not {o.aggregation}")
        if resolution is not None:
            universe = np.linspace(o.range[0], o.range[1], int(resolution))
        else:
            universe = np.unique(np.concatenate([d.points(*o.range), list(o.range)]))
        con = ctrl.Consequent(universe, o.name, defuzzify_method=d.method)
        # A term no rule concludes never contributes; scikit-fuzzy's array mode fails on one.
        used = {c.term for r in system.rules for c in r.consequents if c.variable == o.name}
        for t in o.terms:
            if t.name in used:
                con[t.name] = t.membership(universe)
        consequents[o.name] = con

    def expr(e: Expression) -> Any:
        if isinstance(e, Proposition):
            hedges = list(e.hedges)
            node = antecedents[e.variable][e.term]
            for h in reversed(hedges):
                if h != "not":
                    raise ValueError(f"scikit-fuzzy has no hedge {h!r}")
                node = ~node
            return node
        assert isinstance(e, Connective)
        parts = [expr(o) for o in e.operands]
        return reduce((lambda a, b: a & b) if e.op == "and" else (lambda a, b: a | b), parts)

    rules = []
    for block in blocks:
        for rule in block.rules:
            outs = []
            for c in rule.consequents:
                if c.hedges or c.complement:
                    raise ValueError("scikit-fuzzy has no hedges or complements on conclusions")
                term = consequents[c.variable][c.term]
                outs.append(term % rule.weight if rule.weight != 1.0 else term)
            rules.append(ctrl.Rule(expr(rule.antecedent), outs, and_func=_AND[conj], or_func=_OR[disj]))
    return ctrl.ControlSystem(rules)


def simulate(control_system: Any, **inputs: npt.ArrayLike) -> dict[str, npt.NDArray[np.float64]]:
    """Run scikit-fuzzy's ``ControlSystemSimulation`` on arrays of inputs (broadcast together).

    Returns
    -------
    dict of str to ndarray
        Every output of the control system, shaped like the broadcast inputs.
    """
    from skfuzzy import control as ctrl

    names = list(inputs)
    arrays = np.broadcast_arrays(*[np.asarray(inputs[k], dtype=np.float64) for k in names])
    sim = ctrl.ControlSystemSimulation(control_system, cache=False)
    for k, a in zip(names, arrays, strict=True):
        sim.input[k] = np.array(a, dtype=np.float64) if a.ndim else float(a)
    compute(sim)
    return {k: np.asarray(v, dtype=np.float64) for k, v in sim.output.items()}


def compute(sim: Any) -> None:
    """``sim.compute()`` without scikit-fuzzy 0.5's numpy 2 deprecation warning.

    scikit-fuzzy calls ``np.maximum(a, b, out)`` positionally, which numpy >= 2.3 warns
    about; the call is still correct, so that one warning is silenced here.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", message="Passing more than 2 positional arguments", category=DeprecationWarning
        )
        sim.compute()
