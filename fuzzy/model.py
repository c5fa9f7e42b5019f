"""The rule-base model: variables, propositions, rules and rule blocks.

Plain frozen dataclasses that check themselves on construction; they carry no
evaluation state.  :class:`fuzzy.system.FuzzySystem` puts them together and
:mod:`fuzzy.engine` compiles them into an evaluation plan.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Final, Literal

from fuzzy.defuzz import Defuzzifier
from fuzzy.norms import SNORMS, TNORMS
from fuzzy.terms import MONOTONIC_KINDS, Term

__all__ = [
    "HEDGES",
    "Conclusion",
    "Connective",
    "Expression",
    "InputVariable",
    "NoRulePolicy",
    "OutputVariable",
    "Proposition",
    "Rule",
    "RuleBlock",
    "unique_names",
]

NoRulePolicy = Literal["default", "hold", "raise"]

#: Hedges a proposition may carry (fuzzylite's set; their maths: :func:`fuzzy.engine.hedge`).
HEDGES: Final[tuple[str, ...]] = ("not", "very", "somewhat", "extremely", "seldom", "any")


def _check_range(owner: str, rng: tuple[float, float], *, allow_empty: bool = False) -> tuple[float, float]:
    lo, hi = (float(rng[0]), float(rng[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and (lo < hi or (allow_empty and lo == hi))):
        raise ValueError(f"{owner}: range must be two finite numbers min < max, got {rng!r}")
    return lo, hi


def unique_names(owner: str, names: Sequence[str]) -> None:
    """Raise ValueError naming ``owner`` when a name of ``names`` repeats."""
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise ValueError(f"{owner}: name {n!r} is used twice")
        seen.add(n)


@dataclass(frozen=True, slots=True)
class InputVariable:
    """An input variable.

    Parameters
    ----------
    name : str
        Signal name, e.g. ``"x_offset_px"``.
    range : tuple of float
        ``(min, max)`` of the universe.
    terms : tuple of Term
        Its linguistic terms (membership functions).  Names should be unique; where a
        file repeats one (fuzzylite's MATLAB imports do), rules mean the first.
    lock_range : bool
        Clip input values to the range before fuzzification (fuzzylite's ``lock-range``);
        otherwise values outside are evaluated as they are.
    """

    name: str
    range: tuple[float, float]
    terms: tuple[Term, ...]
    lock_range: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "range", _check_range(f"input {self.name!r}", self.range))
        object.__setattr__(self, "terms", tuple(self.terms))
        for t in self.terms:
            if t.is_function:
                raise ValueError(f"input {self.name!r}: term {t.name!r} is an output function ({t.kind})")

    def term(self, name: str) -> Term:
        """The term called ``name``."""
        for t in self.terms:
            if t.name == name:
                return t
        raise KeyError(f"input {self.name!r} has no term {name!r}")


@dataclass(frozen=True, slots=True)
class OutputVariable:
    """An output variable.

    Parameters
    ----------
    name : str
        Signal name, e.g. ``"left_rate"``.
    range : tuple of float
        ``(min, max)`` of the universe; the integral defuzzifiers sample it.
    terms : tuple of Term
        Membership functions (Mamdani), or constant/linear functions (Takagi-Sugeno).
    defuzzifier : Defuzzifier
        Method and explicit sampling.
    aggregation : str
        S-norm that aggregates the implied sets (a key of :data:`fuzzy.norms.SNORMS`);
        ignored by the weighted defuzzifiers.
    default : float
        Value where no rule fired (policy ``"default"``, and ``"hold"`` before any value).
    no_rule : {'default', 'hold', 'raise'}
        The no-rule-fired policy (module docstring).
    lock_range : bool
        Clip the crisp output to the range.
    """

    name: str
    range: tuple[float, float]
    terms: tuple[Term, ...]
    defuzzifier: Defuzzifier = field(default_factory=Defuzzifier)
    aggregation: str = "max"
    default: float = math.nan
    no_rule: NoRulePolicy = "default"
    lock_range: bool = False

    def __post_init__(self) -> None:
        # A Takagi-Sugeno output never samples its range, so fuzzylite allows min == max.
        empty_ok = not self.defuzzifier.is_integral
        object.__setattr__(
            self, "range", _check_range(f"output {self.name!r}", self.range, allow_empty=empty_ok)
        )
        object.__setattr__(self, "terms", tuple(self.terms))
        d = float(self.default)
        # One NaN object, so that equal systems compare equal (tuples compare by identity first).
        object.__setattr__(self, "default", math.nan if math.isnan(d) else d)
        if self.aggregation not in SNORMS:
            raise ValueError(
                f"output {self.name!r}: unknown aggregation {self.aggregation!r}; "
                f"expected one of {', '.join(SNORMS)}"
            )
        if self.no_rule not in ("default", "hold", "raise"):
            raise ValueError(
                f"output {self.name!r}: no_rule must be 'default', 'hold' or 'raise', got {self.no_rule!r}"
            )
        for t in self.terms:
            if self.defuzzifier.is_integral and t.is_function:
                raise ValueError(
                    f"output {self.name!r}: term {t.name!r} is {t.kind}, which needs a weighted "
                    f"defuzzifier (wtaver/wtsum), not {self.defuzzifier.method}"
                )
            if not self.defuzzifier.is_integral and not t.is_function and t.kind not in MONOTONIC_KINDS:
                raise ValueError(
                    f"output {self.name!r}: term {t.name!r} ({t.kind}) has no value for a weighted "
                    "defuzzifier; expected constant, linear or a monotonic shape (Tsukamoto)"
                )

    def term(self, name: str) -> Term:
        """The term called ``name``."""
        for t in self.terms:
            if t.name == name:
                return t
        raise KeyError(f"output {self.name!r} has no term {name!r}")


@dataclass(frozen=True, slots=True)
class Proposition:
    """``variable is [hedges] term``; hedges are listed outermost first (``not very``)."""

    variable: str
    term: str
    hedges: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "hedges", tuple(self.hedges))
        for h in self.hedges:
            if h not in HEDGES:
                raise ValueError(f"unknown hedge {h!r}; expected one of {', '.join(HEDGES)}")
        if not self.term and self.hedges != ("any",):
            raise ValueError(f"proposition on {self.variable!r} needs a term (only 'is any' has none)")


@dataclass(frozen=True, slots=True)
class Connective:
    """``operands[0] and operands[1] and ...`` (or ``or``)."""

    op: Literal["and", "or"]
    operands: tuple[Expression, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "operands", tuple(self.operands))
        if self.op not in ("and", "or"):
            raise ValueError(f"connective must be 'and' or 'or', got {self.op!r}")
        if len(self.operands) < 2:
            raise ValueError("a connective needs at least two operands")


Expression = Proposition | Connective


@dataclass(frozen=True, slots=True)
class Conclusion:
    """``output is [hedges] term``.

    ``hedges`` modify the rule's strength (fuzzylite); ``complement`` replaces the term's
    membership by ``1 - mu`` (MATLAB's negative output index).
    """

    variable: str
    term: str
    hedges: tuple[str, ...] = ()
    complement: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "hedges", tuple(self.hedges))
        for h in self.hedges:
            if h not in HEDGES:
                raise ValueError(f"unknown hedge {h!r}; expected one of {', '.join(HEDGES)}")


@dataclass(frozen=True, slots=True)
class Rule:
    """``if antecedent then consequents [with weight]``."""

    antecedent: Expression
    consequents: tuple[Conclusion, ...]
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "consequents", tuple(self.consequents))
        object.__setattr__(self, "weight", float(self.weight))
        if not self.consequents:
            raise ValueError("a rule needs at least one conclusion")
        if not (math.isfinite(self.weight) and self.weight >= 0):
            raise ValueError(f"rule weight must be finite and >= 0, got {self.weight!r}")

    def propositions(self) -> Iterator[Proposition]:
        """The antecedent's propositions, left to right."""
        stack: list[Expression] = [self.antecedent]
        while stack:
            e = stack.pop()
            if isinstance(e, Proposition):
                yield e
            else:
                stack.extend(reversed(e.operands))


@dataclass(frozen=True, slots=True)
class RuleBlock:
    """Rules sharing their operators.

    Parameters
    ----------
    rules : tuple of Rule
    conjunction, disjunction : str
        T-norm for ``and``, S-norm for ``or`` (keys of :mod:`fuzzy.norms`).
    implication : str
        T-norm that cuts each conclusion's term with the rule strength (Mamdani).
    name : str
        Optional label (fuzzylite rule blocks have one).
    activation_threshold : float
        Strengths below this count as 0 (the rule does not fire).  fuzzylite triggers a
        rule only when its strength exceeds 0 by its ``macheps`` (1e-6), which matters
        for Takagi-Sugeno outputs with large linear terms; MATLAB uses 0.
    carry_hedges : bool
        fuzzylite 6 (C++) applies a conclusion's hedges to the strength it then passes to
        the next conclusion of the same rule, so ``then a is very x and b is y`` gives
        ``b`` the strength ``very(w)``; its reference data show it.  Off: each conclusion
        gets the rule strength with its own hedges only.
    """

    rules: tuple[Rule, ...]
    conjunction: str = "min"
    disjunction: str = "max"
    implication: str = "min"
    name: str = ""
    activation_threshold: float = 0.0
    carry_hedges: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "rules", tuple(self.rules))
        object.__setattr__(self, "activation_threshold", float(self.activation_threshold))
        if not (0.0 <= self.activation_threshold < 1.0):
            raise ValueError(
                f"rule block: activation_threshold must be in [0, 1), got {self.activation_threshold}"
            )
        for what, value, table in (
            ("conjunction", self.conjunction, TNORMS),
            ("disjunction", self.disjunction, SNORMS),
            ("implication", self.implication, TNORMS),
        ):
            if value not in table:
                raise ValueError(f"rule block: unknown {what} {value!r}; expected one of {', '.join(table)}")
