"""Bring a scikit-fuzzy ``ControlSystem`` in as a :class:`fuzzy.FuzzySystem`.

scikit-fuzzy users write rule bases as Python (``skfuzzy.control.Antecedent``,
``Consequent``, ``Rule``, ``ControlSystem``); :func:`from_skfuzzy` reads such an object:

* each Antecedent/Consequent becomes a variable whose range is its universe's
  ``(min, max)``;
* each term's sampled membership is recognised as one of :data:`SHAPES` when a shape
  of that kind reproduces every sample within :data:`SHAPE_TOL` (parameters estimated
  from the samples, then refined by least squares); otherwise it becomes a ``discrete``
  (piecewise-linear) term through the samples, with a :class:`ShapeWarning`;
* each rule keeps its AND/OR/NOT structure (``~`` is the hedge ``not``; ``~`` of a
  connective is pushed inwards by De Morgan, exact for the dual pairs min/max and
  prod/probor), its ``and_func``/``or_func`` (recognised by value among
  :mod:`fuzzy.norms`) and its conclusions' weights (``term % w``; conclusions of one rule
  with different weights become one rule per weight);
* each output keeps its ``defuzzify_method`` and is integrated as scikit-fuzzy
  integrates (``Defuzzifier(sampling="skfuzzy")``, :mod:`fuzzy.defuzz`) on its universe's
  samples; where no rule fires scikit-fuzzy raises, so the output's policy is
  ``"raise"``.

How close the converted system is to ``ControlSystemSimulation.compute()``: the output
side (cuts, crossing points, trapezoid integrals) is scikit-fuzzy's own arithmetic, so
the only differences come from the inputs.  scikit-fuzzy reads an input's membership by
linear interpolation between its universe samples; fuzzytrack evaluates the recognised
shape.  They agree exactly for piecewise-linear terms whose vertices are samples (every
``trimf``/``trapmf``/``automf`` term on a universe through its vertices, and every
``discrete`` term), so such systems agree to rounding (``tests/tolerances.py``
``SKFUZZY_IMPORT_REL_TOL``).  A curved shape (gaussmf, ...) or a vertex between samples
differs by scikit-fuzzy's interpolation error, at most ``h^2 max|mu''| / 8`` in
membership for sample spacing ``h``.  Outside an input's universe scikit-fuzzy reads
membership 0 (so no rule fires and ``compute()`` raises), fuzzytrack the shape's value.

What cannot be converted is a ``ValueError`` of one line naming the variable or rule:
no rules, an intermediate variable (a Consequent read by another rule), a membership
that is not an array over the universe (a Python callable), an unevenly spaced or
non-increasing universe, an unknown norm or accumulation, a non-dual NOT of a
connective.
"""

from __future__ import annotations

import dataclasses
import math
import runpy
import sys
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from fuzzy.defuzz import INTEGRAL_METHODS, Defuzzifier
from fuzzy.errors import RuleFileError
from fuzzy.model import (
    Conclusion,
    Connective,
    Expression,
    InputVariable,
    OutputVariable,
    Proposition,
    Rule,
    RuleBlock,
)
from fuzzy.norms import SNORMS, TNORMS
from fuzzy.system import FuzzySystem
from fuzzy.terms import Term

__all__ = ["SHAPES", "SHAPE_TOL", "ShapeWarning", "from_skfuzzy", "load_python", "recognise_term"]

FloatArray = npt.NDArray[np.float64]

#: Shapes recognised from samples, simplest first (a trimf is also a trapmf).
SHAPES: Final[tuple[str, ...]] = ("trimf", "trapmf", "gaussmf", "gbellmf", "sigmf", "smf", "zmf", "pimf")

#: A shape is recognised when it reproduces every sample within this (membership units):
#: scikit-fuzzy's formulas and fuzzytrack's differ by rounding, far below it.
SHAPE_TOL: Final[float] = 1e-9

#: De Morgan duals: ``not (a AND b) == (not a) OR (not b)`` exactly for these pairs.
_DUALS: Final[dict[str, str]] = {"min": "max", "prod": "probor"}

#: Probe points on which an ``and_func``/``or_func`` is compared with each norm.
_PROBE = np.array([0.0, 0.1, 0.25, 0.3, 0.5, 0.7, 0.9, 1.0])


class ShapeWarning(UserWarning):
    """A term kept as a piecewise-linear (``discrete``) term: no recognised shape fits."""

    #: The CLI prints warnings of this category as one line.
    one_line = True


def _fits(term: Term, x: FloatArray, m: FloatArray) -> bool:
    with np.errstate(all="ignore"):
        got = term.membership(x)
    return bool(np.all(np.isfinite(got)) and np.max(np.abs(got - m)) <= SHAPE_TOL)


def _guesses(kind: str, x: FloatArray, m: FloatArray) -> list[list[float]]:
    """Starting parameters for ``kind`` read off the samples (exact when vertices are samples)."""
    lo, hi = float(x[0]), float(x[-1])
    top = float(m.max())
    pos = np.flatnonzero(m > 0)
    ones = np.flatnonzero(m >= top - SHAPE_TOL)
    first, last = int(pos[0]), int(pos[-1])
    a = float(x[first - 1]) if first > 0 else lo
    d = float(x[last + 1]) if last < x.size - 1 else hi
    b, c = float(x[ones[0]]), float(x[ones[-1]])
    peak = float(x[int(np.argmax(m))])
    width = max(d - a, (hi - lo) / 10.0)
    if kind == "trimf":
        return [[a, b, d], [a, peak, d]]
    if kind == "trapmf":
        return [[a, b, c, d]]
    if kind == "gaussmf":
        keep = m > 1e-3
        if keep.sum() >= 3:
            q = np.polyfit(x[keep], np.log(m[keep]), 2)
            if q[0] < 0:
                return [[math.sqrt(-1.0 / (2.0 * q[0])), -q[1] / (2.0 * q[0])]]
        return [[width / 4.0, peak]]
    if kind == "gbellmf":
        half = x[m >= 0.5 * top]
        a_half = max(float(half[-1] - half[0]) / 2.0, (hi - lo) / 100.0) if half.size else width / 4.0
        return [[a_half, 2.0, peak]]
    if kind == "sigmf":
        keep = (m > 1e-6) & (m < 1 - 1e-6)
        if keep.sum() >= 2:
            slope, icept = np.polyfit(x[keep], np.log(1.0 / m[keep] - 1.0), 1)
            if slope != 0:
                return [[float(-slope), float(-icept / slope)]]
        return [[10.0 / (hi - lo), (lo + hi) / 2.0]]
    if kind == "smf":
        return [[a, b]]
    if kind == "zmf":
        return [[c, d]]
    if kind == "pimf":
        return [[a, b, c, d]]
    return []


def _fit(kind: str, x: FloatArray, m: FloatArray, name: str) -> Term | None:
    from scipy.optimize import least_squares

    for guess in _guesses(kind, x, m):
        try:
            start = Term(name, kind, tuple(guess))
        except ValueError:
            continue
        if _fits(start, x, m):
            return start

        def residual(p: FloatArray) -> FloatArray:
            with np.errstate(all="ignore"):
                r = Term(name, kind, tuple(p)).membership(x) - m
            return np.nan_to_num(r, nan=1.0, posinf=1.0, neginf=-1.0)

        try:
            with np.errstate(all="ignore"):
                sol = least_squares(residual, np.asarray(guess, dtype=np.float64), xtol=1e-15, ftol=1e-15)
            term = Term(name, kind, tuple(float(v) for v in sol.x))
        except ValueError:
            continue
        if _fits(term, x, m):
            # Round parameters while the shape still fits (12.500000000001 reads as 12.5).
            for digits in (6, 9, 12):
                rounded = Term(name, kind, tuple(round(v, digits) for v in term.params))
                if _fits(rounded, x, m):
                    return rounded
            return term
    return None


def recognise_term(name: str, universe: npt.ArrayLike, samples: npt.ArrayLike) -> tuple[Term, bool]:
    """The :class:`~fuzzy.terms.Term` whose membership reproduces ``samples`` on ``universe``.

    Parameters
    ----------
    name : str
        The term's name.
    universe : array_like, shape (N,)
        Increasing sample points.
    samples : array_like, shape (N,)
        Membership at those points.

    Returns
    -------
    term : Term
        One of :data:`SHAPES` when one fits within :data:`SHAPE_TOL`, else a ``discrete``
        term through the samples (collinear interior samples dropped).
    recognised : bool
        False for the ``discrete`` fallback.
    """
    x = np.asarray(universe, dtype=np.float64)
    m = np.asarray(samples, dtype=np.float64)
    if m.max() > 0:
        for kind in SHAPES:
            term = _fit(kind, x, m, name)
            if term is not None:
                return term, True
    return Term(name, "discrete", _polyline(x, m)), False


def _polyline(x: FloatArray, m: FloatArray) -> tuple[float, ...]:
    """``(x1, y1, x2, y2, ...)`` of the samples without the points inside straight runs."""
    keep = [0]
    for i in range(1, x.size - 1):
        j = keep[-1]
        # Drop i when it lies on the line from the last kept point to the next sample.
        line = m[j] + (m[i + 1] - m[j]) * (x[i] - x[j]) / (x[i + 1] - x[j])
        if abs(line - m[i]) > 1e-12:
            keep.append(i)
    keep.append(x.size - 1)
    return tuple(float(v) for i in keep for v in (x[i], m[i]))


def _norm_name(func: Callable[..., Any], table: dict[str, Callable[..., Any]]) -> str | None:
    a, b = np.meshgrid(_PROBE, _PROBE)
    try:
        with np.errstate(all="ignore"):
            got = np.asarray(func(a, b), dtype=np.float64)
    except Exception:  # a user callable: any failure means "not one of ours"
        return None
    if got.shape != a.shape:
        return None
    for name, norm in table.items():
        with np.errstate(all="ignore"):
            want = norm(a, b)
        if np.allclose(got, want, rtol=0, atol=1e-12):
            return name
    return None


def _universe(var: Any, what: str) -> FloatArray:
    x = np.asarray(var.universe, dtype=np.float64).ravel()
    if x.size < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"{what} {var.label!r}: universe needs at least two finite samples")
    if not np.all(np.diff(x) > 0):
        raise ValueError(
            f"{what} {var.label!r}: universe must increase strictly (scikit-fuzzy interpolates on it)"
        )
    return x


def _terms(var: Any, what: str, x: FloatArray, shapes: bool) -> tuple[Term, ...]:
    terms: list[Term] = []
    for label, term in var.terms.items():
        mf = term.mf
        if callable(mf) or not isinstance(mf, (np.ndarray, list, tuple)):
            raise ValueError(
                f"{what} {var.label!r}: term {label!r} is {type(mf).__name__}, not membership samples "
                "over the universe; sample it there (e.g. fuzz.trimf(universe, [a, b, c]))"
            )
        m = np.asarray(mf, dtype=np.float64).ravel()
        if m.size != x.size or not np.all(np.isfinite(m)):
            raise ValueError(
                f"{what} {var.label!r}: term {label!r} needs {x.size} finite samples (one per universe "
                f"point), got {m.size}"
            )
        if not shapes:
            terms.append(
                Term(str(label), "discrete", tuple(float(v) for pair in zip(x, m, strict=True) for v in pair))
            )
            continue
        t, recognised = recognise_term(str(label), x, np.clip(m, 0.0, 1.0))
        if not recognised:
            warnings.warn(
                f"{what} {var.label!r}: term {label!r} fits none of {', '.join(SHAPES)}; kept as a "
                f"piecewise-linear term through {len(t.params) // 2} of its samples",
                ShapeWarning,
                stacklevel=3,
            )
        terms.append(t)
    if not terms:
        raise ValueError(f"{what} {var.label!r} has no terms")
    return tuple(terms)


def _rule_name(k: int, rule: Any) -> str:
    label = getattr(rule, "label", None)
    return f"rule {k}" + (f" ({label!r})" if isinstance(label, str) else "")


def from_skfuzzy(control_system: Any, *, name: str = "skfuzzy", shapes: bool = True) -> FuzzySystem:
    """The :class:`~fuzzy.FuzzySystem` of a scikit-fuzzy ``ControlSystem`` (module docstring).

    Parameters
    ----------
    control_system : skfuzzy.control.ControlSystem
        The rule base as scikit-fuzzy users build it.
    name : str
        Name of the converted system.
    shapes : bool
        Recognise each term's shape (readable, writable to ``.fis``).  False keeps every
        term as its samples (``discrete`` through every universe point), so that inputs
        are read by the same interpolation as scikit-fuzzy's, to the last bit: use it
        for the maxima defuzzifiers (``mom``/``som``/``lom``) and ``bisector``, whose
        scikit-fuzzy results can jump on a one-ulp change of a cut level.

    Returns
    -------
    FuzzySystem
        Evaluates as ``ControlSystemSimulation.compute()`` within the module docstring's
        bounds; its outputs use ``Defuzzifier(sampling="skfuzzy")``.

    Raises
    ------
    ValueError
        One line naming the variable or rule that cannot be converted.

    Warns
    -----
    ShapeWarning
        For each term kept as a piecewise-linear term.
    """
    from skfuzzy import control as ctrl

    if not isinstance(control_system, ctrl.ControlSystem):
        raise ValueError(f"expected a skfuzzy.control.ControlSystem, got {type(control_system).__name__}")
    try:
        sk_rules = list(control_system.rules)
    except RuntimeError as exc:  # skfuzzy: rules that depend on each other
        raise ValueError(f"scikit-fuzzy cannot order the rules: {str(exc).splitlines()[0]}") from None
    if not sk_rules:
        raise ValueError("the ControlSystem has no rules (scikit-fuzzy cannot compute without one)")
    antecedents = list(control_system.antecedents)
    consequents = list(control_system.consequents)
    for k, rule in enumerate(sk_rules, start=1):
        for t in rule.antecedent_terms:
            if isinstance(t.parent, ctrl.Consequent):
                raise ValueError(
                    f"{_rule_name(k, rule)} reads consequent {t.parent.label!r} (an intermediate variable); "
                    "fuzzytrack systems have no chained rules"
                )
    inputs = []
    for v in antecedents:
        x = _universe(v, "input")
        inputs.append(InputVariable(str(v.label), (float(x[0]), float(x[-1])), _terms(v, "input", x, shapes)))
    outputs = []
    for v in consequents:
        y = _universe(v, "output")
        if not np.allclose(y, np.linspace(y[0], y[-1], y.size), rtol=0, atol=1e-9 * (y[-1] - y[0])):
            raise ValueError(
                f"output {v.label!r}: universe is not evenly spaced; fuzzytrack samples outputs "
                "evenly (build it with np.linspace or np.arange)"
            )
        method = str(v.defuzzify_method).lower()
        if method not in INTEGRAL_METHODS:
            raise ValueError(
                f"output {v.label!r}: defuzzify_method {v.defuzzify_method!r} is none of "
                f"{', '.join(INTEGRAL_METHODS)}"
            )
        if _norm_name(v.accumulation_method, {"max": SNORMS["max"]}) != "max":
            raise ValueError(
                f"output {v.label!r}: accumulation_method is not max (fuzzytrack accumulates by max)"
            )
        outputs.append(
            OutputVariable(
                str(v.label),
                (float(y[0]), float(y[-1])),
                _terms(v, "output", y, shapes),
                Defuzzifier(method, int(y.size), "skfuzzy"),
                no_rule="raise",
            )
        )
    grouped: dict[tuple[str, str], list[Rule]] = {}
    for k, rule in enumerate(sk_rules, start=1):
        where = _rule_name(k, rule)
        conj = _norm_name(rule.and_func, dict(TNORMS))
        disj = _norm_name(rule.or_func, dict(SNORMS))
        uses = _connectives(rule.antecedent)
        if conj is None and "and" in uses:
            raise ValueError(f"{where}: and_func {_fname(rule.and_func)} is none of {', '.join(TNORMS)}")
        if disj is None and "or" in uses:
            raise ValueError(f"{where}: or_func {_fname(rule.or_func)} is none of {', '.join(SNORMS)}")
        conj, disj = conj or "min", disj or "max"
        expr = _expression(rule.antecedent, conj, disj, where, negate=False)
        by_weight: dict[float, list[Conclusion]] = {}
        for wt in rule.consequent:
            w = float(wt.weight)
            if not (math.isfinite(w) and w >= 0):
                raise ValueError(f"{where}: weight {w!r} of {wt.term.full_label} must be finite and >= 0")
            by_weight.setdefault(w, []).append(Conclusion(str(wt.term.parent.label), str(wt.term.label)))
        for w, concl in by_weight.items():
            grouped.setdefault((conj, disj), []).append(Rule(expr, tuple(concl), w))
    blocks = tuple(RuleBlock(tuple(rs), conjunction=c, disjunction=d) for (c, d), rs in grouped.items())
    return FuzzySystem(name, tuple(inputs), tuple(outputs), blocks)


def _fname(func: Any) -> str:
    return str(getattr(func, "__name__", type(func).__name__))


def _connectives(node: Any) -> set[str]:
    from skfuzzy.control.term import TermAggregate

    if not isinstance(node, TermAggregate):
        return set()
    found = {node.kind}
    for child in (node.term1, node.term2):
        if child is not None:
            found |= _connectives(child)
    return found


def _expression(node: Any, conj: str, disj: str, where: str, *, negate: bool) -> Expression:
    from skfuzzy.control.term import Term as SkTerm
    from skfuzzy.control.term import TermAggregate

    if isinstance(node, SkTerm):
        return Proposition(str(node.parent.label), str(node.label), ("not",) if negate else ())
    if not isinstance(node, TermAggregate):
        raise ValueError(f"{where}: antecedent part {node!r} is not a term or a combination of terms")
    if node.kind == "not":
        inner = node.term1
        if isinstance(inner, SkTerm):
            # ~~t keeps both hedges, as scikit-fuzzy computes 1 - (1 - mu).
            base = _expression(inner, conj, disj, where, negate=False)
            assert isinstance(base, Proposition)
            hedges = ("not", "not") if negate else ("not",)
            return Proposition(base.variable, base.term, hedges)
        return _expression(inner, conj, disj, where, negate=not negate)
    op = node.kind
    if negate:
        if _DUALS.get(conj) != disj:
            raise ValueError(
                f"{where}: NOT of an {op.upper()} needs De Morgan, exact only for min/max or prod/probor, "
                f"not {conj}/{disj}"
            )
        op = "or" if op == "and" else "and"
    parts = [_expression(child, conj, disj, where, negate=negate) for child in (node.term1, node.term2)]
    flat: list[Expression] = []
    for p in parts:
        # skfuzzy nests binary aggregates; a chain of one connective is one n-ary connective.
        if isinstance(p, Connective) and p.op == op:
            flat.extend(p.operands)
        else:
            flat.append(p)
    return Connective(op, tuple(flat))


def load_python(path: str | Path, name: str) -> FuzzySystem:
    """Run the Python file ``path`` and convert its global ``name`` (``FILE.py:NAME``).

    The file runs as a script would (its folder first on ``sys.path``, ``__name__`` set to
    ``"__fuzzytrack_rules__"`` so that an ``if __name__ == "__main__":`` block does not
    run): only run files you trust.  ``name`` may hold a scikit-fuzzy ``ControlSystem``
    (converted by :func:`from_skfuzzy`, the system named ``name``) or a
    :class:`~fuzzy.FuzzySystem`.

    Raises
    ------
    fuzzy.errors.RuleFileError
        One line naming the file (and line) when it is missing, raises while running,
        has no global ``name``, or ``name`` cannot be converted.
    """
    p = Path(path)
    spec = f"{p}:{name}"
    if not p.is_file():
        raise RuleFileError("no such Python file", file=p)
    folder = str(p.resolve().parent)
    sys.path.insert(0, folder)
    try:
        namespace = runpy.run_path(str(p), run_name="__fuzzytrack_rules__")
    except SyntaxError as exc:
        raise RuleFileError(f"invalid Python: {exc.msg}", file=p, line=exc.lineno) from None
    except (Exception, SystemExit) as exc:  # the user's code: report any failure in one line
        here = str(p.resolve())
        lines = [f.lineno for f in traceback.extract_tb(exc.__traceback__) if f.filename == here]
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        detail = f"{type(exc).__name__}: {first}" if first else type(exc).__name__
        raise RuleFileError(
            f"running it raised {detail}", file=p, line=lines[-1] if lines else None
        ) from None
    finally:
        if folder in sys.path:
            sys.path.remove(folder)
    if name not in namespace:
        found = sorted(k for k, v in namespace.items() if not k.startswith("_") and _is_rule_base(v))
        hint = f"; it defines {', '.join(found)}" if found else "; it defines no ControlSystem"
        raise RuleFileError(f"defines no {name!r}{hint}", file=p, expected=spec)
    obj = namespace[name]
    if isinstance(obj, FuzzySystem):
        return obj if obj.source else dataclasses.replace(obj, source=spec)
    if not _is_rule_base(obj):
        raise RuleFileError(
            f"{name} is a {type(obj).__name__}, expected a skfuzzy.control.ControlSystem", file=p
        )
    try:
        system = from_skfuzzy(obj, name=name)
    except ValueError as exc:
        raise RuleFileError(f"{name}: {exc}", file=p) from None
    return dataclasses.replace(system, source=spec)


def _is_rule_base(obj: object) -> bool:
    from skfuzzy import control as ctrl

    return isinstance(obj, (ctrl.ControlSystem, FuzzySystem))
