"""Lookup tables of a two-input rule base: sample it, fit the nodes, keep the provenance.

:func:`build_tables` evaluates the floating-point rule base once on all 256 x 256 input
codes (and at the breakpoints), fits each output's nodes (:mod:`codegen.fit`) and
returns a :class:`TableSet`, which evaluates the exact fixed-point model
(:mod:`codegen.model`) and is what :mod:`codegen.emit_c` writes out.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from codegen.fit import FitMethod, FitSettings, design_matrix, fit_nodes
from codegen.fixedpoint import OUTPUT_FULL_SCALE, Quantisation, default_quantisation
from codegen.grid import N_CODES, Grid
from codegen.model import interpolate
from codegen.source import RuleBase, variables

__all__ = ["RuleSource", "Sampled", "TableSet", "build_tables", "mirror_pairs", "sample_rule_base"]

#: Where codegen lives; rule files inside this tree are named relative to it in banners.
REPO_ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True, slots=True)
class RuleSource:
    """Provenance of a rule base: a stable display path and the file's sha256 (hex)."""

    path: str
    sha256: str

    @classmethod
    def of_file(cls, path: str | Path) -> RuleSource:
        """Name the file relative to the checkout when it is inside it (stable banners).

        ``FILE.py:NAME`` (a rule base built in Python) hashes the Python file and keeps
        ``:NAME`` in the name.
        """
        from fuzzy.io import split_spec

        file, name = split_spec(path)
        p = file.resolve()
        try:
            shown = p.relative_to(REPO_ROOT).as_posix()
        except ValueError:
            shown = file.as_posix()
        if name is not None:
            shown += f":{name}"
        return cls(shown, hashlib.sha256(p.read_bytes()).hexdigest())


@dataclass(frozen=True, slots=True)
class Sampled:
    """The floating-point rule base on the code grid.

    Attributes
    ----------
    values : dict of str -> ndarray of float, shape (256, 256)
        Each output at every code pair ``[u0, u1]``, output units.
    """

    quant: Quantisation
    values: dict[str, npt.NDArray[np.float64]]

    def target(self, name: str) -> npt.NDArray[np.float64]:
        """One output in code units, clipped to +-127, shape (256, 256)."""
        q = next(o for o in self.quant.outputs if o.name == name)
        return np.clip(q.to_code_units(self.values[name]), -OUTPUT_FULL_SCALE, OUTPUT_FULL_SCALE)


def _evaluate(
    system: RuleBase, quant: Quantisation, x0: npt.NDArray[np.float64], x1: npt.NDArray[np.float64]
) -> dict[str, npt.NDArray[np.float64]]:
    names = [q.name for q in quant.inputs]
    out = system.evaluate(**{names[0]: x0, names[1]: x1})
    result: dict[str, npt.NDArray[np.float64]] = {}
    for o in quant.outputs:
        if o.name not in out:
            raise ValueError(f"the rule base's evaluate() returned no output {o.name!r}")
        y = np.broadcast_to(np.asarray(out[o.name], dtype=float), np.broadcast(x0, x1).shape)
        if not np.all(np.isfinite(y)):
            bad = np.argwhere(~np.isfinite(y))[0]
            at0 = float(np.broadcast_to(x0, y.shape)[tuple(bad)])
            at1 = float(np.broadcast_to(x1, y.shape)[tuple(bad)])
            raise ValueError(
                f"output {o.name!r} is not finite at {names[0]}={at0:g}, {names[1]}={at1:g} (no rule fired?)"
            )
        result[o.name] = np.array(y, dtype=float)
    return result


def quantisation_of(system: RuleBase) -> Quantisation:
    """The default quantisation of a rule base (:func:`codegen.fixedpoint.default_quantisation`)."""
    return default_quantisation(variables(system.inputs, "input"), variables(system.outputs, "output"))


def sample_rule_base(system: RuleBase, quant: Quantisation | None = None) -> Sampled:
    """Evaluate ``system`` at every input code pair (the inputs each code stands for)."""
    q = quant or quantisation_of(system)
    x0 = q.inputs[0].dequantise(q.inputs[0].codes())[:, None]
    x1 = q.inputs[1].dequantise(q.inputs[1].codes())[None, :]
    return Sampled(q, _evaluate(system, q, x0, x1))


def _clip_to_range(
    system: RuleBase, quant: Quantisation, k: int, x: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    lo, hi = variables(system.inputs, "input")[k][1]
    return np.clip(x, lo, hi)


@dataclass(frozen=True)
class TableSet:
    """Fitted tables of every output on one grid, with the model that the C implements.

    Attributes
    ----------
    quant : Quantisation
    grid : Grid
    nodes : dict of str -> ndarray of int64, shape (n0, n1)
        Node codes (-127..127) per output, in the order of ``quant.outputs``.
    method : str
        The fit (:mod:`codegen.fit`).
    source : RuleSource or None
        The rule file the tables came from.
    """

    quant: Quantisation
    grid: Grid
    nodes: dict[str, npt.NDArray[np.int64]]
    method: str
    source: RuleSource | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def table_bytes(self) -> int:
        """Total ``const`` bytes: nodes of every output plus the block tables."""
        return self.grid.table_bytes(len(self.quant.outputs))

    def evaluate_codes(self, q0: npt.ArrayLike, q1: npt.ArrayLike) -> dict[str, npt.NDArray[np.int64]]:
        """The fixed-point outputs for input codes.

        Parameters
        ----------
        q0, q1 : array_like of int, shape (...)
            Input codes (``int8``/``uint8`` ranges of the inputs; broadcast together).

        Returns
        -------
        dict of str -> ndarray of int64, shape (...)
            Output codes -127..127, exactly what the emitted C returns.
        """
        u0 = self.quant.inputs[0].index(q0)
        u1 = self.quant.inputs[1].index(q1)
        return {name: interpolate(v, self.grid, u0, u1) for name, v in self.nodes.items()}

    def evaluate(self, x0: npt.ArrayLike, x1: npt.ArrayLike) -> dict[str, npt.NDArray[np.float64]]:
        """Quantise input values, run the model, dequantise: outputs in their units, shape (...)."""
        qi = self.quant.inputs
        codes = self.evaluate_codes(qi[0].quantise(x0), qi[1].quantise(x1))
        return {o.name: o.dequantise(codes[o.name]) for o in self.quant.outputs}

    def all_codes(self) -> dict[str, npt.NDArray[np.int64]]:
        """The model on every code pair ``[u0, u1]``, shape (256, 256) per output."""
        u = np.arange(N_CODES)
        return {name: interpolate(v, self.grid, u[:, None], u[None, :]) for name, v in self.nodes.items()}


def build_tables(
    system: RuleBase,
    grid: Grid,
    *,
    method: FitMethod = "minimax",
    quant: Quantisation | None = None,
    sampled: Sampled | None = None,
    source: RuleSource | None = None,
    settings: FitSettings | None = None,
    mirror: bool = True,
) -> TableSet:
    """Fit tables for every output of a two-input rule base.

    Parameters
    ----------
    system : RuleBase
        E.g. ``fuzzy.load(path)``; exactly two inputs.
    grid : Grid
    method : {'minimax', 'lsq', 'sample'}
    quant : Quantisation, optional
        Defaults to :func:`codegen.fixedpoint.default_quantisation` of the system.
    sampled : Sampled, optional
        :func:`sample_rule_base` output to reuse across grids.
    source : RuleSource, optional
        Provenance for the banner.
    settings : FitSettings, optional
    mirror : bool
        Give an output that the rule base makes an exact mirror image of an earlier one
        (:func:`mirror_pairs`) that output's nodes in reverse row order instead of its
        own fit: the C then stores one table for both (half the flash), and its errors
        are the mirrored ones of the fitted output (the report measures them).
    """
    q = quant or quantisation_of(system)
    smp = sampled or sample_rule_base(system, q)
    node_values: dict[str, npt.NDArray[np.float64]] = {}
    if method == "sample":
        # Breakpoint b stands for code b + code_min; the last one (256) lies one past the
        # last code and is clipped into the input's range.
        x0 = _clip_to_range(
            system, q, 0, q.inputs[0].dequantise(np.asarray(grid.axes[0].breaks) + q.inputs[0].code_min)
        )
        x1 = _clip_to_range(
            system, q, 1, q.inputs[1].dequantise(np.asarray(grid.axes[1].breaks) + q.inputs[1].code_min)
        )
        at_nodes = _evaluate(system, q, x0[:, None], x1[None, :])
        node_values = {o.name: o.to_code_units(at_nodes[o.name]) for o in q.outputs}
    design = design_matrix(grid) if method != "sample" else None
    mirrored = mirror_pairs(smp, grid) if mirror else {}
    nodes: dict[str, npt.NDArray[np.int64]] = {}
    for o in q.outputs:
        if o.name in mirrored:
            # b(u0, u1) == a(256 - u0, u1): b's nodes are a's in reverse row order, so the C
            # stores one table (codegen.emit_c.mirror_sources); the model is unchanged.
            nodes[o.name] = np.ascontiguousarray(nodes[mirrored[o.name]][::-1, :])
            continue
        nodes[o.name] = fit_nodes(
            smp.target(o.name),
            grid,
            method=method,
            node_values=node_values.get(o.name),
            settings=settings,
            design=design,
        )
    return TableSet(quant=q, grid=grid, nodes=nodes, method=method, source=source)


def mirror_pairs(sampled: Sampled, grid: Grid) -> dict[str, str]:
    """Outputs that are exact mirror images of an earlier one in the first input.

    Output ``b`` mirrors ``a`` when the rule base gives ``b(u0, u1) == a(256 - u0, u1)``
    exactly on every code pair with ``1 <= u0 <= 255`` (for the ball controller:
    ``right_rate(x, box) == left_rate(-x, box)``) and the first axis's breakpoints are
    symmetric about code 128 (``b_i = 256 - b_{n-1-i}``), so that node ``i`` of ``b``
    and node ``n-1-i`` of ``a`` stand for mirrored inputs.

    Parameters
    ----------
    sampled : Sampled
        :func:`sample_rule_base` output.
    grid : Grid

    Returns
    -------
    dict of str -> str
        ``{b: a}``; ``a`` is fitted, ``b`` takes its nodes row-reversed.
    """
    breaks = grid.axes[0].breaks
    if tuple(N_CODES - b for b in reversed(breaks)) != breaks:
        return {}
    names = [o.name for o in sampled.quant.outputs]
    out: dict[str, str] = {}
    for j, b in enumerate(names):
        tb = sampled.target(b)
        for a in names[:j]:
            if a not in out and np.array_equal(tb[1:, :], sampled.target(a)[:0:-1, :]):
                out[b] = a
                break
    return out
