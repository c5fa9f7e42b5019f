"""Membership functions (linguistic terms) and the output functions of Takagi-Sugeno systems.

Every term is a :class:`Term`: a name, a ``kind`` and a tuple of parameters in the
order MATLAB's Fuzzy Logic Toolbox uses where MATLAB has the shape (``trimf [a b c]``,
``gaussmf [sigma c]``, ``gbellmf [a b c]``, ``sigmf [a c]``, ...) and fuzzylite's order
for the shapes only fuzzylite has (``ramp [start end]``, ``concave [inflection end]``,
``cosine [center width]``, ``spike [center width]``, ``rectangle [start end]``,
``binary [start direction]``, ``discrete [x1 y1 x2 y2 ...]``).  ``height`` scales the
shape (fuzzylite's optional last parameter).

Formulas, with ``x`` the input (all vectorised over numpy arrays of any shape):

=============  =================================================================================
kind           membership
=============  =================================================================================
trimf          ``max(min((x-a)/(b-a), (c-x)/(c-b)), 0)``, 1 at ``x == b``
trapmf         ``max(min((x-a)/(b-a), 1, (d-x)/(d-c)), 0)``
gaussmf        ``exp(-(x-c)^2 / (2 sigma^2))``
gauss2mf       left Gaussian ``(s1, c1)`` for ``x <= c1`` times right ``(s2, c2)`` for ``x >= c2``
gbellmf        ``1 / (1 + |(x-c)/a|^(2b))``
sigmf          ``1 / (1 + exp(-a (x-c)))``
dsigmf         ``|sigmf(a1, c1) - sigmf(a2, c2)|``
psigmf         ``sigmf(a1, c1) * sigmf(a2, c2)``
smf            0 below a, ``2((x-a)/(b-a))^2`` to the midpoint, ``1-2((x-b)/(b-a))^2`` to b, then 1
zmf            ``1 - smf``
pimf           ``smf(a, b) * zmf(c, d)``
ramp           linear from 0 at ``start`` to 1 at ``end`` (either direction), flat outside
rectangle      1 on ``[start, end]``, else 0
concave        ``(e-i)/(2e-i-x)`` for ``x < e`` when ``i <= e`` (mirrored when ``i > e``), else 1
cosine         ``0.5 (1 + cos(2 pi (x-c)/w))`` on ``[c-w/2, c+w/2]``, else 0
spike          ``exp(-|10 (x-c)/w|)``
binary         1 for ``x >= start`` when ``direction > start`` (``x <= start`` when below), else 0
discrete       linear interpolation of the points, constant beyond the ends
constant       the value ``c`` (Takagi-Sugeno zero order)
linear         ``c1 v1 + ... + cn vn + k`` over the input values (Takagi-Sugeno first order)
function       a fuzzylite formula over inputs, outputs and ``x`` (the rule strength)
=============  =================================================================================
"""

from __future__ import annotations

import ast
import functools
import itertools
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

__all__ = [
    "FORMULA_FUNCTIONS",
    "FUNCTION_KINDS",
    "MF_KINDS",
    "MONOTONIC_KINDS",
    "PiecewiseLinear",
    "Term",
    "parse_formula",
]

FloatArray = npt.NDArray[np.float64]
_MF = Callable[[FloatArray, tuple[float, ...]], FloatArray]


def _div(num: FloatArray | float, den: FloatArray | float) -> FloatArray:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.asarray(np.divide(num, den), dtype=np.float64)


def _trimf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    a, b, c = p
    y = np.zeros_like(x)
    if a != b:
        y = np.where((a < x) & (x < b), _div(x - a, b - a), y)
    if b != c:
        y = np.where((b < x) & (x < c), _div(c - x, c - b), y)
    if a == -np.inf:
        y = np.where(x < b, 1.0, y)
    if c == np.inf:
        y = np.where(x > b, 1.0, y)
    return np.where(x == b, 1.0, y)


def _trapmf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    a, b, c, d = p
    if a == -np.inf:
        y1 = np.ones_like(x)
    else:
        y1 = np.where(x >= b, 1.0, np.where(x < a, 0.0, _div(x - a, b - a)))
    if d == np.inf:
        y2 = np.ones_like(x)
    else:
        y2 = np.where(x <= c, 1.0, np.where(x > d, 0.0, _div(d - x, d - c)))
    return np.asarray(np.minimum(y1, y2), dtype=np.float64)


def _gauss(x: FloatArray, sigma: float, c: float) -> FloatArray:
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        return np.asarray(np.exp(-((x - c) ** 2) / (2.0 * sigma**2)), dtype=np.float64)


def _gaussmf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    return _gauss(x, p[0], p[1])


def _gauss2mf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    s1, c1, s2, c2 = p
    left = np.where(x <= c1, _gauss(x, s1, c1), 1.0)
    right = np.where(x >= c2, _gauss(x, s2, c2), 1.0)
    return np.asarray(left * right, dtype=np.float64)


def _gbellmf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    a, b, c = p
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.asarray(1.0 / (1.0 + np.abs((x - c) / a) ** (2.0 * b)), dtype=np.float64)


def _sig(x: FloatArray, a: float, c: float) -> FloatArray:
    with np.errstate(over="ignore", invalid="ignore"):
        return np.asarray(1.0 / (1.0 + np.exp(-a * (x - c))), dtype=np.float64)


def _sigmf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    return _sig(x, p[0], p[1])


def _dsigmf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    return np.abs(_sig(x, p[0], p[1]) - _sig(x, p[2], p[3]))


def _psigmf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    return _sig(x, p[0], p[1]) * _sig(x, p[2], p[3])


def _smf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    a, b = p
    if a >= b:  # MATLAB: a step at the midpoint
        return np.where(x >= 0.5 * (a + b), 1.0, 0.0)
    mid = 0.5 * (a + b)
    rise = 2.0 * ((x - a) / (b - a)) ** 2
    top = 1.0 - 2.0 * ((x - b) / (b - a)) ** 2
    return np.where(x <= a, 0.0, np.where(x <= mid, rise, np.where(x < b, top, 1.0)))


def _zmf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    a, b = p
    if a >= b:
        return np.where(x <= 0.5 * (a + b), 1.0, 0.0)
    mid = 0.5 * (a + b)
    top = 1.0 - 2.0 * ((x - a) / (b - a)) ** 2
    fall = 2.0 * ((x - b) / (b - a)) ** 2
    return np.where(x <= a, 1.0, np.where(x < mid, top, np.where(x < b, fall, 0.0)))


def _pimf(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    return _smf(x, p[0:2]) * _zmf(x, p[2:4])


def _ramp(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    s, e = p
    if s < e:
        return np.where(x <= s, 0.0, np.where(x >= e, 1.0, _div(x - s, e - s)))
    if s > e:
        return np.where(x >= s, 0.0, np.where(x <= e, 1.0, _div(s - x, s - e)))
    return np.full_like(x, np.nan)


def _rectangle(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    s, e = min(p), max(p)
    return np.where((s <= x) & (x <= e), 1.0, 0.0)


def _concave(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    i, e = p
    if i <= e:
        return np.where(x < e, _div(e - i, 2.0 * e - i - x), 1.0)
    return np.where(x > e, _div(i - e, i - 2.0 * e + x), 1.0)


def _cosine(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    c, w = p
    inside = (x >= c - 0.5 * w) & (x <= c + 0.5 * w)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = 0.5 * (1.0 + np.cos(2.0 / w * np.pi * (x - c)))
    return np.where(inside, y, 0.0)


def _spike(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    c, w = p
    with np.errstate(divide="ignore", invalid="ignore", under="ignore"):
        return np.asarray(np.exp(-np.abs(10.0 / w * (x - c))), dtype=np.float64)


def _binary(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    s, d = p
    on = ((d > s) & (x >= s)) | ((d < s) & (x <= s))
    return np.where(on, 1.0, 0.0)


def _discrete(x: FloatArray, p: tuple[float, ...]) -> FloatArray:
    xs = np.asarray(p[0::2], dtype=np.float64)
    ys = np.asarray(p[1::2], dtype=np.float64)
    return np.asarray(np.interp(x, xs, ys), dtype=np.float64)


#: Membership function of each kind, and its parameter count (None: any even count >= 2).
MF_KINDS: Final[dict[str, tuple[_MF, int | None]]] = {
    "trimf": (_trimf, 3),
    "trapmf": (_trapmf, 4),
    "gaussmf": (_gaussmf, 2),
    "gauss2mf": (_gauss2mf, 4),
    "gbellmf": (_gbellmf, 3),
    "sigmf": (_sigmf, 2),
    "dsigmf": (_dsigmf, 4),
    "psigmf": (_psigmf, 4),
    "smf": (_smf, 2),
    "zmf": (_zmf, 2),
    "pimf": (_pimf, 4),
    "ramp": (_ramp, 2),
    "rectangle": (_rectangle, 2),
    "concave": (_concave, 2),
    "cosine": (_cosine, 2),
    "spike": (_spike, 2),
    "binary": (_binary, 2),
    "discrete": (_discrete, None),
}

#: Output functions of Takagi-Sugeno systems.
FUNCTION_KINDS: Final[frozenset[str]] = frozenset({"constant", "linear", "function"})

#: Functions a ``function`` term's formula may call (fuzzylite's names), vectorised.
FORMULA_FUNCTIONS: Final[dict[str, Callable[..., Any]]] = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "asin": np.arcsin,
    "acos": np.arccos,
    "atan": np.arctan,
    "atan2": np.arctan2,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "tanh": np.tanh,
    "exp": np.exp,
    "log": np.log,
    "log10": np.log10,
    "log1p": np.log1p,
    "sqrt": np.sqrt,
    "fabs": np.abs,
    "abs": np.abs,
    "pow": np.power,
    "fmod": np.fmod,
    "min": np.minimum,
    "max": np.maximum,
    "floor": np.floor,
    "ceil": np.ceil,
    "round": np.round,
}
_FORMULA_CONSTANTS: Final[dict[str, float]] = {"pi": math.pi, "e": math.e}
_BINOPS: Final[dict[type, Callable[[Any, Any], Any]]] = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
    ast.Mod: np.fmod,
}


_BINARY_FUNCTIONS: Final[frozenset[str]] = frozenset({"atan2", "pow", "fmod", "min", "max"})


def _depth(node: ast.AST) -> int:
    stack = [(node, 1)]
    deepest = 0
    while stack:
        n, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((c, d + 1) for c in ast.iter_child_nodes(n))
    return deepest


@functools.lru_cache(maxsize=256)
def parse_formula(formula: str) -> tuple[ast.expr, frozenset[str]]:
    """Parse a fuzzylite formula (``^`` is the power) into a checked tree and its variable names.

    Raises
    ------
    ValueError
        For syntax errors and anything but numbers, variables, ``+ - * / ^ %`` and calls
        of :data:`FORMULA_FUNCTIONS`.
    """
    if len(formula) > 2000:
        raise ValueError(f"formula of {len(formula)} characters is too long (2000 at most)")
    try:
        with warnings.catch_warnings():
            # "1e" or "0b2" make Python warn before failing; the text is data, not code.
            warnings.simplefilter("error", SyntaxWarning)
            tree = ast.parse(formula.replace("^", "**"), mode="eval").body
    except (SyntaxError, SyntaxWarning, RecursionError, MemoryError, ValueError):
        raise ValueError(f"formula {formula!r} is not an arithmetic expression") from None
    if _depth(tree) > 64:
        raise ValueError(f"formula {formula!r} nests deeper than 64 levels")
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FORMULA_FUNCTIONS or node.keywords:
                known = ", ".join(sorted(FORMULA_FUNCTIONS))
                raise ValueError(f"formula {formula!r}: calls only {known} (positional arguments)")
            arity = 2 if node.func.id in _BINARY_FUNCTIONS else 1
            if len(node.args) != arity or any(isinstance(a, ast.Starred) for a in node.args):
                raise ValueError(f"formula {formula!r}: {node.func.id} takes {arity} argument(s)")
        elif isinstance(node, ast.Name):
            if node.id not in FORMULA_FUNCTIONS and node.id not in _FORMULA_CONSTANTS:
                names.add(node.id)
        elif isinstance(node, ast.Constant):
            if not isinstance(node.value, (int, float)) or isinstance(node.value, bool):
                raise ValueError(f"formula {formula!r}: only numbers are allowed as constants")
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINOPS:
                raise ValueError(f"formula {formula!r}: operator {type(node.op).__name__} is not allowed")
        elif isinstance(node, ast.UnaryOp):
            if not isinstance(node.op, (ast.UAdd, ast.USub)):
                raise ValueError(f"formula {formula!r}: operator {type(node.op).__name__} is not allowed")
        elif not isinstance(node, (ast.Load, ast.operator, ast.unaryop)):
            raise ValueError(f"formula {formula!r}: {type(node).__name__} is not allowed")
    return tree, frozenset(names)


def _eval_formula(node: ast.expr, env: Mapping[str, Any]) -> Any:
    if isinstance(node, ast.Constant):
        return float(node.value)  # type: ignore[arg-type]  # parse_formula admits numbers only
    if isinstance(node, ast.Name):
        if node.id in env:
            return env[node.id]
        return _FORMULA_CONSTANTS[node.id]
    if isinstance(node, ast.UnaryOp):
        v = _eval_formula(node.operand, env)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](_eval_formula(node.left, env), _eval_formula(node.right, env))
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    return FORMULA_FUNCTIONS[node.func.id](*[_eval_formula(a, env) for a in node.args])


#: Shapes with an inverse, used by Tsukamoto inference (fuzzylite's weighted average).
MONOTONIC_KINDS: Final[frozenset[str]] = frozenset({"ramp", "sigmf", "smf", "zmf", "concave"})


@dataclass(frozen=True, slots=True)
class PiecewiseLinear:
    """Exact piecewise-linear form of a term: ``numpy.interp(x, xs, ys, left, right)``."""

    xs: tuple[float, ...]
    ys: tuple[float, ...]
    left: float
    right: float


@dataclass(frozen=True, slots=True)
class Term:
    """One linguistic term (or Takagi-Sugeno output function).

    Parameters
    ----------
    name : str
        The term's name, unique within its variable.
    kind : str
        A key of :data:`MF_KINDS`, or ``"constant"`` / ``"linear"``.
    params : tuple of float
        Parameters in the order of the module table.
    height : float
        Scale of the shape (1 unless a fuzzylite file gives one).
    formula : str
        For ``kind="function"`` only: fuzzylite's formula over the input and output
        names (and ``x``, the rule strength), e.g. ``sin(inputX)/inputX``; see
        :func:`parse_formula`.
    """

    name: str
    kind: str
    params: tuple[float, ...]
    height: float = 1.0
    formula: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(float(v) for v in self.params))
        object.__setattr__(self, "height", float(self.height))
        if (self.kind == "function") != bool(self.formula):
            raise ValueError(f"term {self.name!r}: a formula goes with kind 'function' (and only there)")
        if self.kind == "function":
            if self.params:
                raise ValueError(f"term {self.name!r}: a function term has a formula, not parameters")
            parse_formula(self.formula)
            return
        if self.kind in FUNCTION_KINDS:
            if self.kind == "constant" and len(self.params) != 1:
                raise ValueError(f"term {self.name!r}: constant takes 1 parameter, got {len(self.params)}")
            if self.kind == "linear" and len(self.params) < 1:
                raise ValueError(f"term {self.name!r}: linear needs at least 1 coefficient")
            return
        if self.kind not in MF_KINDS:
            known = ", ".join([*MF_KINDS, *sorted(FUNCTION_KINDS)])
            raise ValueError(
                f"term {self.name!r}: unknown membership function {self.kind!r}; expected one of {known}"
            )
        count = MF_KINDS[self.kind][1]
        if count is None:
            if len(self.params) < 2 or len(self.params) % 2:
                raise ValueError(
                    f"term {self.name!r}: discrete takes pairs x y, got {len(self.params)} numbers"
                )
            xs = self.params[0::2]
            if any(b < a for a, b in itertools.pairwise(xs)):
                raise ValueError(f"term {self.name!r}: discrete x values must be ascending, got {xs}")
        elif len(self.params) != count:
            raise ValueError(
                f"term {self.name!r}: {self.kind} takes {count} parameters, got {len(self.params)}"
            )
        if not all(np.isfinite(v) or (self.kind in ("trimf", "trapmf")) for v in self.params):
            raise ValueError(f"term {self.name!r}: parameters must be finite, got {self.params}")
        if any(np.isnan(v) for v in self.params):
            raise ValueError(f"term {self.name!r}: parameters must not be NaN, got {self.params}")
        self._check_shape()

    def _check_shape(self) -> None:
        """Refuse parameters MATLAB's own functions refuse (the shape would be undefined)."""
        p = self.params
        if self.kind in ("trimf", "trapmf") and any(b < a for a, b in itertools.pairwise(p)):
            order = "a <= b <= c" if self.kind == "trimf" else "a <= b <= c <= d"
            raise ValueError(f"term {self.name!r}: {self.kind} needs {order}, got {p}")
        # gaussmf/gauss2mf divide by sigma^2 and gbellmf by a: zero makes 0/0 at the centre.
        zero = {"gaussmf": (0,), "gauss2mf": (0, 2), "gbellmf": (0,)}.get(self.kind, ())
        if any(p[i] == 0 for i in zero):
            what = "a" if self.kind == "gbellmf" else "sigma"
            raise ValueError(f"term {self.name!r}: {self.kind} needs {what} != 0, got {p}")

    @property
    def is_function(self) -> bool:
        """True for Takagi-Sugeno output functions (``constant``, ``linear``, ``function``)."""
        return self.kind in FUNCTION_KINDS

    @property
    def formula_names(self) -> frozenset[str]:
        """Variable names a ``function`` term's formula reads (empty for other kinds)."""
        return parse_formula(self.formula)[1] if self.kind == "function" else frozenset()

    def evaluate_formula(self, env: Mapping[str, npt.ArrayLike]) -> FloatArray:
        """A ``function`` term's value with the variables in ``env`` (arrays broadcast).

        Raises
        ------
        ValueError
            When ``env`` lacks a name the formula reads.
        """
        tree, names = parse_formula(self.formula)
        missing = sorted(names - set(env))
        if missing:
            raise ValueError(f"term {self.name!r}: formula {self.formula!r} needs {', '.join(missing)}")
        with np.errstate(all="ignore"):
            return np.asarray(_eval_formula(tree, env), dtype=np.float64)

    def membership(self, x: npt.ArrayLike) -> FloatArray:
        """Membership degree at ``x``.

        Parameters
        ----------
        x : array_like, shape (...)
            Values of the variable.

        Returns
        -------
        ndarray, shape (...)
            Degrees (``height`` times the shape).  For a ``constant`` term, the constant
            (fuzzylite's convention).
        """
        xa = np.asarray(x, dtype=np.float64)
        if self.kind == "constant":
            return np.full_like(xa, self.params[0])
        if self.kind in ("linear", "function"):
            raise ValueError(f"term {self.name!r}: a {self.kind} term needs the input values; use value()")
        fn = MF_KINDS[self.kind][0]
        y = fn(xa, self.params)
        if self.height != 1.0:
            y = y * self.height
        return np.where(np.isnan(xa), np.nan, y)

    def value(self, inputs: Sequence[npt.ArrayLike]) -> FloatArray:
        """Takagi-Sugeno output value for the given input values.

        Parameters
        ----------
        inputs : sequence of array_like, each shape (...)
            The values of the system's inputs, in order.

        Returns
        -------
        ndarray, shape (...)
            ``c`` for a constant; ``sum(c_i v_i) + k`` for a linear term (the constant
            ``k`` is optional, as in fuzzylite).
        """
        if self.kind == "constant":
            return np.asarray(self.params[0], dtype=np.float64)
        if self.kind != "linear":
            raise ValueError(f"term {self.name!r}: {self.kind} is not an output function")
        n = len(inputs)
        if len(self.params) not in (n, n + 1):
            raise ValueError(
                f"term {self.name!r}: linear needs {n} coefficients and an optional constant "
                f"(one per input), got {len(self.params)}"
            )
        total: FloatArray = np.asarray(self.params[n] if len(self.params) > n else 0.0, dtype=np.float64)
        for c, v in zip(self.params[:n], inputs, strict=True):
            total = total + c * np.asarray(v, dtype=np.float64)
        return total

    def tsukamoto(self, degree: npt.ArrayLike) -> FloatArray:
        """The value ``z`` with ``membership(z) == degree``, for monotonic shapes.

        Parameters
        ----------
        degree : array_like, shape (...)
            Activation degrees in ``(0, height]``.
        """
        w = np.asarray(degree, dtype=np.float64)
        h = self.height
        p = self.params
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.kind == "ramp":
                return np.asarray(p[0] + (p[1] - p[0]) * w / h, dtype=np.float64)
            if self.kind == "sigmf":
                return np.asarray(p[1] + np.log(h / w - 1.0) / -p[0], dtype=np.float64)
            if self.kind == "concave":
                return np.asarray(h * (p[0] - p[1]) / w + 2.0 * p[1] - p[0], dtype=np.float64)
            s, e = p[0], p[1] if len(p) > 1 else p[0]
            if self.kind == "smf":
                return np.where(
                    w <= h / 2.0, s + (e - s) * np.sqrt(w / (2 * h)), e - (e - s) * np.sqrt((h - w) / (2 * h))
                )
            if self.kind == "zmf":
                return np.where(
                    w <= h / 2.0, e - (e - s) * np.sqrt(w / (2 * h)), s + (e - s) * np.sqrt((h - w) / (2 * h))
                )
        raise ValueError(f"term {self.name!r}: {self.kind} is not monotonic, it has no Tsukamoto inverse")

    def piecewise_linear(self) -> PiecewiseLinear | None:
        """The exact piecewise-linear form, for trimf/trapmf/ramp/discrete; None otherwise."""
        p, h = self.params, self.height
        if not all(np.isfinite(v) for v in p):
            return None
        pts: list[tuple[float, float]]
        if self.kind == "trimf" and p[0] <= p[1] <= p[2]:
            pts = [(p[0], 0.0), (p[1], 1.0), (p[2], 0.0)]
            left, right = 0.0, 0.0
        elif self.kind == "trapmf" and p[0] <= p[1] <= p[2] <= p[3]:
            pts = [(p[0], 0.0), (p[1], 1.0), (p[2], 1.0), (p[3], 0.0)]
            left, right = 0.0, 0.0
        elif self.kind == "ramp" and p[0] != p[1]:
            lo, hi = sorted(p)
            pts = [(p[0], 0.0), (p[1], 1.0)] if p[0] < p[1] else [(p[1], 1.0), (p[0], 0.0)]
            left, right = (0.0, 1.0) if p[0] < p[1] else (1.0, 0.0)
            del lo, hi
        elif self.kind == "discrete":
            xs = p[0::2]
            if len(set(xs)) != len(xs):
                return None
            pts = list(zip(xs, p[1::2], strict=True))
            left, right = pts[0][1], pts[-1][1]
        else:
            return None
        # Drop a zero-width edge: the vertex keeps the top value and the jump goes to left/right.
        if len(pts) >= 2 and pts[0][0] == pts[1][0]:
            pts = pts[1:]
        if len(pts) >= 2 and pts[-1][0] == pts[-2][0]:
            pts = pts[:-1]
        merged: list[tuple[float, float]] = []
        for x, y in pts:
            if merged and merged[-1][0] == x:
                if merged[-1][1] != y:
                    return None
                continue
            merged.append((x, y))
        return PiecewiseLinear(
            xs=tuple(x for x, _ in merged),
            ys=tuple(y * h for _, y in merged),
            left=left * h,
            right=right * h,
        )
