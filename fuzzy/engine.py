"""The compiled evaluation plan of a fuzzy system (steps 1-4 of :mod:`fuzzy.system`).

:class:`Plan` precomputes, once per system, the membership rows of every used
(input, term), the rule trees of each block and the output tables; it then fires the
rules and computes each output for arrays of points, or for one point of plain numbers
(the scalar path).  One concept a reader would not want split, hence over 600 lines:
the fast centroid's tables and the scalar path read the same rows as the array path.

Hedges, innermost first (``not very x`` is ``1 - x^2``): ``not`` ``1 - x``, ``very``
``x^2``, ``somewhat`` ``sqrt(x)``, ``extremely`` ``2x^2`` below 0.5 else
``1 - 2(1-x)^2``, ``seldom`` ``sqrt(x/2)`` below 0.5 else ``1 - sqrt((1-x)/2)``,
``any`` 1 (fuzzylite's hedges).

The common Mamdani case (min implication, max aggregation, centroid, output terms of
which at most four overlap) is computed exactly without sampling the aggregated set per
point: with ``m_t(y_j)`` the term samples and ``a_t`` the activation of term ``t``, the
aggregated set is ``max_t min(a_t, m_t(y_j))`` and, by inclusion-exclusion over the
terms that overlap, ``sum_j max_t min(a_t, m_tj) = sum_S (-1)^(|S|+1) F_S(min_{t in S}
a_t)`` with ``F_S(a) = sum_j min(a, min_{t in S} m_tj)``; ``F_S`` (and its ``y``-weighted
twin) is piecewise linear in ``a`` with knots at the sampled values, so it is tabulated
once and interpolated.  The result equals the sampled centroid to rounding.
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final, Protocol

import numpy as np
import numpy.typing as npt

from fuzzy.defuzz import defuzzify_sampled, defuzzify_skfuzzy
from fuzzy.model import (
    HEDGES,
    Conclusion,
    Expression,
    InputVariable,
    OutputVariable,
    Proposition,
    Rule,
    RuleBlock,
)
from fuzzy.norms import snorm, tnorm
from fuzzy.terms import Term

__all__ = ["Plan", "PlanSource", "hedge"]

FloatArray = npt.NDArray[np.float64]

#: Largest (subsets x knots x samples) intermediate of the exact-centroid table (160 MB of
#: float64); larger outputs (smooth terms at high resolution) take the sampled path.
_FAST_TABLE_CELLS: Final[int] = 20_000_000
BoolArray = npt.NDArray[np.bool_]


class PlanSource(Protocol):
    """What a plan reads of a system (:class:`fuzzy.system.FuzzySystem` is one)."""

    @property
    def inputs(self) -> tuple[InputVariable, ...]: ...
    @property
    def outputs(self) -> tuple[OutputVariable, ...]: ...
    @property
    def blocks(self) -> tuple[RuleBlock, ...]: ...
    @property
    def rules(self) -> tuple[Rule, ...]: ...
    @property
    def input_names(self) -> tuple[str, ...]: ...
    @property
    def output_names(self) -> tuple[str, ...]: ...
    def input(self, name: str) -> InputVariable: ...
    def output(self, name: str) -> OutputVariable: ...


def hedge(name: str, x: FloatArray) -> FloatArray:
    """Hedge ``name`` applied to membership degrees ``x`` (module docstring)."""
    if name == "not":
        return 1.0 - x
    if name == "very":
        return x * x
    if name == "somewhat":
        with np.errstate(invalid="ignore"):
            return np.asarray(np.sqrt(x), dtype=np.float64)
    if name == "extremely":
        return np.where(x <= 0.5, 2.0 * x * x, 1.0 - 2.0 * (1.0 - x) ** 2)
    if name == "seldom":
        with np.errstate(invalid="ignore"):
            return np.where(x <= 0.5, np.sqrt(x / 2.0), 1.0 - np.sqrt((1.0 - x) / 2.0))
    if name == "any":
        return np.ones_like(x)
    raise ValueError(f"unknown hedge {name!r}; expected one of {', '.join(HEDGES)}")


# --------------------------------------------------------------------- compiled plan
_SCALAR_T: Final[dict[str, Any]] = {"min": min, "prod": lambda a, b: a * b}
_SCALAR_S: Final[dict[str, Any]] = {"max": max, "probor": lambda a, b: a + b - a * b}


@dataclass
class _InputTable:
    """All piecewise-linear terms of one input on one knot grid (exact between knots)."""

    knots: FloatArray  # (K,)
    values: FloatArray  # (T, K)
    slopes: FloatArray  # (T, K - 1): per unit of x
    knot_list: list[float]
    value_rows: list[list[float]]
    slope_rows: list[list[float]]


def _input_table(terms: list[Term]) -> _InputTable | None:
    forms = [t.piecewise_linear() for t in terms]
    if not forms or any(f is None for f in forms):
        return None
    knots_set: set[float] = set()
    for f in forms:
        assert f is not None
        if f.left != f.ys[0] or f.right != f.ys[-1]:
            return None  # a jump at an end: keep the exact per-term evaluation
        knots_set.update(f.xs)
    knots = np.array(sorted(knots_set), dtype=np.float64)
    if knots.size < 2:
        return None
    values = np.stack([np.interp(knots, f.xs, f.ys) for f in forms if f is not None])
    slopes = np.diff(values, axis=1) / np.diff(knots)[None, :]
    return _InputTable(knots, values, slopes, knots.tolist(), values.tolist(), slopes.tolist())


@dataclass
class _Table:
    """Exact tabulated ``F_S`` / ``G_S`` for the fast centroid (see module docstring)."""

    keys: list[int]  # term index of each activation row
    rule_order: npt.NDArray[np.intp]  # global rule index of each conclusion, grouped by key
    starts: npt.NDArray[np.intp]  # first position of each key's group in rule_order
    subset_idx: npt.NDArray[np.intp]  # (S, w) activation rows, padded by repetition
    signs: FloatArray  # (S,)
    knots: FloatArray  # (K,)
    tab: FloatArray  # (S, K - 1, 4): F at the knot, slope of F, G at the knot, slope of G
    empty_below: float  # sums below this mean an empty set
    knot_step: float = 0.0  # > 0 when the knots are k * knot_step (a cell index by arithmetic)
    f0: FloatArray = field(default_factory=lambda: np.zeros(0))  # tab[..., 0] flattened, and so on
    f1: FloatArray = field(default_factory=lambda: np.zeros(0))
    g0: FloatArray = field(default_factory=lambda: np.zeros(0))
    g1: FloatArray = field(default_factory=lambda: np.zeros(0))
    row_base: npt.NDArray[np.intp] = field(default_factory=lambda: np.zeros((0, 1), dtype=np.intp))
    # Plain-Python copies for the scalar path
    groups: list[list[int]] = field(default_factory=list)
    subsets: list[list[int]] = field(default_factory=list)
    sign_list: list[float] = field(default_factory=list)
    knot_list: list[float] = field(default_factory=list)
    tab_list: list[list[list[float]]] = field(default_factory=list)


def _uniform_step(knots: FloatArray) -> float:
    """``dk`` when ``knots == k * dk`` for k = 0, 1, ... (to 1e-12), else 0."""
    if knots.size < 2 or knots[0] != 0.0:
        return 0.0
    step = float(knots[1])
    if step <= 0 or not np.allclose(knots, step * np.arange(knots.size), rtol=0, atol=1e-12):
        return 0.0
    return step


class Plan:
    """Everything precomputed for one system: memberships, rule tables, output tables."""

    def __init__(self, system: PlanSource) -> None:
        self.system = system
        in_index = {v.name: i for i, v in enumerate(system.inputs)}
        # Base rows: one per (input, term) used by some proposition; then hedged propositions.
        self.used: list[list[int]] = [[] for _ in system.inputs]
        props: list[tuple[int, int, tuple[str, ...]]] = []
        prop_index: dict[tuple[str, str, tuple[str, ...]], int] = {}

        out_names = set(system.output_names)
        # Outputs in antecedents need the rules in order (module docstring of _fire_sequential).
        self.sequential = any(p.variable in out_names for r in system.rules for p in r.propositions())

        def prop_id(p: Proposition) -> int:
            key = (p.variable, p.term, p.hedges)
            if p.variable in out_names:
                key = ("", "", ("any",))  # placeholder row; the sequential path reads the output
                p = Proposition(system.inputs[0].name, "", ("any",))
            if key not in prop_index:
                i = in_index[p.variable]
                k = [t.name for t in system.inputs[i].terms].index(p.term) if p.term else -1
                if k >= 0 and k not in self.used[i]:
                    self.used[i].append(k)
                prop_index[key] = len(props)
                props.append((i, k, p.hedges))
            return prop_index[key]

        self.blocks = [_BlockPlan(block, prop_id) for block in system.blocks]
        self.tables_in: list[_InputTable | None] = []
        base_row: dict[tuple[int, int], int] = {}
        row = 0
        for i, v in enumerate(system.inputs):
            self.used[i].sort()
            self.tables_in.append(_input_table([v.terms[k] for k in self.used[i]]))
            for k in self.used[i]:
                base_row[(i, k)] = row
                row += 1
        self.n_base = row
        self.hedged: list[tuple[int, tuple[str, ...]]] = []  # (base row, hedges)
        self.prop_row: list[int] = []
        for i, k, hedges in props:
            if k < 0:  # 'variable is any': always 1, patched to the all-1 row below
                self.prop_row.append(-1)
            elif hedges:
                self.prop_row.append(self.n_base + len(self.hedged))
                self.hedged.append((base_row[(i, k)], hedges))
            else:
                self.prop_row.append(base_row[(i, k)])
        n_rows = self.n_base + len(self.hedged)
        self.prop_row = [n_rows + 1 if r < 0 else r for r in self.prop_row]
        for bp in self.blocks:
            bp.finish(n_rows, self.prop_row)
        self.block_offsets = np.cumsum([0] + [bp.n for bp in self.blocks])
        # Conclusions per output: (global rule index, term index, Conclusion)
        out_index = {v.name: i for i, v in enumerate(system.outputs)}
        self.conclusions: list[list[tuple[int, int, Conclusion]]] = [[] for _ in system.outputs]
        self.effective: list[list[Conclusion]] = []  # per global rule, hedges as applied
        g = 0
        for block in system.blocks:
            for rule in block.rules:
                carried: tuple[str, ...] = ()
                effective: list[Conclusion] = []
                for c in rule.consequents:
                    if block.carry_hedges:
                        carried = (*c.hedges, *carried)
                        c = Conclusion(c.variable, c.term, carried, c.complement)
                    effective.append(c)
                    o = out_index[c.variable]
                    k = [t.name for t in system.outputs[o].terms].index(c.term)
                    self.conclusions[o].append((g, k, c))
                self.effective.append(effective)
                g += 1
        self.rule_block = np.repeat(np.arange(len(system.blocks)), [bp.n for bp in self.blocks])
        self.samples: list[FloatArray | None] = []
        self.tables: list[_Table | None] = []
        for i, ov in enumerate(system.outputs):
            if ov.defuzzifier.is_integral:
                y = ov.defuzzifier.points(*ov.range)
                self.samples.append(y)
                self.tables.append(self._fast_table(i, ov, y))
            else:
                self.samples.append(None)
                self.tables.append(None)
        self.has_formulas = any(t.kind == "function" for o in system.outputs for t in o.terms)
        self.scalar_ok = (
            all(t is not None for t in self.tables_in)
            and not self.hedged
            and all(bp.scalar_ok for bp in self.blocks)
            and all(t is not None for t in self.tables)
            and not any(v.lock_range for v in system.inputs)
            and not self.sequential
        )

    # -- memberships and rules
    def memberships(self, xs: list[FloatArray]) -> FloatArray:
        """Rows: every used (input, term), then hedged propositions, then all-0 and all-1."""
        n = xs[0].shape[0]
        parts: list[FloatArray] = []
        for i, v in enumerate(self.system.inputs):
            if not self.used[i]:
                continue
            x = xs[i]
            table = self.tables_in[i]
            if table is not None:
                m = np.empty((len(self.used[i]), n))
                for r in range(m.shape[0]):
                    m[r] = np.interp(x, table.knots, table.values[r])
                if np.isnan(x).any():
                    m[:, np.isnan(x)] = np.nan
                parts.append(m)
            else:
                parts.append(np.stack([v.terms[k].membership(x) for k in self.used[i]]))
        base = np.concatenate(parts) if parts else np.zeros((0, n))
        extra = []
        for r, hedges in self.hedged:
            mu = base[r]
            for h in reversed(hedges):
                mu = hedge(h, mu)
            extra.append(mu[None, :])
        return np.concatenate([base, *extra, np.zeros((1, n)), np.ones((1, n))])

    def fire(self, xs: list[FloatArray]) -> list[FloatArray]:
        """Rule strengths per block, each shape (n_rules, P)."""
        if self.sequential:
            return self._fire_sequential(xs)
        stacked = self.memberships(xs)
        return [bp.fire(stacked) for bp in self.blocks]

    def _fire_sequential(self, xs: list[FloatArray]) -> list[FloatArray]:
        """Rules one by one, for systems with outputs in antecedents (fuzzylite's chaining).

        ``output is term`` in an antecedent is the activation of that term by the rules
        fired before, across blocks in order: the activated strengths combined with the
        output's aggregation (summed for a Takagi-Sugeno output), as fuzzylite computes it.
        """
        system = self.system
        n = xs[0].shape[0]
        names = system.input_names
        acc: dict[tuple[str, str], FloatArray] = {}

        def expr(e: Expression, conj: Any, disj: Any) -> FloatArray:
            if isinstance(e, Proposition):
                if not e.term:
                    mu = np.ones(n)
                elif e.variable in names:
                    mu = system.input(e.variable).term(e.term).membership(xs[names.index(e.variable)])
                else:
                    mu = acc.get((e.variable, e.term), np.zeros(n))
                for h in reversed(e.hedges):
                    mu = hedge(h, mu)
                return np.asarray(mu, dtype=np.float64)
            norm = conj if e.op == "and" else disj
            out = expr(e.operands[0], conj, disj)
            for o in e.operands[1:]:
                out = norm(out, expr(o, conj, disj))
            return out

        result: list[FloatArray] = []
        g = 0
        for block in system.blocks:
            conj, disj = tnorm(block.conjunction), snorm(block.disjunction)
            strengths = np.zeros((len(block.rules), n))
            for r, rule in enumerate(block.rules):
                d = expr(rule.antecedent, conj, disj) * rule.weight
                if block.activation_threshold > 0:
                    d = np.where(d >= block.activation_threshold, d, 0.0)
                strengths[r] = d
                for c in self.effective[g]:
                    a = d
                    for h in reversed(c.hedges):
                        a = hedge(h, a)
                    a = np.where(d > 0, a, 0.0)
                    ov = system.output(c.variable)
                    key = (c.variable, c.term)
                    if key not in acc:
                        acc[key] = a
                    elif ov.defuzzifier.is_integral:
                        acc[key] = snorm(ov.aggregation)(acc[key], a)
                    else:
                        acc[key] = acc[key] + a
                g += 1
            result.append(strengths)
        return result

    # -- outputs
    def output(
        self,
        i: int,
        xs: list[FloatArray],
        strengths: list[FloatArray],
        done: Mapping[str, FloatArray] | None = None,
    ) -> tuple[FloatArray, BoolArray]:
        """Crisp value and 'some rule fired' mask of output ``i``, each shape (P,)."""
        ov = self.system.outputs[i]
        n = xs[0].shape[0]
        concl = self.conclusions[i]
        if not concl:
            return np.full(n, np.nan), np.zeros(n, dtype=bool)
        s_all = strengths[0] if len(strengths) == 1 else np.concatenate(strengths)
        table = self.tables[i]
        if table is not None:
            act = np.empty((len(table.groups), n))
            for row, group in enumerate(table.groups):
                if len(group) == 1:
                    act[row] = s_all[group[0]]
                else:
                    np.max(s_all[group], axis=0, out=act[row])
            act = np.nan_to_num(act, nan=0.0)  # a NaN input: the caller masks its outputs
            fired = np.asarray(act.max(axis=0) > 0, dtype=np.bool_)
            value = self._fast_centroid(table, act)
            # The table's sums cancel to rounding below `empty_below`; a rule that fired that
            # weakly (MATLAB's tipper at service 25: strength e^-50) is defuzzified by sampling,
            # as MATLAB and fuzzylite do: any strength above the block's threshold counts.
            weak = fired & np.isnan(value)
            if weak.any():
                y = self.samples[i]
                assert y is not None
                deg = s_all[[g for g, _, _ in concl]][:, weak]
                value[weak] = self._sampled(ov, y, concl, np.nan_to_num(deg, nan=0.0))
            return value, fired
        deg = s_all[[g for g, _, _ in concl]]
        for k, (_, _, c) in enumerate(concl):
            if c.hedges:
                h = deg[k]
                for name in reversed(c.hedges):
                    h = hedge(name, h)
                deg[k] = np.where(deg[k] > 0, h, 0.0)  # fuzzylite modifies only rules that fired
        fired = np.asarray((deg > 0).any(axis=0), dtype=np.bool_)
        if not ov.defuzzifier.is_integral:
            return self._weighted(ov, xs, concl, deg, done or {}), fired
        y = self.samples[i]
        assert y is not None
        return self._sampled(ov, y, concl, deg), fired

    def _weighted(
        self,
        ov: OutputVariable,
        xs: list[FloatArray],
        concl: list[tuple[int, int, Conclusion]],
        deg: FloatArray,
        done: Mapping[str, FloatArray],
    ) -> FloatArray:
        num = np.zeros(deg.shape[1])
        den = np.zeros(deg.shape[1])
        for k, (_, t, _) in enumerate(concl):
            term = ov.terms[t]
            w = deg[k]
            if term.kind == "function":
                # fuzzylite's Function: inputs, outputs so far (NaN before their turn), x = strength
                env: dict[str, Any] = {v.name: x for v, x in zip(self.system.inputs, xs, strict=True)}
                env.update({o.name: done.get(o.name, np.full(w.shape, np.nan)) for o in self.system.outputs})
                env["x"] = w
                z = np.where(w > 0, np.broadcast_to(term.evaluate_formula(env), w.shape), 0.0)
            elif term.is_function:
                z = term.value(xs)
            else:  # Tsukamoto: the value where the monotonic term reaches the strength
                z = np.where(w > 0, term.tsukamoto(np.where(w > 0, w, 1.0)), 0.0)
            num = num + w * z
            den = den + w
        if ov.defuzzifier.method == "wtsum":
            return np.asarray(num, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.asarray(num / den, dtype=np.float64)

    def _sampled(
        self, ov: OutputVariable, y: FloatArray, concl: list[tuple[int, int, Conclusion]], deg: FloatArray
    ) -> FloatArray:
        blocks = self.system.blocks
        agg_name = ov.aggregation
        agg = snorm(agg_name)

        def samples(t: int, complement: bool) -> FloatArray:
            m = ov.terms[t].membership(y)
            return 1.0 - m if complement else m

        if ov.defuzzifier.sampling == "skfuzzy":
            return self._skfuzzy(ov, y, concl, deg)

        # With max aggregation, conclusions on the same set are grouped: for any T-norm T,
        # max_k T(a_k, m) = T(max_k a_k, m) because T is monotone.
        groups: list[tuple[str, FloatArray, FloatArray]] = []  # (implication, strength, samples)
        if agg_name == "max":
            acc: dict[tuple[str, int, bool], FloatArray] = {}
            for k, (g, t, c) in enumerate(concl):
                key = (blocks[int(self.rule_block[g])].implication, t, c.complement)
                acc[key] = deg[k] if key not in acc else np.maximum(acc[key], deg[k])
            groups = [(imp, a, samples(t, comp)) for (imp, t, comp), a in acc.items()]
        else:
            for k, (g, t, c) in enumerate(concl):
                groups.append((blocks[int(self.rule_block[g])].implication, deg[k], samples(t, c.complement)))
        n_pts = deg.shape[1]
        out = np.empty(n_pts)
        step = max(1, (1 << 18) // max(1, y.size))
        for start in range(0, n_pts, step):
            stop = min(n_pts, start + step)
            mu = np.zeros((stop - start, y.size))
            for imp, a, m in groups:
                mu = agg(mu, tnorm(imp)(a[start:stop, None], m[None, :]))
            out[start:stop] = defuzzify_sampled(ov.defuzzifier.method, y, mu, ov.defuzzifier.sampling)
        return out

    def _skfuzzy(
        self, ov: OutputVariable, y: FloatArray, concl: list[tuple[int, int, Conclusion]], deg: FloatArray
    ) -> FloatArray:
        # scikit-fuzzy: one cut per term (max over its rules), min implication, max aggregation.
        blocks = self.system.blocks
        if ov.aggregation != "max" or any(
            blocks[int(self.rule_block[g])].implication != "min" or c.complement for g, _, c in concl
        ):
            raise ValueError(
                f"output {ov.name!r}: scikit-fuzzy's integration needs min implication, max "
                "aggregation and no complemented conclusions"
            )
        cuts: dict[int, FloatArray] = {}
        for k, (_, t, _) in enumerate(concl):
            cuts[t] = deg[k] if t not in cuts else np.maximum(cuts[t], deg[k])
        terms = sorted(cuts)
        samples = np.stack([ov.terms[t].membership(y) for t in terms])
        return defuzzify_skfuzzy(ov.defuzzifier.method, y, np.stack([cuts[t] for t in terms]), samples)

    def _fast_table(self, i: int, ov: OutputVariable, y: FloatArray) -> _Table | None:
        blocks = self.system.blocks
        concl = self.conclusions[i]
        if ov.defuzzifier.method != "centroid" or ov.aggregation != "max" or not concl:
            return None
        if ov.defuzzifier.sampling == "skfuzzy":
            return None
        if any(
            blocks[int(self.rule_block[g])].implication != "min" or c.complement or c.hedges
            for g, _, c in concl
        ):
            return None
        keys = sorted({t for _, t, _ in concl})
        m = np.stack([ov.terms[k].membership(y) for k in keys])  # (T, N)
        if not np.all(np.isfinite(m)) or np.any(m < 0):
            return None
        support = m > 0
        if support.sum(axis=0).max(initial=0) > 4:
            return None
        found: set[tuple[int, ...]] = set()
        for j in range(y.size):
            members = tuple(int(t) for t in np.flatnonzero(support[:, j]))
            for size in range(1, len(members) + 1):
                found.update(itertools.combinations(members, size))
        subsets = sorted(found, key=lambda s: (len(s), s))
        if not subsets:
            return None
        ms = np.stack([m[list(s)].min(axis=0) for s in subsets])  # (S, N)
        knots = np.unique(np.concatenate([[0.0], ms.ravel(), [m.max()]]))
        # Merge knots that differ by rounding only (0.2 and 0.2 + 4e-16 from two formulas).
        knots = knots[np.concatenate([[True], np.diff(knots) > 1e-12])]
        if len(subsets) * knots.size * y.size > _FAST_TABLE_CELLS:
            return None  # the table would grow with the square of the resolution: sample instead
        # F_S(a) = sum_j min(a, m_Sj) and G_S(a) = sum_j y_j min(a, m_Sj) at every knot.
        cut = np.minimum(knots[None, :, None], ms[:, None, :])  # (S, K, N)
        f = cut.sum(axis=2)
        g = cut @ y
        dk = np.diff(knots)
        tab = np.stack([f[:, :-1], np.diff(f, axis=1) / dk, g[:, :-1], np.diff(g, axis=1) / dk], axis=2)
        width = max(len(s) for s in subsets)
        subset_idx = np.array([list(s) + [s[0]] * (width - len(s)) for s in subsets], dtype=np.intp)
        pos = {k: p for p, k in enumerate(keys)}
        grouped = sorted(concl, key=lambda c: pos[c[1]])
        rule_order = np.array([gr for gr, _, _ in grouped], dtype=np.intp)
        starts_list: list[int] = []
        groups: list[list[int]] = [[] for _ in keys]
        for n_, (gr, t, _) in enumerate(grouped):
            if not groups[pos[t]]:
                starts_list.append(n_)
            groups[pos[t]].append(gr)
        signs = np.array([1.0 if len(s) % 2 else -1.0 for s in subsets])
        return _Table(
            keys=keys,
            rule_order=rule_order,
            starts=np.array(starts_list, dtype=np.intp),
            subset_idx=subset_idx,
            signs=signs,
            knots=knots,
            tab=tab,
            empty_below=float(np.abs(f[:, -1]).max()) * 1e-12,
            groups=groups,
            subsets=[list(s) for s in subsets],
            sign_list=signs.tolist(),
            knot_list=knots.tolist(),
            tab_list=tab.tolist(),
            f0=np.ascontiguousarray(tab[..., 0]).ravel(),
            f1=np.ascontiguousarray(tab[..., 1]).ravel(),
            g0=np.ascontiguousarray(tab[..., 2]).ravel(),
            g1=np.ascontiguousarray(tab[..., 3]).ravel(),
            row_base=(np.arange(len(subsets), dtype=np.intp) * (knots.size - 1))[:, None],
            knot_step=_uniform_step(knots),
        )

    @staticmethod
    def _fast_centroid(table: _Table, act: FloatArray) -> FloatArray:
        idx = table.subset_idx
        a = act[idx[:, 0]]
        for col in range(1, idx.shape[1]):
            a = np.minimum(a, act[idx[:, col]])
        knots = table.knots
        np.clip(a, 0.0, knots[-1], out=a)
        if table.knot_step > 0:  # evenly spaced knots: the cell by arithmetic
            j = (a * (1.0 / table.knot_step)).astype(np.intp)
            np.minimum(j, knots.size - 2, out=j)
        else:
            j = np.searchsorted(knots, a, side="right")
            j -= 1
            np.clip(j, 0, knots.size - 2, out=j)
        d = a - knots[j]
        j += table.row_base  # flat index into the (S, K - 1) tables
        den = table.signs @ (table.f0.take(j) + table.f1.take(j) * d)
        num = table.signs @ (table.g0.take(j) + table.g1.take(j) * d)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den > table.empty_below, num / den, np.nan)

    # -- one point, plain Python (the controller's per-frame call)
    def scalar(self, values: Sequence[float]) -> list[float] | None:
        """Outputs at one point, or None when the vector path must decide (NaN, no rule fired)."""
        rows: list[float] = []
        for i, x in enumerate(values):
            if not self.used[i]:
                continue
            if x != x:
                return None
            table = self.tables_in[i]
            assert table is not None
            kn = table.knot_list
            xc = kn[0] if x < kn[0] else (kn[-1] if x > kn[-1] else x)
            j = bisect.bisect_right(kn, xc) - 1
            if j > len(kn) - 2:
                j = len(kn) - 2
            dx = xc - kn[j]
            rows.extend(vr[j] + sr[j] * dx for vr, sr in zip(table.value_rows, table.slope_rows, strict=True))
        rows.append(0.0)
        rows.append(1.0)
        strengths: list[float] = []
        for bp in self.blocks:
            strengths.extend(bp.fire_scalar(rows))
        out: list[float] = []
        for out_table in self.tables:
            assert out_table is not None
            act = [max(strengths[g] for g in grp) for grp in out_table.groups]
            kn = out_table.knot_list
            top = kn[-1]
            num = 0.0
            den = 0.0
            for subset, sign, tab in zip(
                out_table.subsets, out_table.sign_list, out_table.tab_list, strict=True
            ):
                a = act[subset[0]] if len(subset) == 1 else min(act[k] for k in subset)
                if a <= 0.0:
                    a = 0.0
                elif a > top:
                    a = top
                j = bisect.bisect_right(kn, a) - 1
                if j > len(kn) - 2:
                    j = len(kn) - 2
                f0, f1, g0, g1 = tab[j]
                d = a - kn[j]
                den += sign * (f0 + f1 * d)
                num += sign * (g0 + g1 * d)
            if not den > out_table.empty_below:
                return None
            out.append(num / den)
        return out


class _BlockPlan:
    def __init__(self, block: RuleBlock, prop_id: Any) -> None:
        self.block = block
        self.conj = tnorm(block.conjunction)
        self.disj = snorm(block.disjunction)
        self.weights = np.array([r.weight for r in block.rules], dtype=np.float64)
        self.weight_list = self.weights.tolist()
        self.weighted = bool(np.any(self.weights != 1.0))
        self.threshold = block.activation_threshold
        self.groups: dict[str, tuple[list[int], list[list[int]]]] = {"and": ([], []), "or": ([], [])}
        self.trees: list[tuple[int, Any]] = []
        self.n = len(block.rules)

        def tree(e: Expression) -> Any:
            if isinstance(e, Proposition):
                return prop_id(e)
            return (e.op, [tree(o) for o in e.operands])

        self.flat: list[tuple[str, list[int]]] = []
        for r, rule in enumerate(block.rules):
            e = rule.antecedent
            if isinstance(e, Proposition):
                ids = [prop_id(e)]
                self.groups["and"][0].append(r)
                self.groups["and"][1].append(ids)
                self.flat.append(("and", ids))
            elif all(isinstance(o, Proposition) for o in e.operands):
                ids = [prop_id(o) for o in e.operands if isinstance(o, Proposition)]
                self.groups[e.op][0].append(r)
                self.groups[e.op][1].append(ids)
                self.flat.append((e.op, ids))
            else:
                self.trees.append((r, tree(e)))
                self.flat.append(("tree", []))
        self.index: dict[str, tuple[list[int], npt.NDArray[np.intp]]] = {}
        self.row_of: list[int] = []
        self.scalar_ok = not self.trees and block.conjunction in _SCALAR_T and block.disjunction in _SCALAR_S
        self.scalar_rules: list[tuple[Any, list[int], float]] = []

    def finish(self, n_rows: int, prop_row: list[int]) -> None:
        """Map propositions to membership rows; rows ``n_rows``/``n_rows + 1`` are all 0 / all 1."""
        self.row_of = prop_row
        for op in ("and", "or"):
            rows, ids = self.groups[op]
            if rows:
                width = max(len(i) for i in ids)
                pad = n_rows + 1 if op == "and" else n_rows  # the norm's identity element
                idx = np.array(
                    [[prop_row[p] for p in i] + [pad] * (width - len(i)) for i in ids], dtype=np.intp
                )
                self.index[op] = (rows, idx)
        # A full grid of two-proposition AND rules in row-major order (rule k on rows
        # a[k // m] and b[k % m]) is one broadcast product, without gathering rows.
        self.grid: tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]] | None = None
        and_rows, _ = self.groups["and"]
        if "and" in self.index and len(and_rows) == self.n and not self.trees and self.n > 1:
            idx = self.index["and"][1]
            if idx.shape[1] == 2:
                first = list(dict.fromkeys(idx[:, 0].tolist()))
                second = list(dict.fromkeys(idx[:, 1].tolist()))
                pairs = [tuple(r) for r in idx.tolist()]
                if and_rows == list(range(self.n)) and len(first) * len(second) == self.n:
                    if pairs == [(a, b) for a in first for b in second]:
                        self.grid = (np.array(first, dtype=np.intp), np.array(second, dtype=np.intp))
                    elif pairs == [(a, b) for b in second for a in first]:
                        self.grid = (np.array(second, dtype=np.intp), np.array(first, dtype=np.intp))
        if self.scalar_ok:
            t = _SCALAR_T[self.block.conjunction]
            s = _SCALAR_S[self.block.disjunction]
            self.scalar_rules = [
                (t if op == "and" else s, [prop_row[p] for p in ids], w)
                for (op, ids), w in zip(self.flat, self.weight_list, strict=True)
            ]

    def fire(self, stacked: FloatArray) -> FloatArray:
        n = stacked.shape[1]
        if self.grid is not None:
            a, b = self.grid
            out = self.conj(stacked[a][:, None, :], stacked[b][None, :, :]).reshape(self.n, n)
            if self.weighted:
                out = out * self.weights[:, None]
            if self.threshold > 0:
                out = np.where(out >= self.threshold, out, 0.0)
            return out
        out = np.zeros((self.n, n))
        for op, (rows, idx) in self.index.items():
            norm = self.conj if op == "and" else self.disj
            acc = stacked[idx[:, 0]]
            for col in range(1, idx.shape[1]):
                acc = norm(acc, stacked[idx[:, col]])
            if len(rows) == self.n:
                out = acc
            else:
                out[rows] = acc
        for r, t in self.trees:
            out[r] = self._eval_tree(t, stacked)
        if self.weighted:
            out = out * self.weights[:, None]
        if self.threshold > 0:
            out = np.where(out >= self.threshold, out, 0.0)
        return out

    def fire_scalar(self, rows: list[float]) -> list[float]:
        res: list[float] = []
        for fn, ids, w in self.scalar_rules:
            acc = rows[ids[0]]
            for k in ids[1:]:
                acc = fn(acc, rows[k])
            acc *= w
            res.append(acc if acc >= self.threshold else 0.0)
        return res

    def _eval_tree(self, t: Any, stacked: FloatArray) -> FloatArray:
        if isinstance(t, int):
            return np.asarray(stacked[self.row_of[t]], dtype=np.float64)
        op, parts = t
        norm = self.conj if op == "and" else self.disj
        acc = self._eval_tree(parts[0], stacked)
        for p in parts[1:]:
            acc = norm(acc, self._eval_tree(p, stacked))
        return acc
