"""From a rule file to ``fuzzy_tables.h``, ``fuzzy_tables.c`` and ``report.json`` (``fuzzytrack codegen``)."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from codegen.emit_c import CSources, emit_c, generator_version, write_c
from codegen.fit import FitMethod
from codegen.grid import UNIFORM_SIZES, Grid
from codegen.report import ErrorReport, error_report, plot_errors
from codegen.search import refine_grid
from codegen.source import RuleBase, load_rules
from codegen.tables import RuleSource, Sampled, TableSet, build_tables, sample_rule_base
from fuzzy.atomic import write_text_atomic

__all__ = [
    "CANDIDATE_SIZES",
    "ErrorBound",
    "Generated",
    "choose_grid",
    "generate",
    "parse_error_bound",
    "report_json",
]

#: Node counts per axis that ``--max-error`` tries (every pair, smallest tables first).
CANDIDATE_SIZES = tuple(n for n in UNIFORM_SIZES if 3 <= n <= 65)


@dataclass(frozen=True, slots=True)
class ErrorBound:
    """A max-error target: ``value`` in output units, or in % of each output's range when ``percent``."""

    value: float
    percent: bool

    def met_by(self, report: ErrorReport) -> bool:
        """Whether every output's max error is within the bound."""
        if self.percent:
            return all(o.max_error_pct <= self.value for o in report.outputs)
        return all(o.max_error <= self.value for o in report.outputs)

    def __str__(self) -> str:
        return f"{self.value:g} %" if self.percent else f"{self.value:g} (output units)"


def parse_error_bound(text: str) -> ErrorBound:
    """``"1%"`` (percent of each output's range) or ``"0.02"`` (output units)."""
    t = text.strip()
    pct = t.endswith("%")
    try:
        v = float(t[:-1] if pct else t)
    except ValueError:
        raise ValueError(f"--max-error {text!r}: expected a number, or a percentage such as 1%") from None
    if not (v > 0 and v == v and v != float("inf")):
        raise ValueError(f"--max-error {text!r}: must be a positive finite number")
    return ErrorBound(v, pct)


def choose_grid(
    system: RuleBase,
    bound: ErrorBound,
    *,
    method: FitMethod = "minimax",
    sampled: Sampled | None = None,
    source: RuleSource | None = None,
    blocked: bool = True,
    progress: bool = True,
) -> tuple[TableSet, ErrorReport]:
    """The smallest grid (by table bytes) whose every output meets ``bound``.

    Tries every pair of :data:`CANDIDATE_SIZES` in order of table bytes; then, when
    ``blocked``, the non-uniform grids of :func:`codegen.search.refine_grid` smaller
    than the uniform one found.

    Raises
    ------
    ValueError
        No candidate meets the bound; the message names the best one.
    """
    from tqdm import tqdm

    smp = sampled or sample_rule_base(system)
    n_out = len(smp.quant.outputs)
    cands = sorted(
        (Grid.uniform(a, b) for a in CANDIDATE_SIZES for b in CANDIDATE_SIZES),
        key=lambda g: (g.table_bytes(n_out), max(g.shape)),
    )
    best: tuple[float, str] | None = None
    found: tuple[TableSet, ErrorReport] | None = None
    for grid in tqdm(cands, desc="grids", unit="grid", disable=not progress, file=sys.stderr):
        tables = build_tables(system, grid, method=method, quant=smp.quant, sampled=smp, source=source)
        rep = error_report(tables, smp)
        if bound.met_by(rep):
            found = (tables, rep)
            break
        if best is None or rep.max_error_pct < best[0]:
            best = (rep.max_error_pct, grid.label)
    if blocked:
        # a non-uniform grid may meet the bound with fewer bytes than the best uniform one
        budget = found[1].table_bytes - 1 if found else 65 * 65 * n_out
        try:
            return refine_grid(
                system,
                smp,
                max_bytes=budget,
                method=method,
                accept=bound.met_by,
                source=source,
                progress=progress,
            )
        except ValueError:
            pass
    if found is not None:
        return found
    assert best is not None
    raise ValueError(
        f"no grid up to {CANDIDATE_SIZES[-1]}x{CANDIDATE_SIZES[-1]} meets --max-error {bound}; "
        f"the best was {best[1]} with {best[0]:.3f} % of range"
    )


@dataclass(frozen=True)
class Generated:
    """What :func:`generate` wrote."""

    tables: TableSet
    report: ErrorReport
    baseline: ErrorReport
    sources: CSources
    files: tuple[Path, ...]
    summary: dict[str, Any]


def report_json(
    tables: TableSet, report: ErrorReport, baseline: ErrorReport, files: list[str]
) -> dict[str, Any]:
    """The content of ``report.json`` (no timings or absolute paths, so it regenerates identically)."""
    src = tables.source
    return {
        "generator": generator_version(),
        "rules": {"path": src.path, "sha256": src.sha256} if src else None,
        "grid": report.grid,
        "shape": list(report.shape),
        "breakpoint_codes": {
            q.name: [int(b) + q.code_min for b in ax.breaks]
            for q, ax in zip(tables.quant.inputs, tables.grid.axes, strict=True)
        },
        "fit": tables.method,
        "quantisation": {
            "inputs": [q.describe() for q in tables.quant.inputs],
            "outputs": [q.describe() for q in tables.quant.outputs],
        },
        "table_bytes": report.table_bytes,
        "outputs": {
            o.name: {k: v for k, v in report.to_json()["outputs"][i].items() if k != "name"}
            for i, o in enumerate(report.outputs)
        },
        "baseline_sampled_bilinear": {
            o.name: {
                "max_error": o.max_error,
                "max_error_pct": o.max_error_pct,
                "rms_error": o.rms_error,
                "rms_error_pct": o.rms_error_pct,
            }
            for o in baseline.outputs
        },
        "files": files,
    }


def generate(
    rules: str | Path,
    out_dir: str | Path,
    *,
    grid: Grid | None = None,
    max_error: ErrorBound | None = None,
    max_bytes: int | None = None,
    method: FitMethod = "minimax",
    prefix: str = "fis",
    header_name: str = "fuzzy_tables.h",
    plot: bool = False,
    progress: bool = True,
    system: RuleBase | None = None,
    source: RuleSource | None = None,
) -> Generated:
    """Generate C tables and ``report.json`` for a rule file into ``out_dir``.

    Parameters
    ----------
    rules : path
        A rule file ``fuzzy.load`` reads (``.fis``, ``.fcl``, ``.fll``) with two inputs;
        with ``system``, the file ``system`` was made from (named in the banner).
    out_dir : path
    grid : Grid, optional
        The grid; 17x17 when none of ``grid``, ``max_error``, ``max_bytes`` is given.
    max_error : ErrorBound, optional
        Pick the smallest grid meeting it instead (:func:`choose_grid`).
    max_bytes : int, optional
        Search the best non-uniform grid within this many table bytes instead
        (:func:`codegen.search.refine_grid`).
    method : {'minimax', 'lsq', 'sample'}
    prefix, header_name : str
        See :func:`codegen.emit_c.emit_c`.
    plot : bool
        Also write ``error_heatmap.png``.
    system : RuleBase, optional
        The surface to tabulate instead of loading ``rules`` (e.g.
        :class:`fuzzy.linear.LinearSurface` of a linear parameter file).
    source : RuleSource, optional
        The banner's provenance (default: ``rules`` and its sha256).
    """
    if sum(x is not None for x in (grid, max_error, max_bytes)) > 1:
        raise ValueError("give only one of a grid, a max error or a byte budget")
    if system is None:
        system = load_rules(rules)
    if source is None:
        source = RuleSource.of_file(rules)
    try:
        smp = sample_rule_base(system)
    except ValueError as exc:
        raise ValueError(f"{rules}: {exc}") from None
    if max_error is not None:
        tables, rep = choose_grid(
            system, max_error, method=method, sampled=smp, source=source, progress=progress
        )
    elif max_bytes is not None:
        tables, rep = refine_grid(
            system, smp, max_bytes=max_bytes, method=method, source=source, progress=progress
        )
    else:
        g = grid or Grid.uniform(17, 17)
        tables = build_tables(system, g, method=method, quant=smp.quant, sampled=smp, source=source)
        rep = error_report(tables, smp)
    base_tables = build_tables(
        system, tables.grid, method="sample", quant=smp.quant, sampled=smp, source=source
    )
    baseline = error_report(base_tables, smp)
    command = f"fuzzytrack codegen {source.path} --grid {tables.grid.label} --fit {method}"
    if prefix != "fis":
        command += f" --prefix {prefix}"
    sources = emit_c(tables, prefix=prefix, header_name=header_name, report=rep, command=command)
    out = Path(out_dir)
    hp, cp = write_c(sources, out)
    files = [hp, cp]
    if plot:
        files.append(plot_errors(tables, smp, out / "error_heatmap.png"))
    summary = report_json(tables, rep, baseline, [p.name for p in files] + ["report.json"])
    rp = out / "report.json"
    write_text_atomic(rp, json.dumps(summary, indent=2) + "\n")
    files.append(rp)
    return Generated(tables, rep, baseline, sources, tuple(files), summary)
