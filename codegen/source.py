"""What codegen needs of a rule base, and a wrapper for plain functions.

codegen only needs the input and output names and ranges and a vectorised
``evaluate(**inputs) -> {output name: ndarray}``.  ``fuzzy.FuzzySystem`` has exactly
that shape; :class:`FunctionSystem` wraps an analytic surface the same way (used for
tests whose exact answer is known, and for surfaces that are not rule bases).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

__all__ = ["FunctionSystem", "RuleBase", "Variable", "default_rules_file", "load_rules", "variables"]


@runtime_checkable
class Variable(Protocol):
    """A named input or output with a ``(lo, hi)`` range."""

    @property
    def name(self) -> str:
        """The variable's name."""
        ...

    @property
    def range(self) -> Any:
        """``(lo, hi)``, any two-element sequence of numbers."""
        ...


@runtime_checkable
class RuleBase(Protocol):
    """The part of ``fuzzy.FuzzySystem`` that codegen uses."""

    @property
    def inputs(self) -> Sequence[Any]:
        """Input variables (each a :class:`Variable`), in order."""
        ...

    @property
    def outputs(self) -> Sequence[Any]:
        """Output variables (each a :class:`Variable`), in order."""
        ...

    def evaluate(self, **inputs: Any) -> Mapping[str, Any]:
        """Every output for broadcast input arrays, keyed by output name."""
        ...


@dataclass(frozen=True, slots=True)
class _Var:
    name: str
    range: tuple[float, float]


class FunctionSystem:
    """A rule-base stand-in made of plain vectorised functions.

    Parameters
    ----------
    inputs : sequence of (name, (lo, hi))
    outputs : mapping of name -> ((lo, hi), function)
        Each function takes the input arrays as keyword arguments (broadcast, shape (...))
        and returns an array of the same shape.
    """

    def __init__(
        self,
        inputs: Sequence[tuple[str, tuple[float, float]]],
        outputs: Mapping[str, tuple[tuple[float, float], Callable[..., npt.ArrayLike]]],
    ) -> None:
        self.inputs = tuple(_Var(n, (float(r[0]), float(r[1]))) for n, r in inputs)
        self.outputs = tuple(_Var(n, (float(r[0]), float(r[1]))) for n, (r, _) in outputs.items())
        self._functions = {n: f for n, (_, f) in outputs.items()}

    def evaluate(self, **inputs: Any) -> dict[str, npt.NDArray[np.float64]]:
        """Every output at broadcast inputs, shape (...) each."""
        names = [v.name for v in self.inputs]
        if sorted(inputs) != sorted(names):
            raise ValueError(f"FunctionSystem.evaluate needs inputs {names}, got {sorted(inputs)}")
        arrays = np.broadcast_arrays(*(np.asarray(inputs[n], dtype=float) for n in names))
        kw = dict(zip(names, arrays, strict=True))
        return {
            n: np.asarray(f(**kw), dtype=float) * np.ones(arrays[0].shape) for n, f in self._functions.items()
        }


def variables(vars_: Sequence[Any], what: str) -> list[tuple[str, tuple[float, float]]]:
    """``(name, (lo, hi))`` of each variable; a clear error when one lacks a usable range."""
    out: list[tuple[str, tuple[float, float]]] = []
    for v in vars_:
        name = getattr(v, "name", None)
        rng = getattr(v, "range", None)
        try:
            lo, hi = (float(r) for r in rng)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            raise ValueError(f"{what} {name!r}: expected a (lo, hi) range, got {rng!r}") from None
        if not isinstance(name, str):
            raise ValueError(f"{what} variable without a name: {v!r}")
        out.append((name, (lo, hi)))
    return out


def load_rules(path: str | Path) -> RuleBase:
    """Load a rule file (or ``FILE.py:NAME``) with ``fuzzy.load`` (format from the extension).

    Raises
    ------
    OSError
        The file does not exist.
    ValueError
        The fuzzy package has no loader, or the file is malformed (fuzzy's own message).
    """
    from fuzzy.io import split_spec

    p = split_spec(path)[0]  # FILE.py:NAME names a Python file (fuzzy.io.load runs it)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such rule file")
    loader = _fuzzy_attr("load")
    if loader is None:
        raise ValueError(f"{p}: this fuzzy package has no rule-file loader (fuzzy.load)")
    system: RuleBase = loader(path)
    return system


def _fuzzy_attr(name: str) -> Any:
    """``fuzzy.<name>``, or ``fuzzy.io.<name>`` where the package does not re-export it; None if neither."""
    import importlib

    import fuzzy

    found = getattr(fuzzy, name, None)
    if found is None:
        try:
            found = getattr(importlib.import_module("fuzzy.io"), name, None)
        except ImportError:
            found = None
    return found


def default_rules_file() -> Path:
    """The packaged default rule base (``fuzzy.default_rules_path()``)."""
    finder = _fuzzy_attr("default_rules_path")
    if finder is None:
        raise ValueError("this fuzzy package ships no default rule base (fuzzy.default_rules_path)")
    return Path(finder())
