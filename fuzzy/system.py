"""The fuzzy inference system (:class:`FuzzySystem`): a model that evaluates itself.

Inference, for every input point at once (numpy arrays broadcast together, no Python
loop per point; the compiled plan that does steps 1-4 is :mod:`fuzzy.engine`):

1. Each proposition ``variable is [hedges] term`` gets the term's membership of the
   input value, hedges applied innermost first (``not very x`` is ``1 - x^2``):
   ``not`` ``1 - x``, ``very`` ``x^2``, ``somewhat`` ``sqrt(x)``, ``extremely``
   ``2x^2`` below 0.5 else ``1 - 2(1-x)^2``, ``seldom`` ``sqrt(x/2)`` below 0.5 else
   ``1 - sqrt((1-x)/2)``, ``any`` 1 (fuzzylite's hedges).
2. A rule's firing strength is its antecedent combined with its block's conjunction
   (AND) and disjunction (OR) norms (``and`` binds tighter than ``or``), times the rule
   weight.
3. Each conclusion ``output is term`` takes that strength (fuzzylite's consequent hedges
   act on the strength; MATLAB's negative output index, ``complement``, uses ``1 - mu``).
4. Mamdani outputs (integral defuzzifier): every conclusion's term is implied with its
   strength (the block's implication T-norm), the implied sets are aggregated with the
   output's S-norm and the result is defuzzified on the output's explicit samples
   (:mod:`fuzzy.defuzz`).  Takagi-Sugeno outputs (``wtaver``/``wtsum``): the
   conclusions' values (constant, linear, or the Tsukamoto inverse of a monotonic term)
   are averaged or summed with the strengths as weights.
5. Where no rule fired (all strengths of an output zero, or an empty set), the output's
   :data:`NoRulePolicy` decides: ``"default"`` gives the output's ``default`` value
   (MATLAB uses the middle of the range, fuzzylite ``nan``), ``"hold"`` keeps the last
   value computed (points of one call count as a time sequence in C order, as in
   fuzzylite's ``lock-previous``; before any value exists, ``default``) and ``"raise"``
   raises :class:`fuzzy.errors.NoRuleFiredError`.  ``lock_range`` then clips to the range.

The exact fast centroid of the common Mamdani case is described in :mod:`fuzzy.engine`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from fuzzy.engine import Plan
from fuzzy.errors import NoRuleFiredError
from fuzzy.model import InputVariable, OutputVariable, Rule, RuleBlock, unique_names

__all__ = ["FuzzySystem"]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

#: Points per block of the array path (keeps rules x points intermediates in cache).
_CHUNK: Final[int] = 1024


@dataclass
class _State:
    """Mutable per-system state: compiled plan and held outputs (not part of equality)."""

    plan: Plan | None = None
    held: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class FuzzySystem:
    """A fuzzy inference system: inputs, outputs and rule blocks.

    Build one with :func:`fuzzy.load` from a ``.fis``, ``.fcl`` or ``.fll`` file, or
    directly.  Equality compares the model (variables, terms, rules, operators,
    sampling), so a file round trip gives an equal system.

    Parameters
    ----------
    name : str
    inputs : tuple of InputVariable
    outputs : tuple of OutputVariable
    blocks : tuple of RuleBlock
    kind : {'mamdani', 'sugeno'}
        Informative (MATLAB's ``Type``); the semantics follow each output's defuzzifier.
    """

    name: str
    inputs: tuple[InputVariable, ...]
    outputs: tuple[OutputVariable, ...]
    blocks: tuple[RuleBlock, ...]
    kind: Literal["mamdani", "sugeno"] = "mamdani"
    source: str | None = field(default=None, compare=False)
    _state: _State = field(default_factory=_State, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        object.__setattr__(self, "blocks", tuple(self.blocks))
        if self.kind not in ("mamdani", "sugeno"):
            raise ValueError(f"system kind must be 'mamdani' or 'sugeno', got {self.kind!r}")
        if not self.inputs or not self.outputs:
            raise ValueError("a fuzzy system needs at least one input and one output")
        unique_names("system", [*(v.name for v in self.inputs), *(v.name for v in self.outputs)])
        ins = {v.name: v for v in self.inputs}
        outs = {v.name: v for v in self.outputs}
        for b, block in enumerate(self.blocks):
            for r, rule in enumerate(block.rules):
                where = f"rule {r + 1}" + (f" of block {b + 1}" if len(self.blocks) > 1 else "")
                for p in rule.propositions():
                    # An output in an antecedent (fuzzylite's chained systems) reads the
                    # activation of its term by the rules before this one.
                    owner: InputVariable | OutputVariable | None = ins.get(p.variable) or outs.get(p.variable)
                    if owner is None:
                        raise ValueError(f"{where}: {p.variable!r} is not a variable of the system")
                    if p.term and p.term not in {t.name for t in owner.terms}:
                        raise ValueError(f"{where}: {p.variable!r} has no term {p.term!r}")
                for c in rule.consequents:
                    if c.variable not in outs:
                        raise ValueError(f"{where}: {c.variable!r} is not an output variable")
                    if c.term not in {t.name for t in outs[c.variable].terms}:
                        raise ValueError(f"{where}: output {c.variable!r} has no term {c.term!r}")
        n = len(self.inputs)
        for o in self.outputs:
            for t in o.terms:
                if t.kind == "linear" and len(t.params) not in (n, n + 1):
                    raise ValueError(
                        f"output {o.name!r}: linear term {t.name!r} needs {n} or {n + 1} coefficients "
                        f"(one per input, then a constant), got {len(t.params)}"
                    )
                unknown = sorted(t.formula_names - set(ins) - set(outs) - {"x"})
                if unknown:
                    raise ValueError(
                        f"output {o.name!r}: formula of term {t.name!r} reads {', '.join(unknown)}, "
                        "which is no variable of the system (nor x, the rule strength)"
                    )

    # ----------------------------------------------------------------- access
    @property
    def rules(self) -> tuple[Rule, ...]:
        """All rules, block after block (the order of :meth:`activations`)."""
        return tuple(r for b in self.blocks for r in b.rules)

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs, in order."""
        return tuple(v.name for v in self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs, in order."""
        return tuple(v.name for v in self.outputs)

    def input(self, name: str) -> InputVariable:
        """The input called ``name``."""
        for v in self.inputs:
            if v.name == name:
                return v
        raise KeyError(f"system {self.name!r} has no input {name!r}")

    def output(self, name: str) -> OutputVariable:
        """The output called ``name``."""
        for v in self.outputs:
            if v.name == name:
                return v
        raise KeyError(f"system {self.name!r} has no output {name!r}")

    def reset(self) -> None:
        """Forget held outputs (policy ``"hold"``)."""
        self._state.held.clear()

    # ----------------------------------------------------------------- engine
    def _plan(self) -> Plan:
        if self._state.plan is None:
            self._state.plan = Plan(self)
        return self._state.plan

    def _prepare(self, values: Mapping[str, npt.ArrayLike]) -> tuple[list[FloatArray], tuple[int, ...]]:
        names = self.input_names
        unknown = [k for k in values if k not in names]
        if unknown:
            raise ValueError(
                f"system {self.name!r} has no input {unknown[0]!r}; its inputs are {', '.join(names)}"
            )
        missing = [k for k in names if k not in values]
        if missing:
            raise ValueError(f"missing input {missing[0]!r}; system {self.name!r} needs {', '.join(names)}")
        arrays = []
        for k in names:
            raw = np.asarray(values[k])
            if raw.dtype.kind not in "biuf":  # '12' (a str) or objects: refuse, never parse
                raise ValueError(f"input {k!r}: expected numbers, got {values[k]!r:.60}")
            arrays.append(raw.astype(np.float64))
        if all(a.ndim == 0 for a in arrays):
            shape: tuple[int, ...] = ()
            flat = [a.reshape(1) for a in arrays]
        else:
            try:
                b = np.broadcast_arrays(*arrays)
            except ValueError:
                shapes = ", ".join(f"{k}{a.shape}" for k, a in zip(names, arrays, strict=True))
                raise ValueError(f"inputs do not broadcast together: {shapes}") from None
            shape = b[0].shape
            flat = [np.ascontiguousarray(a).reshape(-1) for a in b]
        # New arrays, never the caller's: a contiguous input comes back as a view of itself.
        flat = [
            np.clip(a, v.range[0], v.range[1]) if v.lock_range else a
            for v, a in zip(self.inputs, flat, strict=True)
        ]
        return flat, shape

    def activations(self, **inputs: npt.ArrayLike) -> FloatArray:
        """Each rule's firing strength (antecedent degree times weight).

        Parameters
        ----------
        **inputs : array_like
            One value or array per input variable, broadcast together to shape (...).

        Returns
        -------
        ndarray, shape (n_rules, ...)
            Strengths in the order of :attr:`rules`.
        """
        xs, shape = self._prepare(inputs)
        strengths = self._plan().fire(xs)
        return np.concatenate(strengths, axis=0).reshape((len(self.rules), *shape))

    def evaluate(self, **inputs: npt.ArrayLike) -> dict[str, FloatArray]:
        """Crisp outputs for the given inputs.

        Parameters
        ----------
        **inputs : array_like
            One value or array per input variable (by name), broadcast together to
            shape (...).

        Returns
        -------
        dict of str to ndarray, each shape (...)
            One entry per output variable, in order.

        Raises
        ------
        ValueError
            For unknown or missing inputs, values that are not numbers (a string such as
            ``'12'`` is refused, not parsed), or shapes that do not broadcast.
        fuzzy.errors.NoRuleFiredError
            For an output with policy ``"raise"`` where no rule fired.

        Notes
        -----
        A NaN input (no measurement) gives NaN in every output at that point, whatever
        the no-rule policy.  Inputs outside a variable's range are evaluated there, as
        MATLAB's ``evalfis`` and fuzzylite do (the shapes extend beyond the range), unless
        the variable has ``lock_range`` (fuzzylite's clamp); :meth:`outside_range` lists
        them, and the CLI prints it as a warning.
        """
        point = self.evaluate_point(inputs)
        if point is not None:
            return {ov.name: np.asarray(v) for ov, v in zip(self.outputs, point, strict=True)}
        xs, shape = self._prepare(inputs)
        plan = self._plan()
        n = xs[0].shape[0]
        missing = np.zeros(n, dtype=bool)
        for x in xs:
            missing |= np.isnan(x)
        if plan.has_formulas:
            # Formulas may read outputs computed before them (fuzzylite's order): whole
            # arrays, one output after another, each after its no-rule policy.
            strengths = plan.fire(xs)
            done: dict[str, FloatArray] = {}
            for i, ov in enumerate(self.outputs):
                v, f = plan.output(i, xs, strengths, done)
                done[ov.name] = self._apply_policy(ov, v, f, missing)
            return {k: v.reshape(shape) for k, v in done.items()}
        values = [np.empty(n) for _ in self.outputs]
        fired = [np.empty(n, dtype=bool) for _ in self.outputs]
        # Chunks keep the (rules x points) intermediates in cache; the result is the same.
        for start in range(0, n, _CHUNK):
            part = [x[start : start + _CHUNK] for x in xs] if n > _CHUNK else xs
            strengths = plan.fire(part)
            for i in range(len(self.outputs)):
                v, f = plan.output(i, part, strengths)
                values[i][start : start + _CHUNK] = v
                fired[i][start : start + _CHUNK] = f
        out: dict[str, FloatArray] = {}
        for i, ov in enumerate(self.outputs):
            out[ov.name] = self._apply_policy(ov, values[i], fired[i], missing).reshape(shape)
        return out

    def outside_range(self, **inputs: npt.ArrayLike) -> tuple[str, ...]:
        """One line per input with values outside its range (empty when all are inside).

        :meth:`evaluate` evaluates such values where they are (module notes); this names
        them, e.g. ``x_offset_px = 1e+09 is outside its range [-320, 320]``.  NaN is not
        reported (it is no value).
        """
        notes: list[str] = []
        for v in self.inputs:
            if v.name not in inputs:
                continue
            a = np.asarray(inputs[v.name], dtype=np.float64)
            out = a[(a < v.range[0]) | (a > v.range[1])]
            if out.size:
                shown = (
                    f"{float(out.flat[0]):g}"
                    if out.size == 1
                    else f"{out.size} values (e.g. {float(out.flat[0]):g})"
                )
                notes.append(f"{v.name} = {shown} is outside its range [{v.range[0]:g}, {v.range[1]:g}]")
        return tuple(notes)

    def evaluate_point(self, inputs: Mapping[str, Any]) -> list[float] | None:
        """Outputs at one point of plain numbers, in output order, through the scalar path.

        Returns None when the inputs are not all Python/numpy scalars or the system needs
        the array path (hedges, nested rules, non-tabulated terms or outputs, NaN, or no
        rule fired); :meth:`evaluate` then takes the array path, with the same results.
        """
        plan = self._plan()
        if not plan.scalar_ok or len(inputs) != len(self.inputs):
            return None
        values: list[float] = []
        for v in self.inputs:
            x = inputs.get(v.name)
            if not isinstance(x, (int, float, np.floating, np.integer)) or isinstance(x, bool):
                return None
            values.append(float(x))
        out = plan.scalar(values)
        if out is not None:
            for ov, value in zip(self.outputs, out, strict=True):
                if ov.no_rule == "hold":
                    self._state.held[ov.name] = value
            if any(ov.lock_range for ov in self.outputs):
                out = [
                    min(max(v, ov.range[0]), ov.range[1]) if ov.lock_range else v
                    for ov, v in zip(self.outputs, out, strict=True)
                ]
        return out

    def _apply_policy(
        self, ov: OutputVariable, value: FloatArray, fired: BoolArray, missing: BoolArray | None = None
    ) -> FloatArray:
        """The no-rule policy where no rule fired; NaN (no policy) where an input is NaN (``missing``)."""
        bad = ~fired | np.isnan(value)
        if missing is not None and missing.any():
            # A NaN input is no measurement: its outputs are NaN, not a no-rule value; they
            # neither raise nor feed "hold" (the policy runs on the other points only).
            out = np.full(value.shape, np.nan)
            keep = ~missing
            out[keep] = self._apply_policy(ov, value[keep], fired[keep])
            return out
        if bad.any():
            if ov.no_rule == "raise":
                raise NoRuleFiredError(ov.name, int(bad.sum()))
            if ov.no_rule == "hold":
                idx = np.where(bad, -1, np.arange(value.size))
                np.maximum.accumulate(idx, out=idx)
                held = self._state.held.get(ov.name, ov.default)
                value = np.where(idx >= 0, value[np.maximum(idx, 0)], held)
            else:
                value = np.where(bad, ov.default, value)
        if ov.no_rule == "hold" and value.size:
            last = float(value[-1])
            if not math.isnan(last):
                self._state.held[ov.name] = last
        if ov.lock_range:
            value = np.clip(value, ov.range[0], ov.range[1])
        return value
