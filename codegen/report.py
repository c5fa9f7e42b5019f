"""The error of a table set against its floating-point rule base, over every input code pair.

For each output the error at code pair ``(q0, q1)`` is
``dequantise(model(q0, q1)) - rule_base(x0(q0), x1(q1))`` in output units, where
``x0(q0)``, ``x1(q1)`` are the input values the codes stand for.  It includes the
interpolation error, the rounding of the nodes and the rounding of the output to Q7
(0.5 code, i.e. ``range / 508``).  Percentages are of the output's range ``hi - lo``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codegen.tables import Sampled, TableSet
from fuzzy.atomic import atomic_output

__all__ = ["ErrorReport", "OutputError", "WorstPoint", "error_report", "plot_errors"]


def _r(x: float) -> float:
    """Round for the JSON report: 6 decimals, stable across platforms."""
    return round(float(x), 6)


@dataclass(frozen=True, slots=True)
class WorstPoint:
    """Where an output's largest error sits: the input codes, their values, both outputs."""

    codes: tuple[int, int]
    inputs: tuple[float, float]
    rule_base: float
    fixed_point: float
    fixed_point_code: int


@dataclass(frozen=True, slots=True)
class OutputError:
    """Error statistics of one output over all 65,536 code pairs (output units and % of range)."""

    name: str
    max_error: float
    max_error_pct: float
    rms_error: float
    rms_error_pct: float
    worst: WorstPoint


@dataclass(frozen=True, slots=True)
class ErrorReport:
    """The report of one table set; :meth:`to_json` is what ``report.json`` holds."""

    grid: str
    shape: tuple[int, int]
    method: str
    table_bytes: int
    outputs: tuple[OutputError, ...]

    @property
    def max_error_pct(self) -> float:
        """The worst output's max error, % of its range."""
        return max(o.max_error_pct for o in self.outputs)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


def error_report(tables: TableSet, sampled: Sampled) -> ErrorReport:
    """Compare the fixed-point model with the rule base on all code pairs.

    Parameters
    ----------
    tables : TableSet
    sampled : Sampled
        :func:`codegen.tables.sample_rule_base` of the same system and quantisation.
    """
    if sampled.quant != tables.quant:
        raise ValueError("the sampled rule base and the tables use different quantisations")
    fixed = tables.all_codes()
    q0, q1 = (q.codes() for q in tables.quant.inputs)
    outs: list[OutputError] = []
    for o in tables.quant.outputs:
        y = o.dequantise(fixed[o.name])
        ref = sampled.values[o.name]
        err = y - ref
        a, b = np.unravel_index(int(np.argmax(np.abs(err))), err.shape)
        worst = WorstPoint(
            codes=(int(q0[a]), int(q1[b])),
            inputs=(
                _r(float(tables.quant.inputs[0].dequantise(q0[a]))),
                _r(float(tables.quant.inputs[1].dequantise(q1[b]))),
            ),
            rule_base=_r(ref[a, b]),
            fixed_point=_r(y[a, b]),
            fixed_point_code=int(fixed[o.name][a, b]),
        )
        mx = float(np.abs(err).max())
        rms = float(np.sqrt(np.mean(err**2)))
        outs.append(
            OutputError(
                name=o.name,
                max_error=_r(mx),
                max_error_pct=_r(100.0 * mx / o.span),
                rms_error=_r(rms),
                rms_error_pct=_r(100.0 * rms / o.span),
                worst=worst,
            )
        )
    return ErrorReport(
        grid=tables.grid.label,
        shape=tables.grid.shape,
        method=tables.method,
        table_bytes=tables.table_bytes,
        outputs=tuple(outs),
    )


def plot_errors(tables: TableSet, sampled: Sampled, path: str | Path) -> Path:
    """Write a heat map of each output's error (output units) over the input plane, breakpoints drawn.

    Returns the path written (PNG).
    """
    # a bare Figure (no pyplot) renders with Agg when saved and leaves the user's backend alone
    from matplotlib.figure import Figure

    fixed = tables.all_codes()
    qi = tables.quant.inputs
    x0 = qi[0].dequantise(qi[0].codes())
    x1 = qi[1].dequantise(qi[1].codes())
    n = len(tables.quant.outputs)
    fig = Figure(figsize=(5.2 * n, 4.4))
    axes = fig.subplots(1, n, squeeze=False)
    rep = error_report(tables, sampled)
    for ax, o, oe in zip(axes[0], tables.quant.outputs, rep.outputs, strict=True):
        err = o.dequantise(fixed[o.name]) - sampled.values[o.name]
        lim = max(float(np.abs(err).max()), 1e-12)
        im = ax.pcolormesh(x1, x0, err, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="nearest")
        for b in tables.grid.axes[0].breaks:
            ax.axhline(float(qi[0].dequantise(b + qi[0].code_min)), color="k", lw=0.3, alpha=0.4)
        for b in tables.grid.axes[1].breaks:
            ax.axvline(float(qi[1].dequantise(b + qi[1].code_min)), color="k", lw=0.3, alpha=0.4)
        ax.plot([oe.worst.inputs[1]], [oe.worst.inputs[0]], "x", color="k", ms=9, mew=2)
        ax.set_xlabel(qi[1].name)
        ax.set_ylabel(qi[0].name)
        ax.set_title(
            f"{o.name}: fixed - float\nmax {oe.max_error:.4g} ({oe.max_error_pct:.2f} %), "
            f"rms {oe.rms_error:.3g} ({oe.rms_error_pct:.2f} %)",
            fontsize=9,
        )
        fig.colorbar(im, ax=ax, label=f"{o.name} error")
    fig.suptitle(f"{tables.grid.label} {tables.method}, {tables.table_bytes} table bytes", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    with atomic_output(out) as tmp:
        fig.savefig(tmp, dpi=80)
    return out
