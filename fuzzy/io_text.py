"""What the text formats (FLL and FCL) share: fuzzylite's term and norm names, and rule text.

Rule text: ``if A then C [with w]`` where ``A`` is propositions ``variable is [hedges]
term`` joined by ``and``/``or`` with parentheses (``and`` binds tighter than ``or``;
chains of one connective become one :class:`fuzzy.Connective`), and ``C`` is
conclusions ``variable is [hedges] term`` joined by ``and``.  ``variable is any`` is the
always-true proposition.  Keywords are case-insensitive (FCL writes ``IF``/``THEN``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Final

from fuzzy.defuzz import FUZZYLITE_MACHEPS
from fuzzy.errors import RuleFileError
from fuzzy.model import HEDGES, Conclusion, Connective, Expression, Proposition, Rule, RuleBlock
from fuzzy.terms import Term

__all__ = [
    "FL_SNORMS",
    "FL_TNORMS",
    "MAX_RULE_NESTING",
    "fl_block",
    "fl_function",
    "fl_term",
    "fmt",
    "format_rule",
    "num",
    "parse_rule",
    "term_params",
]

#: fuzzylite term name -> (kind, permutation of the fuzzylite parameters into fuzzytrack order)
FL_TERMS: Final[dict[str, tuple[str, tuple[int, ...] | None]]] = {
    "Triangle": ("trimf", (0, 1, 2)),
    "Trapezoid": ("trapmf", (0, 1, 2, 3)),
    "Gaussian": ("gaussmf", (1, 0)),
    "GaussianProduct": ("gauss2mf", (1, 0, 3, 2)),
    "Bell": ("gbellmf", (1, 2, 0)),
    "Sigmoid": ("sigmf", (1, 0)),
    "SigmoidDifference": ("dsigmf", (1, 0, 2, 3)),
    "SigmoidProduct": ("psigmf", (1, 0, 2, 3)),
    "PiShape": ("pimf", (0, 1, 2, 3)),
    "SShape": ("smf", (0, 1)),
    "ZShape": ("zmf", (0, 1)),
    "Ramp": ("ramp", (0, 1)),
    "Rectangle": ("rectangle", (0, 1)),
    "Concave": ("concave", (0, 1)),
    "Cosine": ("cosine", (0, 1)),
    "Spike": ("spike", (0, 1)),
    "Binary": ("binary", (0, 1)),
    "Discrete": ("discrete", None),
    "Constant": ("constant", (0,)),
    "Linear": ("linear", None),
}
_KIND_TO_FL: Final[dict[str, str]] = {kind: name for name, (kind, _) in FL_TERMS.items()}

FL_TNORMS: Final[dict[str, str]] = {
    "Minimum": "min",
    "AlgebraicProduct": "prod",
    "BoundedDifference": "bounded_difference",
    "DrasticProduct": "drastic_product",
    "EinsteinProduct": "einstein_product",
    "HamacherProduct": "hamacher_product",
    "NilpotentMinimum": "nilpotent_minimum",
}
FL_SNORMS: Final[dict[str, str]] = {
    "Maximum": "max",
    "AlgebraicSum": "probor",
    "BoundedSum": "bounded_sum",
    "DrasticSum": "drastic_sum",
    "EinsteinSum": "einstein_sum",
    "HamacherSum": "hamacher_sum",
    "NilpotentMaximum": "nilpotent_maximum",
    "NormalizedSum": "normalized_sum",
    "UnboundedSum": "sum",
}


def num(text: str) -> float:
    """A number as fuzzylite writes it (``nan``, ``inf``, ``-inf`` included)."""
    t = text.strip().lower()
    if t in ("inf", "+inf"):
        return math.inf
    if t == "-inf":
        return -math.inf
    if t == "nan":
        return math.nan
    return float(t)


def fmt(v: float) -> str:
    """Shortest text that reads back as the same float."""
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == int(v) and abs(v) < 1e16:
        return str(int(v))
    return repr(float(v))


def fl_term(name: str, type_name: str, values: list[float], err: Callable[[str, str], RuleFileError]) -> Term:
    """Build a term from fuzzylite's ``type p1 p2 ... [height]``; ``err(expected, got)`` makes the error."""
    if type_name not in FL_TERMS:
        raise err(f"a term type ({', '.join(FL_TERMS)})", type_name)
    kind, order = FL_TERMS[type_name]
    height = 1.0
    params = list(values)
    if kind == "discrete":
        if len(params) % 2 == 1:
            height = params.pop()
    elif kind not in ("linear", "constant") and order is not None and len(params) == len(order) + 1:
        height = params.pop()
    if order is not None:
        if len(params) != len(order):
            raise err(f"{len(order)} parameters for {type_name}", " ".join(fmt(v) for v in values))
        params = [params[i] for i in order]
    try:
        return Term(name, kind, tuple(params), height)
    except ValueError as exc:
        raise err(
            f"valid parameters for {type_name}", f"{' '.join(fmt(v) for v in values)} ({exc})"
        ) from None


def fl_function(name: str, formula: str, err: Callable[[str, str], RuleFileError]) -> Term:
    """A fuzzylite ``Function`` term; ``err(expected, got)`` makes the error."""
    try:
        return Term(name, "function", (), formula=formula.strip())
    except ValueError as exc:
        raise err(
            "a formula of numbers, variables, + - * / ^ and functions", f"{formula.strip()} ({exc})"
        ) from None


def fl_block(rules: list[Rule], ops: list[str], name: str) -> RuleBlock:
    """A rule block with fuzzylite's semantics; ``ops`` is ``[conjunction, disjunction, implication]``.

    Rules fire above fuzzylite's ``macheps`` and carry conclusion hedges (neither is
    written in the file: both are implied by the format).
    """
    return RuleBlock(
        tuple(rules),
        ops[0],
        ops[1],
        ops[2],
        name=name,
        activation_threshold=FUZZYLITE_MACHEPS,
        carry_hedges=True,
    )


def term_params(t: Term) -> tuple[str, str]:
    """fuzzylite ``(type, "p1 p2 ... [height]")`` of a term (``Function`` and its formula)."""
    if t.kind == "function":
        return "Function", t.formula
    type_name = _KIND_TO_FL[t.kind]
    order = FL_TERMS[type_name][1]
    params = list(t.params)
    if order is not None:
        inverse = [0] * len(order)
        for pos, src in enumerate(order):
            inverse[src] = pos
        params = [t.params[inverse[i]] for i in range(len(order))]
    if t.height != 1.0:
        params.append(t.height)
    return type_name, " ".join(fmt(v) for v in params)


# ------------------------------------------------------------------------------ rules
_TOKEN = re.compile(r"\(|\)|[^\s()]+")

#: Deepest parenthesis nesting a rule may have (the parser and the engine recurse once
#: per level; hand-written rules need a handful).
MAX_RULE_NESTING: Final[int] = 50


class _Parser:
    def __init__(self, text: str, err: Callable[[str, str], RuleFileError]) -> None:
        self.tokens = _TOKEN.findall(text)
        self.pos = 0
        self.err = err
        self.text = text
        self.depth = 0

    def peek(self) -> str | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self, expected: str = "more rule text") -> str:
        tok = self.peek()
        if tok is None:
            raise self.err(f"{expected} at the end of {self.text!r}", "nothing")
        self.pos += 1
        return tok

    def expect(self, word: str) -> None:
        tok = self.take(f"'{word}'")
        if tok.lower() != word:
            raise self.err(f"'{word}'", tok)

    def proposition(self, stop: tuple[str, ...]) -> tuple[str, str, tuple[str, ...]]:
        var = self.take("a variable name")
        if var in ("(", ")") or var.lower() in ("and", "or", "then", "is", "with"):
            raise self.err("a variable name", var)
        self.expect("is")
        hedges: list[str] = []
        while True:
            tok = self.take(f"a term of {var!r}")
            low = tok.lower()
            if low in HEDGES:
                nxt = self.peek()
                if low == "any" and (nxt is None or nxt.lower() in stop or nxt == ")"):
                    return var, "", ("any",)
                hedges.append(low)
                continue
            if tok in ("(", ")") or low in ("and", "or", "then", "with"):
                raise self.err(f"a term of {var!r}", tok)
            return var, tok, tuple(hedges)

    def expr(self) -> Expression:
        parts = [self.conj()]
        while (self.peek() or "").lower() == "or":
            self.take()
            parts.append(self.conj())
        return parts[0] if len(parts) == 1 else Connective("or", tuple(parts))

    def conj(self) -> Expression:
        parts = [self.atom()]
        while (self.peek() or "").lower() == "and":
            self.take()
            parts.append(self.atom())
        flat: list[Expression] = []
        for p in parts:
            if isinstance(p, Connective) and p.op == "and" and len(parts) > 1:
                flat.extend(p.operands)
            else:
                flat.append(p)
        return flat[0] if len(flat) == 1 else Connective("and", tuple(flat))

    def atom(self) -> Expression:
        if self.peek() == "(":
            self.take()
            self.depth += 1
            if self.depth > MAX_RULE_NESTING:
                raise self.err(f"at most {MAX_RULE_NESTING} nested parentheses in a rule", "deeper nesting")
            e = self.expr()
            self.depth -= 1
            if self.take("')'") != ")":
                raise self.err("')'", self.tokens[self.pos - 1])
            return e
        var, term, hedges = self.proposition(("and", "or", "then"))
        return Proposition(var, term, hedges)


def parse_rule(text: str, err: Callable[[str, str], RuleFileError]) -> Rule:
    """Parse ``if ... then ... [with w]``; ``err(expected, got)`` builds the RuleFileError."""
    p = _Parser(text.strip().rstrip(";"), err)
    p.expect("if")
    antecedent = p.expr()
    p.expect("then")
    conclusions: list[Conclusion] = []
    weight = 1.0
    while True:
        var, term, hedges = p.proposition(("and", "with"))
        if not term:
            raise err(f"a term of {var!r} after 'is'", "any")
        conclusions.append(Conclusion(var, term, hedges))
        tok = p.peek()
        if tok is None:
            break
        if tok.lower() == "and":
            p.take()
            continue
        if tok.lower() == "with":
            p.take()
            w = p.take("a weight after 'with'")
            try:
                weight = num(w)
            except ValueError:
                raise err("a number after 'with'", w) from None
            if not 0 <= weight <= 1:
                raise err("a rule weight from 0 to 1 after 'with'", w)
            if p.peek() is not None:
                raise err("the end of the rule after the weight", " ".join(p.tokens[p.pos :]))
            break
        raise err("'and', 'with' or the end of the rule", tok)
    try:
        return Rule(antecedent, tuple(conclusions), weight)
    except ValueError as exc:
        raise err("a valid rule", f"{text} ({exc})") from None


def _format_expr(e: Expression, top: bool = True) -> str:
    if isinstance(e, Proposition):
        if not e.term:
            return f"{e.variable} is any"
        return " ".join([e.variable, "is", *e.hedges, e.term])
    inner = f" {e.op} ".join(_format_expr(o, top=False) for o in e.operands)
    return inner if top else f"({inner})"


def format_rule(rule: Rule, *, upper: bool = False) -> str:
    """The rule as text: ``if A then C [with w]`` (keywords upper-case for FCL)."""
    concl = " and ".join(" ".join([c.variable, "is", *c.hedges, c.term]) for c in rule.consequents)
    text = f"if {_format_expr(rule.antecedent)} then {concl}"
    if rule.weight != 1.0:
        text += f" with {fmt(rule.weight)}"
    if upper:
        text = re.sub(r"\b(if|then|with)\b", lambda m: m.group(1).upper(), text)
    return text
