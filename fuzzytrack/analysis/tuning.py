"""Tuning: CMA-ES over a controller's parameters on the ``train`` split, early stopping on ``validation``.

The same optimiser, objective and evaluation budget tune every rival: a fuzzy rule base
(:class:`FuzzySpace`), the crisp rule's letter rates (:class:`CrispSpace`, thresholds the
paper's) and the linear controller's gains (:class:`LinearSpace`).  Every space maps a
vector in the unit cube ``[0, 1]^n`` (what CMA-ES proposes, bounds ``[0, 1]``, initial step
``sigma0``) to a valid controller; :meth:`encode` gives the vector of the starting point.

Fuzzy parameters
    For each variable, its *knots* are the distinct vertex values of its ``trimf`` and
    ``trapmf`` sets strictly inside its range; a vector moves the knots (the vertices
    at or beyond the range's ends stay), mapped by rank: knot ``j`` stays knot ``j``.
    Decoding sorts the proposed positions and keeps them a minimum gap apart (``1/64`` of
    the range; with ``grid_aligned`` on distinct nodes of the codegen grid), so every
    set keeps its vertex order.  Each set is the old set composed with the piecewise-linear
    monotone map of old to new knots, so the memberships at any point sum as before: a
    partition that covered the range (or summed to 1) still does.  Inputs' and outputs'
    knots are tuned (the output sets' positions); ``weights`` adds one weight in [0, 1]
    per rule.  ``symmetric`` keeps the left/right mirror image: the ``x_offset_px`` knots
    symmetric about 0, ``left_rate`` and ``right_rate`` one shared set of knots, and
    mirrored rules one shared weight (the rule base must be mirror symmetric to start).

Objective (lower is better)
    The mean over the runs of one candidate of::

        1.0 * (1 - success)
      + 0.5 * time_to_success_s / duration_s      (1 when censored: never succeeded)
      + 0.5 * rms_bearing_deg / 30                (30 deg: the lost-ball penalty)
      + 0.05 * rate_tv_per_s
      + 2.0 * approach_contact

    (:class:`ObjectiveWeights`): success first, then how soon, how well it faces the
    ball, how calm the commands are, and a heavy price for driving into the ball.  Every
    candidate of a run sees the same training seeds (common random numbers).

A fuzzy rule base is evaluated through the fixed-point tables (``through="fuzzy-fixed"``,
codegen's fit on the chosen grid): what is tuned is what the PIC runs.  Each CMA-ES
generation's candidates go to the experiment executor as one batch
(:func:`fuzzytrack.analysis.experiments.evaluate`).  After every ``validate_every``
generations the generation's best candidate is run on the ``validation`` split; the
result is the candidate with the best validation objective, and tuning stops early when
that has not improved for ``patience`` checks.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller
from fuzzy.model import Connective, InputVariable, OutputVariable, Proposition, Rule
from fuzzy.system import FuzzySystem
from fuzzy.terms import Term
from fuzzytrack.sim.families import ExperimentSpec

__all__ = [
    "HISTORY_COLUMNS",
    "MAX_TABLE_ERROR_PCT",
    "REJECTED_OBJECTIVE",
    "CrispSpace",
    "FuzzySpace",
    "LinearSpace",
    "ObjectiveWeights",
    "ParamsFactory",
    "Space",
    "SystemFactory",
    "TableCheck",
    "TuneResult",
    "check_table",
    "check_tables",
    "objective",
    "read_provenance",
    "tune",
]

Vector = npt.NDArray[np.float64]

#: Membership-function kinds whose parameters are all vertex positions.
_VERTEX_KINDS = ("trimf", "trapmf")
#: Minimum knot gap without grid alignment, as a fraction of the variable's range.
MIN_GAP_FRACTION = 1.0 / 64.0
#: codegen's bound on a table's max error, % of the output's range (``fuzzytrack codegen``).
MAX_TABLE_ERROR_PCT = 1.0
#: The objective of a candidate rejected for its table error, before its excess in %
#: is added: above any objective a simulated candidate can have (with the default
#: weights at most 1 + 0.5 + 0.5 + 2 + 0.05 * rate_tv, and rate_tv <= 4 per frame, two
#: rates each changing by at most 2, i.e. <= 120/s at 30 frames/s: 10 in all).
REJECTED_OBJECTIVE = 100.0


@dataclass(frozen=True, slots=True)
class ObjectiveWeights:
    """The weights of the tuning objective (module docstring)."""

    failure: float = 1.0
    time_to_success: float = 0.5
    rms_bearing: float = 0.5
    rate_tv: float = 0.05
    approach_contact: float = 2.0
    #: The bearing error that counts as 1 (the metrics' lost-ball penalty, degrees).
    bearing_scale_deg: float = 30.0

    def describe(self) -> str:
        """The objective as one line."""
        return (
            f"mean over runs of {self.failure:g}*(1-success) + "
            f"{self.time_to_success:g}*time_to_success/duration "
            f"(1 if censored) + {self.rms_bearing:g}*rms_bearing_deg/{self.bearing_scale_deg:g} + "
            f"{self.rate_tv:g}*rate_tv_per_s + {self.approach_contact:g}*approach_contact (lower is better)"
        )


def objective(
    rows: Sequence[Mapping[str, Any]],
    durations_s: Mapping[str, float],
    weights: ObjectiveWeights | None = None,
) -> float:
    """The objective of a candidate's runs (rows of the runs table; ``durations_s`` by family)."""
    w = weights or ObjectiveWeights()
    if not rows:
        raise ValueError("objective of no runs")
    total = 0.0
    for r in rows:
        ok = bool(r["success"])
        t = float(r["time_to_success_s"]) / durations_s[r["family"]] if ok else 1.0
        total += (
            w.failure * (0.0 if ok else 1.0)
            + w.time_to_success * t
            + w.rms_bearing * float(r["rms_bearing_deg"]) / w.bearing_scale_deg
            + w.rate_tv * float(r["rate_tv_per_s"])
            + w.approach_contact * float(bool(r["approach_contact"]))
        )
    return total / len(rows)


class Space(Protocol):
    """A parameter space: unit-cube vectors to controllers."""

    @property
    def controller(self) -> str:
        """What is tuned: ``fuzzy``, ``crisp-tuned`` or ``linear``."""
        ...

    @property
    def size(self) -> int:
        """Number of parameters."""
        ...

    def encode(self) -> Vector:
        """The vector of the starting point."""
        ...

    def factory(self, x: Vector) -> Callable[[], Controller]:
        """A picklable factory of the controller of ``x``."""
        ...

    def settings(self) -> dict[str, Any]:
        """The space's options, for provenance."""
        ...


# ---------------------------------------------------------------------------------------
# Fuzzy rule bases


def _knots(owner: str, var: InputVariable | OutputVariable) -> tuple[float, ...]:
    lo, hi = var.range
    vals: set[float] = set()
    for t in var.terms:
        if t.kind not in _VERTEX_KINDS:
            raise ValueError(
                f"{owner} {var.name!r}: term {t.name!r} is {t.kind}; tuning moves the vertices of "
                f"{' and '.join(_VERTEX_KINDS)} sets only"
            )
        vals.update(v for v in t.params if lo < v < hi)
    return tuple(sorted(vals))


@dataclass(frozen=True)
class _Group:
    """Knots tuned together: one variable's, or a mirrored/shared set."""

    label: str
    knots: tuple[float, ...]  # every knot of the variable(s), sorted
    free: tuple[int, ...]  # indices into knots that the vector moves
    lo: float  # free knots lie strictly in (lo, hi)
    hi: float
    mirror_about: float | None  # knots symmetric about this centre
    nodes: tuple[float, ...] | None  # allowed positions (grid nodes in (lo, hi)), sorted

    @property
    def size(self) -> int:
        return len(self.free)

    def encode(self) -> Vector:
        return np.array([(self.knots[i] - self.lo) / (self.hi - self.lo) for i in self.free], dtype=float)

    def decode(self, p: Vector) -> tuple[float, ...]:
        m = len(self.free)
        pos = np.sort(self.lo + np.clip(p, 0.0, 1.0) * (self.hi - self.lo))
        if self.nodes is not None:
            nodes = np.asarray(self.nodes)
            idx = np.abs(pos[:, None] - nodes[None, :]).argmin(axis=1)
            n = len(nodes)
            idx = np.clip(idx, np.arange(m), n - m + np.arange(m))
            for j in range(1, m):
                idx[j] = max(idx[j], idx[j - 1] + 1)
            new = nodes[idx]
        else:
            gap = MIN_GAP_FRACTION * (self.hi - self.lo)
            rank = np.arange(m)
            new = np.clip(pos, self.lo + (rank + 1) * gap, self.hi - (m - rank) * gap)
            for k in range(1, m):
                new[k] = max(new[k], new[k - 1] + gap)
            new = np.round(new, 9)
        knots = list(self.knots)
        for i, v in zip(self.free, new, strict=True):
            knots[i] = float(v)
        if self.mirror_about is not None:
            c = self.mirror_about
            n_all = len(knots)
            for i in self.free:
                knots[n_all - 1 - i] = float(np.round(2 * c - knots[i], 9))
        return tuple(knots)


def _remap_term(t: Term, old: Sequence[float], new: Sequence[float]) -> Term:
    table = dict(zip(old, new, strict=True))
    return replace(t, params=tuple(table.get(v, v) for v in t.params))


def _grid_nodes(system: FuzzySystem, k: int, grid: str) -> tuple[float, ...]:
    from codegen.grid import parse_grid
    from codegen.tables import quantisation_of

    q = quantisation_of(system).inputs[k]
    axis = parse_grid(grid).axes[k]
    px = q.dequantise(np.asarray(axis.breaks) + q.code_min)
    return tuple(float(v) for v in np.asarray(px, dtype=float))


def _mirrored_term(t: Term, c: float) -> tuple[float, ...]:
    return tuple(2 * c - v for v in reversed(t.params))


def _simple_antecedent(rule: Rule, names: tuple[str, str]) -> tuple[str, str] | None:
    a = rule.antecedent
    if not (isinstance(a, Connective) and a.op == "and" and len(a.operands) == 2):
        return None
    p0, p1 = a.operands
    if not (isinstance(p0, Proposition) and isinstance(p1, Proposition)):
        return None
    if (p0.variable, p1.variable) != names or p0.hedges or p1.hedges:
        return None
    return p0.term, p1.term


#: A table's node codes, row by row (hashable and picklable; :attr:`SystemFactory.nodes`).
NodeRows = tuple[tuple[int, ...], ...]


@dataclass(frozen=True)
class SystemFactory:
    """Builds the controller of a rule base given as ``.fis`` text (picklable; see :class:`FuzzySpace`).

    ``nodes`` (output name to node codes), when given, are the tables already fitted on
    ``grid`` by ``method`` (:func:`check_tables`): the controller uses them instead of
    fitting again.
    """

    text: str
    through: Literal["fuzzy", "fuzzy-fixed"] = "fuzzy-fixed"
    grid: str = "17x17"
    method: str = "minimax"
    nodes: tuple[tuple[str, NodeRows], ...] | None = None

    def system(self) -> FuzzySystem:
        """The candidate's rule base."""
        from fuzzy.io_fis import loads_fis

        return loads_fis(self.text, file="<candidate>")

    def tables(self) -> Any:
        """The candidate's :class:`codegen.tables.TableSet` on ``grid`` (fitted unless ``nodes``)."""
        from codegen.grid import parse_grid
        from codegen.tables import TableSet, build_tables, quantisation_of

        system = self.system()
        grid = parse_grid(self.grid)
        if self.nodes is None:
            return build_tables(system, grid, method=self.method)  # type: ignore[arg-type]
        nodes = {name: np.asarray(rows, dtype=np.int64) for name, rows in self.nodes}
        return TableSet(quant=quantisation_of(system), grid=grid, nodes=nodes, method=self.method)

    def __call__(self) -> Controller:
        """Build the controller."""
        if self.through == "fuzzy":
            from fuzzy.fuzzycontroller import FuzzyController

            return FuzzyController(self.system())
        from codegen.controller import FixedPointController

        return FixedPointController(self.tables())


@dataclass(frozen=True)
class TableCheck:
    """A candidate's tables against codegen's error bound (:func:`check_tables`).

    Attributes
    ----------
    max_error_pct : float
        The worst output's max error on all 65,536 input codes, % of its range.
    factory : SystemFactory
        The candidate's factory with the fitted nodes, so the runs do not fit again.
    """

    max_error_pct: float
    factory: SystemFactory


def check_table(factory: SystemFactory) -> TableCheck:
    """Fit a candidate's tables and measure their max error (``fuzzytrack codegen``'s report)."""
    from codegen.grid import parse_grid
    from codegen.report import error_report
    from codegen.tables import build_tables, sample_rule_base

    system = factory.system()
    smp = sample_rule_base(system)
    tables = build_tables(system, parse_grid(factory.grid), method=factory.method, sampled=smp)  # type: ignore[arg-type]
    rep = error_report(tables, smp)
    nodes = tuple(
        (name, tuple(tuple(int(v) for v in row) for row in arr)) for name, arr in tables.nodes.items()
    )
    return TableCheck(rep.max_error_pct, replace(factory, nodes=nodes))


def check_tables(factories: Sequence[SystemFactory], executor: Any) -> list[TableCheck]:
    """:func:`check_table` of every candidate, in parallel on the experiment executor."""
    out: list[TableCheck | None] = [None] * len(factories)
    for i, res in executor.map_unordered(check_table, list(factories)):
        out[i] = res
    assert all(c is not None for c in out)
    return out  # type: ignore[return-value]


class FuzzySpace:
    """The parameters of a two-input Mamdani rule base (module docstring).

    Parameters
    ----------
    system : FuzzySystem
        The starting rule base (inputs ``x_offset_px``, ``box_size_px``; outputs
        ``left_rate``, ``right_rate``), its sets ``trimf``/``trapmf``.
    symmetric : bool
        Keep the left/right mirror image.
    grid_aligned : bool
        Keep the inputs' knots on the nodes of ``grid``.
    weights : bool
        Tune one weight per rule (per mirrored pair when ``symmetric``).
    through : {'fuzzy-fixed', 'fuzzy'}
        Evaluate candidates as the PIC's tables (default) or in floating point.
    grid, method : str
        The codegen grid and fit of the tables.
    max_table_error_pct : float or None
        Candidates whose tables on ``grid`` have a larger max error (% of the output's
        range, codegen's report) are rejected (module docstring, "Table error");
        None tunes without the bound.

    Raises
    ------
    ValueError
        Not two inputs, other names, other set kinds, or ``symmetric`` on a rule base that
        is not mirror symmetric; one line naming what.
    """

    controller = "fuzzy"

    def __init__(
        self,
        system: FuzzySystem,
        *,
        symmetric: bool = False,
        grid_aligned: bool = False,
        weights: bool = False,
        through: Literal["fuzzy", "fuzzy-fixed"] = "fuzzy-fixed",
        grid: str = "17x17",
        method: str = "minimax",
        max_table_error_pct: float | None = MAX_TABLE_ERROR_PCT,
    ) -> None:
        from fuzzy.fuzzycontroller import INPUT_NAMES, OUTPUT_NAMES

        if max_table_error_pct is not None and not (
            math.isfinite(max_table_error_pct) and max_table_error_pct > 0
        ):
            raise ValueError(f"max table error must be a positive number of %, got {max_table_error_pct}")

        where = system.source or system.name
        if len(system.inputs) != 2:
            raise ValueError(
                f"{where}: tuning needs a rule base with exactly two inputs ({', '.join(INPUT_NAMES)}), "
                f"this one has {len(system.inputs)}"
            )
        ins = tuple(v.name for v in system.inputs)
        outs = tuple(v.name for v in system.outputs)
        if ins != INPUT_NAMES or outs != OUTPUT_NAMES:
            raise ValueError(
                f"{where}: tuning needs inputs {', '.join(INPUT_NAMES)} and outputs "
                f"{', '.join(OUTPUT_NAMES)}, "
                f"got inputs {', '.join(ins)} and outputs {', '.join(outs)}"
            )
        if len(system.blocks) != 1:
            raise ValueError(f"{where}: tuning needs one rule block, this rule base has {len(system.blocks)}")
        self.system = system
        self.symmetric = symmetric
        self.grid_aligned = grid_aligned
        self.tune_weights = weights
        self.through = through
        self.grid = grid
        self.method = method
        self.max_table_error_pct = max_table_error_pct
        self.groups: list[tuple[_Group, tuple[tuple[str, int], ...]]] = []
        for k, var in enumerate(system.inputs):
            knots = _knots("input", var)
            lo, hi = var.range
            nodes = None
            if grid_aligned:
                nodes_all = _grid_nodes(system, k, grid)
                # Knots off the grid are snapped onto it by the first decode.
                nodes = tuple(v for v in nodes_all if lo < v < hi)
            if symmetric and k == 0:
                c = 0.5 * (lo + hi)
                self._check_mirror_input(where, var, knots, c)
                free = tuple(i for i, v in enumerate(knots) if v > c)
                nodes_half = tuple(v for v in nodes if v > c) if nodes is not None else None
                group = _Group(var.name, knots, free, c, hi, c, nodes_half)
            else:
                group = _Group(var.name, knots, tuple(range(len(knots))), lo, hi, None, nodes)
            self.groups.append((group, (("input", k),)))
        if symmetric:
            a, b = system.outputs
            if a.terms != b.terms or a.range != b.range:
                raise ValueError(
                    f"{where}: --symmetric needs left_rate and right_rate to have the same sets (they differ)"
                )
            knots = _knots("output", a)
            lo, hi = a.range
            self.groups.append(
                (
                    _Group("left_rate+right_rate", knots, tuple(range(len(knots))), lo, hi, None, None),
                    (("output", 0), ("output", 1)),
                )
            )
        else:
            for k, out in enumerate(system.outputs):
                knots = _knots("output", out)
                lo, hi = out.range
                self.groups.append(
                    (_Group(out.name, knots, tuple(range(len(knots))), lo, hi, None, None), (("output", k),))
                )
        rules = system.blocks[0].rules
        self.weight_groups: list[tuple[int, ...]] = []
        if weights:
            if symmetric:
                self.weight_groups = self._mirror_pairs(where)
            else:
                self.weight_groups = [(i,) for i in range(len(rules))]
        elif symmetric:
            self._mirror_pairs(where)  # the check only

    def _check_mirror_input(self, where: str, var: InputVariable, knots: Sequence[float], c: float) -> None:
        terms = var.terms
        ok = all(
            np.allclose(t.params, _mirrored_term(terms[len(terms) - 1 - i], c))
            and t.kind == terms[-1 - i].kind
            for i, t in enumerate(terms)
        )
        if not ok:
            raise ValueError(
                f"{where}: --symmetric needs the {var.name} sets to be mirror images about {c:g}"
            )

    def _mirror_pairs(self, where: str) -> list[tuple[int, ...]]:
        system = self.system
        xin, bin_ = system.inputs
        names = (xin.name, bin_.name)
        xnames = [t.name for t in xin.terms]
        rules = system.blocks[0].rules
        index: dict[tuple[str, str], int] = {}
        for i, r in enumerate(rules):
            ant = _simple_antecedent(r, names)
            if ant is None:
                raise ValueError(
                    f"{where}: rule {i + 1}: --symmetric needs rules "
                    "'if x_offset_px is A and box_size_px is B'"
                )
            index[ant] = i
        groups: list[tuple[int, ...]] = []
        seen: set[int] = set()
        for (xt, bt), i in index.items():
            if i in seen:
                continue
            mx = xnames[len(xnames) - 1 - xnames.index(xt)]
            j = index.get((mx, bt))
            r = rules[i]
            if j is None:
                raise ValueError(
                    f"{where}: rule {i + 1} has no mirror image (x_offset_px is {mx}, box_size_px is {bt})"
                )
            concl = {c.variable: c.term for c in r.consequents}
            mconcl = {c.variable: c.term for c in rules[j].consequents}
            if concl.get("left_rate") != mconcl.get("right_rate") or concl.get("right_rate") != mconcl.get(
                "left_rate"
            ):
                raise ValueError(
                    f"{where}: rules {i + 1} and {j + 1} are not mirror images (left/right swapped)"
                )
            if rules[i].weight != rules[j].weight:
                raise ValueError(
                    f"{where}: rules {i + 1} and {j + 1} are mirror images with different weights"
                )
            seen.update((i, j))
            groups.append((i,) if i == j else (i, j))
        return sorted(groups)

    @property
    def size(self) -> int:
        """Number of parameters."""
        return sum(g.size for g, _ in self.groups) + len(self.weight_groups)

    def encode(self) -> Vector:
        """The starting rule base's vector."""
        parts = [g.encode() for g, _ in self.groups]
        rules = self.system.blocks[0].rules
        parts.append(np.array([min(1.0, rules[g[0]].weight) for g in self.weight_groups], dtype=float))
        return np.concatenate(parts) if parts else np.zeros(0)

    def decode(self, x: npt.ArrayLike) -> FuzzySystem:
        """The rule base of vector ``x`` (any real vector of :attr:`size`; see the module notes)."""
        v = np.asarray(x, dtype=float)
        if v.shape != (self.size,):
            raise ValueError(f"parameter vector has shape {v.shape}, expected ({self.size},)")
        v = np.where(np.isfinite(v), v, 0.5)
        ins = list(self.system.inputs)
        outs = list(self.system.outputs)
        at = 0
        for g, targets in self.groups:
            new = g.decode(v[at : at + g.size])
            at += g.size
            for kind, k in targets:
                if kind == "input":
                    ins[k] = replace(ins[k], terms=tuple(_remap_term(t, g.knots, new) for t in ins[k].terms))
                else:
                    outs[k] = replace(
                        outs[k], terms=tuple(_remap_term(t, g.knots, new) for t in outs[k].terms)
                    )
        block = self.system.blocks[0]
        rules = list(block.rules)
        for grp in self.weight_groups:
            w = float(np.clip(v[at], 0.0, 1.0))
            at += 1
            for i in grp:
                rules[i] = replace(rules[i], weight=w)
        return replace(
            self.system,
            inputs=tuple(ins),
            outputs=tuple(outs),
            blocks=(replace(block, rules=tuple(rules)),),
        )

    def factory(self, x: Vector) -> SystemFactory:
        """The controller factory of ``x`` (through the tables unless ``through='fuzzy'``)."""
        from fuzzy.io_fis import dumps_fis

        return SystemFactory(dumps_fis(self.decode(x)), self.through, self.grid, self.method)

    def settings(self) -> dict[str, Any]:
        """Options, for provenance."""
        return {
            "symmetric": self.symmetric,
            "grid_aligned": self.grid_aligned,
            "rule_weights": self.tune_weights,
            "through": self.through,
            "grid": self.grid,
            "fit": self.method,
            "max_table_error_pct": self.max_table_error_pct,
            "parameters": self.size,
        }


# ---------------------------------------------------------------------------------------
# Baselines


@dataclass(frozen=True)
class ParamsFactory:
    """Builds a ``crisp-tuned`` or ``linear`` controller from its values (picklable)."""

    controller: str
    values: tuple[tuple[str, Any], ...]

    def __call__(self) -> Controller:
        """Build the controller."""
        from fuzzy.crisp import CrispController
        from fuzzy.decision import CommandRates
        from fuzzy.linear import LinearController, LinearGains

        vals = dict(self.values)
        if self.controller == "linear":
            return LinearController(LinearGains(**vals))
        return CrispController(rates=replace(CommandRates(), **vals), name="crisp-tuned")


@dataclass(frozen=True)
class _Box:
    """One parameter: unit interval to ``[lo, hi]``."""

    name: str
    lo: float
    hi: float

    def value(self, p: float) -> float:
        return float(np.round(self.lo + float(np.clip(p, 0.0, 1.0)) * (self.hi - self.lo), 9))

    def unit(self, v: float) -> float:
        return (v - self.lo) / (self.hi - self.lo)


class _BoxSpace:
    controller: str
    boxes: tuple[_Box, ...]

    @property
    def size(self) -> int:
        """Number of parameters."""
        return len(self.boxes)

    def _start(self) -> dict[str, float]:
        raise NotImplementedError

    def encode(self) -> Vector:
        """The starting point's vector."""
        start = self._start()
        return np.array([b.unit(start[b.name]) for b in self.boxes], dtype=float)

    def params(self, x: npt.ArrayLike) -> dict[str, float]:
        """Parameter name to value for vector ``x``."""
        v = np.asarray(x, dtype=float)
        if v.shape != (self.size,):
            raise ValueError(f"parameter vector has shape {v.shape}, expected ({self.size},)")
        v = np.where(np.isfinite(v), v, 0.5)
        return {b.name: b.value(p) for b, p in zip(self.boxes, v, strict=True)}

    def values(self, x: npt.ArrayLike) -> dict[str, Any]:
        """The parameter-file values of ``x`` (:mod:`fuzzytrack.robot.params`)."""
        raise NotImplementedError

    def factory(self, x: Vector) -> ParamsFactory:
        """The controller factory of ``x``."""
        vals = self.values(x)
        return ParamsFactory(self.controller, tuple((k, v) for k, v in sorted(vals.items())))

    def settings(self) -> dict[str, Any]:
        """Bounds of each parameter, for provenance."""
        return {b.name: [b.lo, b.hi] for b in self.boxes}


class CrispSpace(_BoxSpace):
    """The crisp rule's letter rates (thresholds the paper's; ``P`` and ``S`` as shipped).

    ``F = (f, f)`` with ``f`` in [0, 1]; ``L = (a, b)`` with ``a, b`` in [-1, 1] (an arc
    when they differ in size) and ``R = (b, a)`` its mirror image; ``B = (-r, -r)`` with
    ``r`` in [0, 1].  Starts from the shipped rates.
    """

    controller = "crisp-tuned"
    boxes = (
        _Box("forward", 0.0, 1.0),
        _Box("turn_left_wheel", -1.0, 1.0),
        _Box("turn_right_wheel", -1.0, 1.0),
        _Box("back", 0.0, 1.0),
    )

    def _start(self) -> dict[str, float]:
        from fuzzy.decision import CommandRates

        r = CommandRates()
        return {"forward": r.F[0], "turn_left_wheel": r.L[0], "turn_right_wheel": r.L[1], "back": -r.B[0]}

    def values(self, x: npt.ArrayLike) -> dict[str, Any]:
        """Letter to ``(left_rate, right_rate)``."""
        p = self.params(x)
        a, b = p["turn_left_wheel"], p["turn_right_wheel"]
        return {
            "F": (p["forward"], p["forward"]),
            "L": (a, b),
            "R": (b, a),
            "B": (-p["back"], -p["back"]),
        }


class LinearSpace(_BoxSpace):
    """The linear controller's gains (:class:`fuzzy.linear.LinearGains`), from the defaults."""

    controller = "linear"
    boxes = (
        _Box("k_turn", 0.0, 4.0),
        _Box("turn_max", 0.0, 1.0),
        _Box("k_speed", 0.0, 4.0),
        _Box("forward_max", 0.0, 1.0),
        _Box("back_max", 0.0, 1.0),
        _Box("target_box_px", 80.0, 220.0),
    )

    def _start(self) -> dict[str, float]:
        from fuzzy.linear import LinearGains

        return LinearGains().as_dict()

    def values(self, x: npt.ArrayLike) -> dict[str, Any]:
        """Gain name to value."""
        return self.params(x)


# ---------------------------------------------------------------------------------------
# The optimiser

#: Columns of ``history.csv``.
HISTORY_COLUMNS: tuple[str, ...] = (
    "generation",
    "evaluations",
    "best_train",
    "mean_train",
    "generation_best_train",
    "sigma",
    "validation",
    "best_validation",
    "rejected",
    "wall_s",
)


@dataclass
class TuneResult:
    """A tuning run: the chosen vector, its scores, the history and the settings."""

    x: Vector
    x0: Vector
    train_initial: float
    train_best: float
    validation_initial: float
    validation_best: float
    evaluations: int
    generations: int
    stopped: str
    history: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0
    #: Candidates rejected for their table error (not simulated).
    rejected: int = 0
    #: The chosen candidate's table max error on the space's grid, % (NaN: not a rule base).
    table_error_pct: float = math.nan


def _label(factory: Any, i: int) -> str:
    return f"cand{i}-" + hashlib.sha256(repr(factory).encode("utf-8")).hexdigest()[:12]


def _scores(
    spec: ExperimentSpec,
    factories: Sequence[Any],
    *,
    split: str,
    seeds: int,
    executor: Any,
    plant: str | None,
    dropout: str | None,
    families: Sequence[str] | None,
    weights: ObjectiveWeights,
    stacked: bool = True,
) -> list[float]:
    """Objective of each factory on ``split``: every candidate's runs in one executor batch.

    ``stacked`` (the default) simulates the candidates together, one stacked batch per
    executor slot (:func:`fuzzytrack.analysis.experiments.plan_stacked_chunks`): the same
    rows as one batch per candidate (``stacked=False``, the reference), less work.
    """
    from fuzzytrack.analysis.experiments import evaluate

    labels = [_label(f, i) for i, f in enumerate(factories)]
    slots = int(getattr(executor, "slots", 1))
    stack = max(1, -(-len(factories) // slots)) if stacked else None
    res = evaluate(
        spec,
        split=split,
        seeds=seeds,
        controllers=dict(zip(labels, factories, strict=True)),
        plant=plant,
        dropout=dropout,
        families=families,
        executor=executor,
        progress=False,
        stack=stack,
    )
    durations = {f.name: f.duration_s for f in spec.families}
    by: dict[str, list[dict[str, Any]]] = {lab: [] for lab in labels}
    for r in res.rows:
        by[r["controller"]].append(r)
    return [objective(by[lab], durations, weights) for lab in labels]


def tune(
    space: Space,
    spec: ExperimentSpec,
    *,
    budget: int,
    train_seeds: int = 4,
    validation_seeds: int = 8,
    seed: int = 1,
    popsize: int | None = None,
    sigma0: float = 0.1,
    patience: int = 5,
    validate_every: int = 1,
    executor: str | Any = "local",
    workers: int | None = None,
    plant: str | None = None,
    dropout: str | None = None,
    families: Sequence[str] | None = None,
    weights: ObjectiveWeights | None = None,
    progress: bool = True,
    stacked: bool = True,
) -> TuneResult:
    """Tune ``space`` by CMA-ES (ask/tell) on the ``train`` split (module docstring).

    Parameters
    ----------
    budget : int
        Training evaluations (candidates, each a batch of ``train_seeds`` runs per family),
        the starting point included; a generation that would exceed it is not started.
    seed : int
        CMA-ES's random seed (> 0).
    patience : int
        Validation checks without improvement before stopping early.
    stacked : bool
        Simulate a generation's candidates together (the default; see :func:`_scores`);
        False runs one batch per candidate, the reference path (same history).

    Raises
    ------
    ValueError
        ``budget`` below one generation plus the start, bad seeds, a spec without a
        validation split, or a starting rule base whose own tables miss the space's
        table-error bound.

    Notes
    -----
    With a :class:`FuzzySpace` whose ``max_table_error_pct`` is set, every candidate's
    tables are fitted first (:func:`check_tables`, one executor batch per generation); a
    candidate above the bound is not simulated and scores :data:`REJECTED_OBJECTIVE`
    plus its excess in %, so CMA-ES (which only ranks) places it behind every feasible
    candidate and, among the rejected, prefers the smaller excess.  It still counts as
    an evaluation of the budget.  The feasible ones run with the fitted tables.
    """
    import cma
    from tqdm import tqdm

    from fuzzytrack.analysis.experiments import parse_executor

    w = weights or ObjectiveWeights()
    if budget < 1:
        raise ValueError(f"budget must be >= 1 evaluation, got {budget}")
    if seed <= 0:
        raise ValueError(f"seed must be > 0 (cma reads 0 as 'random'), got {seed}")
    for f in spec.families:
        if "validation" not in f.splits or "train" not in f.splits:
            raise ValueError(f"{spec.path}: family {f.name!r} has no train/validation split")
    x0 = space.encode()
    opts: dict[str, Any] = {"bounds": [0.0, 1.0], "seed": seed, "verbose": -9}
    if popsize is not None:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(x0, sigma0, opts)
    ex = parse_executor(executor, workers=workers) if isinstance(executor, str) else executor
    common = {
        "executor": ex,
        "plant": plant,
        "dropout": dropout,
        "families": families,
        "weights": w,
        "stacked": stacked,
    }
    t0 = time.perf_counter()
    history: list[dict[str, Any]] = []
    bound = space.max_table_error_pct if isinstance(space, FuzzySpace) else None
    rejected = 0
    errors: dict[bytes, float] = {}

    def checked(xs: Sequence[Vector]) -> tuple[list[Any], list[float]]:
        """The candidates' factories and table-error excess (0 when feasible or unbounded)."""
        factories = [space.factory(x) for x in xs]
        if bound is None:
            return factories, [0.0] * len(xs)
        checks = check_tables(factories, ex)  # type: ignore[arg-type]
        for x, c in zip(xs, checks, strict=True):
            errors[np.asarray(x, dtype=float).tobytes()] = c.max_error_pct
        return [c.factory for c in checks], [max(0.0, c.max_error_pct - bound) for c in checks]

    def scored(xs: Sequence[Vector]) -> tuple[list[Any], list[float]]:
        nonlocal rejected
        factories, excess = checked(xs)
        ok = [i for i, e in enumerate(excess) if e == 0.0]
        js = [REJECTED_OBJECTIVE + e for e in excess]
        rejected += len(xs) - len(ok)
        if ok:
            got = _scores(spec, [factories[i] for i in ok], split="train", seeds=train_seeds, **common)
            for i, j in zip(ok, got, strict=True):
                js[i] = j
        return factories, js

    try:
        with tqdm(total=budget, desc="tune", unit="eval", disable=not progress, leave=False) as bar:
            (f0,), (e0,) = checked([x0])
            if e0 > 0.0:
                assert isinstance(space, FuzzySpace)
                raise ValueError(
                    f"{space.system.source or space.system.name}: the starting rule base's own "
                    f"tables miss the table-error bound ({errors[x0.tobytes()]:.3f} % > {bound:g} % "
                    f"on grid {space.grid}, fit {space.method}); tune on a finer grid "
                    "(`fuzzytrack codegen RULES --max-error 1%` finds one) or without the bound"
                )
            (j0,) = _scores(spec, [f0], split="train", seeds=train_seeds, **common)
            (v0,) = _scores(spec, [f0], split="validation", seeds=validation_seeds, **common)
            bar.update(1)
            evals = 1
            best_train, best_val, best_x, best_x_train = j0, v0, x0.copy(), j0
            history.append(
                {
                    "generation": 0,
                    "evaluations": 1,
                    "best_train": j0,
                    "mean_train": j0,
                    "generation_best_train": j0,
                    "sigma": sigma0,
                    "validation": v0,
                    "best_validation": v0,
                    "rejected": 0,
                    "wall_s": time.perf_counter() - t0,
                }
            )
            gen, stale, stopped = 0, 0, "budget"
            while True:
                if evals + es.popsize > budget:
                    stopped = "budget"
                    break
                if es.stop():
                    stopped = "cma: " + ", ".join(es.stop())
                    break
                xs = [np.asarray(x, dtype=float) for x in es.ask()]
                before = rejected
                fs, js = scored(xs)
                es.tell(xs, js)
                gen += 1
                evals += len(xs)
                bar.update(len(xs))
                k = int(np.argmin(js))
                best_train = min(best_train, js[k])
                v = math.nan
                feasible = [j for j in js if j < REJECTED_OBJECTIVE]
                if gen % validate_every == 0 and feasible:
                    (v,) = _scores(spec, [fs[k]], split="validation", seeds=validation_seeds, **common)
                    if v < best_val - 1e-12:
                        best_val, best_x, best_x_train, stale = v, xs[k].copy(), js[k], 0
                    else:
                        stale += 1
                history.append(
                    {
                        "generation": gen,
                        "evaluations": evals,
                        "best_train": best_train,
                        "mean_train": float(np.mean(feasible)) if feasible else math.nan,
                        "generation_best_train": js[k],
                        "sigma": float(es.sigma),
                        "validation": v,
                        "best_validation": best_val,
                        "rejected": rejected - before,
                        "wall_s": time.perf_counter() - t0,
                    }
                )
                bar.set_postfix(train=f"{best_train:.4f}", val=f"{best_val:.4f}")
                if stale >= patience:
                    stopped = f"early stop: validation not improved in {patience} checks"
                    break
    finally:
        if isinstance(executor, str):
            ex.close()
    return TuneResult(
        x=best_x,
        x0=x0,
        train_initial=j0,
        train_best=best_x_train,
        validation_initial=v0,
        validation_best=best_val,
        evaluations=evals,
        generations=gen,
        stopped=stopped,
        history=history,
        wall_s=time.perf_counter() - t0,
        rejected=rejected,
        table_error_pct=errors.get(best_x.tobytes(), math.nan),
    )


#: The first line of the provenance comment block of a tuned ``.fis``.
PROVENANCE_MARK = "% fuzzytrack tune provenance"


def provenance_comment(items: Mapping[str, Any]) -> str:
    """A ``%`` comment block (``.fis`` comments) of ``key: value`` lines under :data:`PROVENANCE_MARK`."""
    lines = [PROVENANCE_MARK]
    for k, v in items.items():
        text = str(v).replace("\n", " ")
        lines.append(f"% {k}: {text}")
    return "\n".join(lines) + "\n"


def read_provenance(path: str | Path) -> dict[str, str]:
    """The ``key: value`` lines of a tuned ``.fis``'s provenance block (empty when it has none)."""
    out: dict[str, str] = {}
    inside = False
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if line.strip() == PROVENANCE_MARK:
            inside = True
            continue
        if inside:
            if not line.startswith("% "):
                break
            key, _, value = line[2:].partition(": ")
            out[key] = value
    return out
