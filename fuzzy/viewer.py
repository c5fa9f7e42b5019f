"""The rule viewer's numbers: what every rule does at one input point (MATLAB's Rule Viewer).

:func:`view_rules` evaluates a system at one point and keeps, per rule, each antecedent's
membership function and degree at the input, the rule's firing strength, each
consequent's set as the implication cuts (``min``) or scales (``prod``) it, and per
output the aggregated set and the defuzzified value.  :func:`fuzzy.plotting.plot_rule_viewer`
draws it; tests read the numbers from the :class:`RuleView` directly.

The firing strengths and the crisp outputs are the engine's own
(:meth:`FuzzySystem.activations`, :meth:`FuzzySystem.evaluate`); an antecedent's degree is
the activation of a one-rule system holding only that proposition, so hedges mean what
they mean to the engine.  The implied and aggregated sets are rebuilt from the terms with
the block's implication and the output's aggregation norms (:mod:`fuzzy.norms`) on the
output's own samples, so that the defuzzifier applied to :attr:`OutputView.aggregated`
gives :attr:`OutputView.value` (a test checks it on MATLAB's tipper).  Inputs outside a
variable's range are treated as :meth:`FuzzySystem.evaluate` treats them.  A conclusion's
own hedges (fuzzylite's ``then y is very z``) act on the strength it passes on
(:func:`fuzzy.engine.hedge`); fuzzylite's ``carry_hedges`` chaining is not drawn.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from fuzzy.engine import hedge
from fuzzy.norms import snorm, tnorm

if TYPE_CHECKING:
    from fuzzy import FuzzySystem, InputVariable, OutputVariable, Proposition, Rule

__all__ = ["AntecedentView", "ConsequentView", "OutputView", "RuleRow", "RuleView", "view_rules"]

FloatArray = npt.NDArray[np.float64]

#: Samples per input range for the antecedent curves.
INPUT_SAMPLES = 401


@dataclass(frozen=True, slots=True)
class AntecedentView:
    """One proposition ``variable is [hedges] term`` of a rule at the input point.

    Attributes
    ----------
    variable, term : str
    hedges : tuple of str
    value : float
        The input's value.
    degree : float
        The proposition's truth at ``value`` (membership with hedges), 0..1.
    x : ndarray, shape (INPUT_SAMPLES,)
        Samples of the input's range.
    membership : ndarray, shape (INPUT_SAMPLES,)
        The term's membership at ``x`` (without hedges; ``any`` is 1).
    """

    variable: str
    term: str
    hedges: tuple[str, ...]
    value: float
    degree: float
    x: FloatArray
    membership: FloatArray


@dataclass(frozen=True, slots=True)
class ConsequentView:
    """One conclusion ``output is term`` of a rule.

    Attributes
    ----------
    output, term : str
    strength : float
        The strength the conclusion receives: the rule's, through the conclusion's hedges.
    y : ndarray, shape (S,)
        The output's samples (S = its defuzzifier resolution); for a weighted
        (Takagi-Sugeno) output, the single value of the term at the input point.
    membership : ndarray, shape (S,)
        The term's membership at ``y`` (``1 - mu`` for a complement); for a weighted
        output, ``[1.0]``.
    implied : ndarray, shape (S,)
        ``implication(strength, membership)``; for a weighted output, ``[strength]``.
    """

    output: str
    term: str
    strength: float
    y: FloatArray
    membership: FloatArray
    implied: FloatArray


@dataclass(frozen=True, slots=True)
class RuleRow:
    """One rule at the input point."""

    number: int
    text: str
    firing: float
    implication: str
    antecedents: tuple[AntecedentView, ...]
    consequents: tuple[ConsequentView, ...]


@dataclass(frozen=True, slots=True)
class OutputView:
    """One output at the input point.

    Attributes
    ----------
    name : str
    method : str
        The defuzzifier (``centroid``, ``wtaver``, ...).
    y : ndarray, shape (S,)
        Its samples (integral defuzzifiers); empty for weighted outputs.
    aggregated : ndarray, shape (S,)
        The implied sets aggregated with the output's S-norm; empty for weighted outputs.
    value : float
        The crisp output as :meth:`FuzzySystem.evaluate` gives it (its no-rule policy
        applied).
    range : (float, float)
    """

    name: str
    method: str
    y: FloatArray
    aggregated: FloatArray
    value: float
    range: tuple[float, float]


@dataclass(frozen=True, slots=True)
class RuleView:
    """Everything the rule viewer shows at one input point (see the module docstring)."""

    system: str
    inputs: dict[str, float]
    rules: tuple[RuleRow, ...]
    outputs: tuple[OutputView, ...]

    @property
    def firing(self) -> tuple[float, ...]:
        """Each rule's firing strength, in rule order."""
        return tuple(r.firing for r in self.rules)

    def output(self, name: str) -> OutputView:
        """The output called ``name``."""
        for o in self.outputs:
            if o.name == name:
                return o
        raise KeyError(f"no output {name!r}; outputs are {', '.join(o.name for o in self.outputs)}")


def _proposition_degree(
    system: FuzzySystem, rule: Rule, prop: Proposition, point: Mapping[str, float]
) -> float:
    """The engine's truth of one proposition: the activation of a rule holding only it."""
    from fuzzy import FuzzySystem as System
    from fuzzy import Rule as RuleType
    from fuzzy import RuleBlock

    one = RuleType(prop, rule.consequents[:1])
    probe = System(system.name, system.inputs, system.outputs, (RuleBlock((one,)),), kind=system.kind)
    return float(np.asarray(probe.activations(**point)).reshape(-1)[0])


def view_rules(system: FuzzySystem, **inputs: float) -> RuleView:
    """Evaluate ``system`` at one point and keep what each rule contributes.

    Parameters
    ----------
    system : FuzzySystem
        The rule base.
    **inputs : float
        One number per input variable, by name.

    Returns
    -------
    RuleView
        Rules in the order of :attr:`FuzzySystem.rules`, outputs in system order.

    Raises
    ------
    ValueError
        For unknown or missing inputs, or a value that is not a finite number.
    """
    from fuzzy.io_text import format_rule

    given: dict[str, float] = {}
    for name, v in inputs.items():
        f = float(v)
        if not math.isfinite(f):
            raise ValueError(f"{name}: expected a finite number, got {v!r}")
        given[name] = f
    outputs = system.evaluate(**given)  # also checks the names
    point = {name: given[name] for name in system.input_names}
    strengths = np.asarray(system.activations(**point), dtype=float).reshape(len(system.rules))
    block_of = [b for b in system.blocks for _ in b.rules]

    samples: dict[str, FloatArray] = {}
    for ov in system.outputs:
        d = ov.defuzzifier
        samples[ov.name] = d.points(*ov.range) if d.is_integral else np.empty(0)

    rows: list[RuleRow] = []
    implied_by_output: dict[str, list[FloatArray]] = {ov.name: [] for ov in system.outputs}
    xs_in = [np.asarray([point[v.name]]) for v in system.inputs]
    for k, (rule, block) in enumerate(zip(system.rules, block_of, strict=True)):
        ants: list[AntecedentView] = []
        for p in rule.propositions():
            var: InputVariable | OutputVariable = (
                system.input(p.variable) if p.variable in system.input_names else system.output(p.variable)
            )
            x = np.linspace(var.range[0], var.range[1], INPUT_SAMPLES)
            mu = np.ones_like(x) if not p.term else var.term(p.term).membership(x)
            ants.append(
                AntecedentView(
                    variable=p.variable,
                    term=p.term,
                    hedges=p.hedges,
                    value=point.get(p.variable, math.nan),
                    degree=_proposition_degree(system, rule, p, point),
                    x=x,
                    membership=np.asarray(mu, dtype=float),
                )
            )
        cons: list[ConsequentView] = []
        firing = float(strengths[k])
        for c in rule.consequents:
            s = firing
            if s > 0:  # fuzzylite modifies only rules that fired, innermost hedge first
                for name in reversed(c.hedges):
                    s = float(hedge(name, np.asarray(s)))
            ov = system.output(c.variable)
            term = ov.term(c.term)
            if ov.defuzzifier.is_integral:
                y = samples[ov.name]
                m = np.asarray(term.membership(y), dtype=float)
                if c.complement:
                    m = 1.0 - m
                implied = np.asarray(tnorm(block.implication)(np.full_like(y, s), m), dtype=float)
                implied_by_output[ov.name].append(implied)
            elif term.kind == "function":  # a fuzzylite formula: no value without the engine's context
                y = np.full(1, math.nan)
                m = np.ones(1)
                implied = np.full(1, s)
            else:
                y = np.asarray(term.value(xs_in), dtype=float).reshape(1)
                m = np.ones(1)
                implied = np.full(1, s)
            cons.append(ConsequentView(c.variable, c.term, s, y, m, implied))
        rows.append(
            RuleRow(
                number=k + 1,
                text=format_rule(rule),
                firing=firing,
                implication=block.implication,
                antecedents=tuple(ants),
                consequents=tuple(cons),
            )
        )

    views: list[OutputView] = []
    for ov in system.outputs:
        y = samples[ov.name]
        agg = np.zeros_like(y)
        for implied in implied_by_output[ov.name]:
            agg = np.asarray(snorm(ov.aggregation)(agg, implied), dtype=float)
        views.append(
            OutputView(
                name=ov.name,
                method=ov.defuzzifier.method,
                y=y,
                aggregated=agg,
                value=float(np.asarray(outputs[ov.name]).reshape(-1)[0]),
                range=ov.range,
            )
        )
    return RuleView(system=system.name, inputs=point, rules=tuple(rows), outputs=tuple(views))
