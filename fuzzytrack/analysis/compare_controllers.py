"""The fair comparison: controllers paired on the same runs in every (plant, dropout) cell.

``fuzzytrack experiment compare`` runs the given controllers (and the paper's ``crisp``)
on one split of an experiment spec, by default the held-out ``test`` split, on every
plant variant (:data:`fuzzytrack.sim.variants.PLANT_VARIANTS`: with and without the
acceleration ramp) and every dropout model of the spec (i.i.d. and the Gilbert-Elliott
bursts), through :func:`fuzzytrack.analysis.experiments.evaluate` (any executor; the
finished chunks under ``DIR/chunks`` make it resumable).  Within a cell every controller
runs the same (family, seed) runs, so each comparison is paired on them, pooled over the
families.

Per cell, pair of controllers ``a - b`` (every later one against every earlier one, or
each against ``reference``) and metric of :data:`COMPARE_METRICS`:

* the **mean paired difference** ``a - b`` with its percentile-bootstrap 95 % CI
  (:func:`fuzzytrack.analysis.statistics.estimate` of the differences): by how much;
* the **test**: yes/no metrics (``success``, ``approach_contact``) by the exact McNemar
  test, a two-sided binomial test of the discordant pairs
  (:func:`scipy.stats.binomtest` of ``k`` pairs where only ``a`` has it, of all
  discordant pairs, at 1/2); measured metrics by the Wilcoxon signed-rank test
  (:func:`scipy.stats.wilcoxon`, zero differences dropped; exact up to 50 pairs without
  ties, else the normal approximation with the tie correction);
* the **Holm-adjusted** p-value (:func:`fuzzytrack.analysis.statistics.holm`) across the
  whole table, every cell, pair and metric together (one family of tests);
* the **verdict**: ``no detectable difference`` where the adjusted p >= 0.05; otherwise
  who is better (by :data:`fuzzytrack.analysis.metrics.LOWER_IS_BETTER`; the tuning
  objective is lower-is-better) and by how much.  The direction is the test's: the
  sign of the discordant-pair excess (McNemar) or of the signed-rank sum ``R+ - R-``
  (Wilcoxon).  Where a skewed distribution puts the mean difference on the other side,
  the verdict says ``mixed`` instead of picking a winner.

``objective`` is the tuning objective of each run
(:func:`fuzzytrack.analysis.tuning.objective`, the weighted sum every tuned controller
was tuned on), so that the table also answers "which is better on what was optimised".

Files: ``runs.csv`` (every run of every cell), ``summary.csv`` (per cell, controller and
metric: mean [bootstrap CI], rates with Wilson CIs), ``comparison.csv`` (the table
above), ``report.md`` / ``report.html`` with ``forest.png`` (the paired differences and
their CIs, a forest plot) and ``success.png``, and ``compare.json`` (the set-up).
"""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from fuzzy.atomic import atomic_output, write_text_atomic
from fuzzy.controller import Controller
from fuzzytrack.analysis.experiments import DEFAULT_BATCH, RUN_COLUMNS, evaluate, write_csv_atomic
from fuzzytrack.analysis.html import format_p_value, markdown_table
from fuzzytrack.analysis.metrics import LOWER_IS_BETTER
from fuzzytrack.analysis.statistics import estimate, holm, success_rate
from fuzzytrack.analysis.tuning import objective
from fuzzytrack.sim.families import ExperimentSpec
from fuzzytrack.sim.variants import PLANT_VARIANTS

__all__ = [
    "ALPHA",
    "CELL_SUMMARY_COLUMNS",
    "COMPARE_METRICS",
    "COMPARISON_COLUMNS",
    "CellSummary",
    "CompareReport",
    "CompareRun",
    "Difference",
    "build_compare_report",
    "cell_summaries",
    "comparison_table",
    "run_compare",
    "with_objective",
]

#: Significance level the verdicts use, on Holm-adjusted p-values.
ALPHA = 0.05
#: Metrics compared, in table order.
COMPARE_METRICS: tuple[str, ...] = (
    "success",
    "objective",
    "fraction_in_zone",
    "rms_bearing_deg",
    "rms_distance_m",
    "rate_tv_per_s",
    "wheel_jerk_rms_mps3",
    "approach_contact",
)
_BINARY = frozenset({"success", "approach_contact"})
_LOWER = {**LOWER_IS_BETTER, "objective": True}
_UNITS = {
    "rms_bearing_deg": "deg",
    "rms_distance_m": "m",
    "rate_tv_per_s": "1/s",
    "wheel_jerk_rms_mps3": "m/s^3",
}

COMPARISON_COLUMNS: tuple[str, ...] = (
    "plant",
    "dropout",
    "controller_a",
    "controller_b",
    "metric",
    "n",
    "mean_a",
    "mean_b",
    "mean_diff",
    "ci_low",
    "ci_high",
    "median_diff",
    "test",
    "p_value",
    "p_holm",
    "better",
    "verdict",
)
CELL_SUMMARY_COLUMNS: tuple[str, ...] = (
    "plant",
    "dropout",
    "controller",
    "metric",
    "statistic",
    "estimate",
    "ci_low",
    "ci_high",
    "n",
    "detail",
)


@dataclass(frozen=True, slots=True)
class Difference:
    """One row of ``comparison.csv``: ``a - b`` on one metric in one (plant, dropout) cell.

    ``better`` is the better controller's label, ``""`` when no difference is detectable
    (Holm-adjusted p >= :data:`ALPHA`) and ``"mixed"`` when the test and the mean
    difference point different ways.
    """

    plant: str
    dropout: str
    controller_a: str
    controller_b: str
    metric: str
    n: int
    mean_a: float
    mean_b: float
    mean_diff: float
    ci_low: float
    ci_high: float
    median_diff: float
    test: str
    p_value: float
    p_holm: float
    better: str
    verdict: str


@dataclass(frozen=True, slots=True)
class CellSummary:
    """One row of ``summary.csv``: a controller's metric in one cell, with its 95 % CI."""

    plant: str
    dropout: str
    controller: str
    metric: str
    statistic: str
    estimate: float
    ci_low: float
    ci_high: float
    n: int
    detail: str


@dataclass(frozen=True)
class CompareRun:
    """The runs of a comparison and how they were made."""

    rows: list[dict[str, Any]]
    cells: tuple[tuple[str, str], ...]
    chunks: int
    reused_chunks: int
    wall_s: float
    simulated_s: float


@dataclass(frozen=True)
class CompareReport:
    """What :func:`build_compare_report` wrote and computed."""

    runs_csv: Path
    summary_csv: Path
    comparison_csv: Path
    markdown: Path
    html: Path
    plots: tuple[Path, ...]
    summary: list[CellSummary]
    table: list[Difference]


@dataclass(frozen=True, slots=True)
class _MeanDiff:
    mean: float
    low: float
    high: float


def _seed(*parts: str) -> int:
    return zlib.crc32("|".join(parts).encode("utf-8"))


def with_objective(
    rows: Sequence[Mapping[str, Any]], durations_s: Mapping[str, float]
) -> list[dict[str, Any]]:
    """Copies of ``rows`` with each run's tuning objective in column ``objective``."""
    return [{**r, "objective": objective([r], durations_s)} for r in rows]


def _by_cell(
    rows: Sequence[Mapping[str, Any]],
) -> dict[tuple[str, str], dict[str, dict[tuple[str, int], Mapping[str, Any]]]]:
    out: dict[tuple[str, str], dict[str, dict[tuple[str, int], Mapping[str, Any]]]] = {}
    for r in rows:
        cell = out.setdefault((r["plant"], r["dropout"]), {})
        cell.setdefault(r["controller"], {})[(r["family"], int(r["seed"]))] = r
    return out


def _pairs(controllers: Sequence[str], reference: str | None) -> list[tuple[str, str]]:
    if reference is not None:
        return [(c, reference) for c in controllers if c != reference]
    return [(a, b) for j, a in enumerate(controllers) for b in controllers[:j]]


def _signed_rank_direction(d: np.ndarray) -> float:
    """``R+ - R-`` of the nonzero differences: the side the Wilcoxon test leans to."""
    nz = d[d != 0]
    if nz.size == 0:
        return 0.0
    ranks = stats.rankdata(np.abs(nz))
    return float(ranks[nz > 0].sum() - ranks[nz < 0].sum())


def _wilcoxon(d: np.ndarray) -> tuple[float, str]:
    """Two-sided Wilcoxon signed-rank p-value of the differences ``d`` (zeros dropped) and its method.

    Exact (scipy's null distribution) for up to 50 nonzero differences without tied
    magnitudes; otherwise the normal approximation with the tie correction, not scipy's
    ``auto`` choice of a permutation test, which takes seconds per test for small samples
    with ties.
    """
    nz = d[d != 0]
    if nz.size == 0:
        return 1.0, "Wilcoxon signed-rank"
    ties = np.unique(np.abs(nz)).size < nz.size
    method = "exact" if nz.size <= 50 and not ties else "approx"
    res = stats.wilcoxon(nz, method=method)
    return float(res.pvalue), f"Wilcoxon signed-rank ({method})"


def _mcnemar(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Exact McNemar p-value and the discordant excess ``#(a only) - #(b only)``."""
    a_only = int(np.count_nonzero((x > 0.5) & (y <= 0.5)))
    b_only = int(np.count_nonzero((x <= 0.5) & (y > 0.5)))
    if a_only + b_only == 0:
        return 1.0, 0.0
    return float(stats.binomtest(a_only, a_only + b_only, 0.5).pvalue), float(a_only - b_only)


def _number(v: float, metric: str) -> str:
    if not math.isfinite(v):
        return "-"
    if metric in _BINARY:
        return f"{100 * v:+.1f} pp"
    digits = 3 if metric in ("fraction_in_zone", "rms_distance_m", "objective") else 2
    unit = _UNITS.get(metric, "")
    return f"{v:+.{digits}f}" + (f" {unit}" if unit else "")


def _verdict(
    a: str, b: str, metric: str, diff: _MeanDiff, direction: float, p_holm: float
) -> tuple[str, str]:
    if not math.isfinite(p_holm) or p_holm >= ALPHA or direction == 0:
        return "", "no detectable difference"
    lower = _LOWER[metric]
    winner = a if (direction < 0) == lower else b
    mean_side = diff.mean < 0 if lower else diff.mean > 0  # True: the mean favours a
    if diff.mean != 0 and mean_side != (winner == a):
        return "mixed", (
            f"mixed: the {'McNemar' if metric in _BINARY else 'Wilcoxon'} test favours {winner}, "
            f"the mean difference the other ({_number(diff.mean, metric)})"
        )
    span = f"[{_number(diff.low, metric)}, {_number(diff.high, metric)}]"
    return winner, f"{winner} better: {a} - {b} = {_number(diff.mean, metric)} {span}"


def comparison_table(
    rows: Sequence[Mapping[str, Any]],
    controllers: Sequence[str],
    *,
    reference: str | None = None,
    metrics: Sequence[str] = COMPARE_METRICS,
) -> list[Difference]:
    """The paired differences of every cell, pair and metric, Holm-adjusted together.

    Parameters
    ----------
    rows : sequence of mapping
        Runs (``runs.csv`` rows, with ``objective`` when it is among ``metrics``: see
        :func:`with_objective`).
    controllers : sequence of str
        Labels in table order; pairs are every later one against every earlier one
        (``a - b``), or each against ``reference``.
    reference : str, optional
        Compare every other controller against this one only.
    metrics : sequence of str
        Columns to compare.

    Raises
    ------
    ValueError
        ``reference`` is not among ``controllers``, or a cell lacks a controller.
    """
    if reference is not None and reference not in controllers:
        raise ValueError(f"reference {reference!r} is not one of the controllers ({', '.join(controllers)})")
    raw: list[tuple[Difference, float]] = []
    for (plant, dropout), by_ctl in _by_cell(rows).items():
        missing = [c for c in controllers if c not in by_ctl]
        if missing:
            raise ValueError(f"cell plant={plant} dropout={dropout}: no runs of controller {missing[0]!r}")
        for a, b in _pairs(controllers, reference):
            keys = sorted(set(by_ctl[a]) & set(by_ctl[b]))
            for metric in metrics:
                x = np.array([float(by_ctl[a][k][metric]) for k in keys])
                y = np.array([float(by_ctl[b][k][metric]) for k in keys])
                keep = np.isfinite(x) & np.isfinite(y)
                x, y = x[keep], y[keep]
                if x.size == 0:
                    continue
                d = x - y
                seed = _seed(plant, dropout, a, b, metric)
                mean = estimate(d, statistic="mean", seed=seed)
                if metric in _BINARY:
                    p, direction = _mcnemar(x, y)
                    test = "McNemar exact"
                    median = float(np.median(d))
                else:
                    p, test = _wilcoxon(d)
                    direction = _signed_rank_direction(d)
                    median = float(np.median(d))
                row = Difference(
                    plant,
                    dropout,
                    a,
                    b,
                    metric,
                    int(x.size),
                    float(np.mean(x)),
                    float(np.mean(y)),
                    mean.estimate,
                    mean.ci_low,
                    mean.ci_high,
                    median,
                    test,
                    p,
                    math.nan,
                    "",
                    "",
                )
                raw.append((row, direction))
    adjusted = holm([r.p_value for r, _ in raw])
    out = []
    for (r, direction), p_holm in zip(raw, adjusted, strict=True):
        better, verdict = _verdict(
            r.controller_a,
            r.controller_b,
            r.metric,
            _MeanDiff(r.mean_diff, r.ci_low, r.ci_high),
            direction,
            p_holm,
        )
        out.append(Difference(**{**asdict(r), "p_holm": p_holm, "better": better, "verdict": verdict}))
    return out


def cell_summaries(
    rows: Sequence[Mapping[str, Any]], controllers: Sequence[str], *, metrics: Sequence[str] = COMPARE_METRICS
) -> list[CellSummary]:
    """Per cell, controller and metric: the mean with its bootstrap CI (rates: Wilson CI)."""
    out = []
    for (plant, dropout), by_ctl in _by_cell(rows).items():
        for c in controllers:
            runs = list(by_ctl.get(c, {}).values())
            if not runs:
                continue
            for metric in metrics:
                v = np.array([float(r[metric]) for r in runs])
                if metric in _BINARY:
                    s = success_rate(v > 0.5)
                    out.append(
                        CellSummary(
                            plant,
                            dropout,
                            c,
                            metric,
                            "rate (Wilson CI)",
                            s.rate,
                            s.ci_low,
                            s.ci_high,
                            s.n,
                            f"{s.successes} of {s.n}",
                        )
                    )
                else:
                    e = estimate(v, seed=_seed(plant, dropout, c, metric))
                    out.append(
                        CellSummary(
                            plant, dropout, c, metric, "mean", e.estimate, e.ci_low, e.ci_high, e.n, ""
                        )
                    )
    return out


def run_compare(
    spec: ExperimentSpec,
    *,
    controllers: Mapping[str, Callable[[], Controller]],
    split: str = "test",
    seeds: int | None = None,
    plants: Sequence[str] | None = None,
    dropouts: Sequence[str] | None = None,
    families: Sequence[str] | None = None,
    executor: str | Any = "local",
    workers: int | None = None,
    batch: int = DEFAULT_BATCH,
    out_dir: str | Path | None = None,
    progress: bool = True,
) -> CompareRun:
    """Run every controller in every (plant, dropout) cell on the same runs.

    Parameters
    ----------
    spec : ExperimentSpec
        Families, splits and dropout models.
    controllers : mapping of label to factory
        As :func:`fuzzytrack.analysis.experiments.evaluate` takes them.
    split, seeds, families, executor, workers, batch
        As :func:`~fuzzytrack.analysis.experiments.evaluate`.
    plants : sequence of str, optional
        Plant variants (default: all of :data:`~fuzzytrack.sim.variants.PLANT_VARIANTS`).
    dropouts : sequence of str, optional
        Dropout models of the spec (default: all it defines).
    out_dir : path, optional
        Finished chunks are kept under ``out_dir/chunks``; a later call resumes from them.
    progress : bool
        tqdm bars on stderr: the cells, and the runs of the current cell.

    Raises
    ------
    ValueError
        An unknown plant variant or dropout model (one line), fewer than two controllers.
    """
    from tqdm import tqdm

    if len(controllers) < 2:
        raise ValueError("compare needs at least two controllers")
    pl = list(plants) if plants else list(PLANT_VARIANTS)
    dr = list(dropouts) if dropouts else list(spec.dropouts)
    for p in pl:
        if p not in PLANT_VARIANTS:
            raise ValueError(f"unknown plant variant {p!r}; expected one of {', '.join(PLANT_VARIANTS)}")
    for d in dr:
        if d not in spec.dropouts:
            raise ValueError(
                f"{spec.path}: dropout model {d!r} is not defined (have {', '.join(spec.dropouts)})"
            )
    cells = tuple((p, d) for p in pl for d in dr)
    rows: list[dict[str, Any]] = []
    chunks = reused = 0
    wall = simulated = 0.0
    for plant, dropout in tqdm(cells, desc="compare", unit="cell", disable=not progress):
        res = evaluate(
            spec,
            split=split,
            seeds=seeds,
            controllers=controllers,
            plant=plant,
            dropout=dropout,
            families=families,
            executor=executor,
            workers=workers,
            batch=batch,
            out_dir=out_dir,
            progress=progress,
        )
        rows.extend(res.rows)
        chunks += res.chunks
        reused += res.reused_chunks
        wall += res.wall_s
        simulated += res.simulated_s
    return CompareRun(rows, cells, chunks, reused, wall, simulated)


def _colour(i: int) -> str:
    return ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"][i % 6]


def _plot_forest(table: Sequence[Difference], cells: Sequence[tuple[str, str]], path: Path) -> Path:
    """Mean paired differences with their CIs: one panel per metric, one row per pair, a marker per cell.

    Filled markers: detectable (Holm p < 0.05); hollow: no detectable difference.
    """
    from matplotlib.figure import Figure

    metrics = list(dict.fromkeys(t.metric for t in table))
    pairs = list(dict.fromkeys((t.controller_a, t.controller_b) for t in table))
    ncol = min(4, max(1, len(metrics)))
    nrow = math.ceil(len(metrics) / ncol)
    fig = Figure(figsize=(4.2 * ncol, nrow * (0.32 * len(pairs) * max(1, len(cells)) / 2 + 1.6)))
    step = 0.8 / max(1, len(cells))
    index = {(t.plant, t.dropout, t.controller_a, t.controller_b, t.metric): t for t in table}
    for mi, metric in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, mi + 1)
        for ci, (plant, dropout) in enumerate(cells):
            for pi, (a, b) in enumerate(pairs):
                t = index.get((plant, dropout, a, b, metric))
                if t is None or not math.isfinite(t.mean_diff):
                    continue
                lo = t.mean_diff - t.ci_low if math.isfinite(t.ci_low) else 0.0
                hi = t.ci_high - t.mean_diff if math.isfinite(t.ci_high) else 0.0
                detected = t.better not in ("",)
                ax.errorbar(
                    [t.mean_diff],
                    [pi + ci * step],
                    xerr=[[max(lo, 0.0)], [max(hi, 0.0)]],
                    fmt="o",
                    color=_colour(ci),
                    mfc=_colour(ci) if detected else "white",
                    capsize=2,
                    ms=4,
                    label=f"{plant}, {dropout}" if pi == 0 else None,
                )
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_yticks(
            [i + 0.4 - step / 2 for i in range(len(pairs))],
            [f"{a} - {b}" for a, b in pairs] if mi % ncol == 0 else [""] * len(pairs),
            fontsize=7,
        )
        ax.invert_yaxis()
        better = "lower" if _LOWER.get(metric, True) else "higher"
        unit = _UNITS.get(metric, "")
        unit = "share of runs" if metric in _BINARY else unit
        ax.set_title(f"{metric}" + (f" ({unit})" if unit else "") + f"\n{better} is better for a", fontsize=8)
        ax.grid(axis="x", alpha=0.3)
        if mi == 0:
            ax.legend(loc="best", fontsize=7)
    fig.suptitle("mean paired difference a - b, bootstrap 95 % CI (hollow: no detectable difference, Holm)")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))  # room for the title above the panels
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _plot_success(
    summary: Sequence[CellSummary], controllers: Sequence[str], cells: Sequence[tuple[str, str]], path: Path
) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 0.3 * len(controllers) * len(cells) + 1.5))
    ax = fig.add_subplot(1, 1, 1)
    by = {(s.plant, s.dropout, s.controller): s for s in summary if s.metric == "success"}
    step = 0.8 / max(1, len(cells))
    for ci, (plant, dropout) in enumerate(cells):
        xs, ys, lo, hi = [], [], [], []
        for k, c in enumerate(controllers):
            s = by.get((plant, dropout, c))
            if s is None:
                continue
            xs.append(s.estimate)
            ys.append(k + ci * step)
            lo.append(s.estimate - s.ci_low)
            hi.append(s.ci_high - s.estimate)
        ax.errorbar(xs, ys, xerr=[lo, hi], fmt="o", color=_colour(ci), capsize=3, label=f"{plant}, {dropout}")
    ax.set_yticks([k + 0.4 - step / 2 for k in range(len(controllers))], list(controllers))
    ax.invert_yaxis()
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("success rate, Wilson 95 % CI")
    ax.legend(loc="best", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=90)
    return path


def _fmt(v: float, metric: str) -> str:
    if not math.isfinite(v):
        return "-"
    digits = 3 if metric in ("fraction_in_zone", "rms_distance_m", "objective") else 2
    return f"{v:.{digits}f}"


def _short(t: Difference) -> str:
    """A table cell: who is better and by how much, or ``n.d.``."""
    if t.better == "":
        return f"n.d. (p {format_p_value(t.p_holm)})"
    if t.better == "mixed":
        return f"mixed (p {format_p_value(t.p_holm)})"
    return (
        f"**{t.better}** {_number(t.mean_diff, t.metric)} "
        f"[{_number(t.ci_low, t.metric)}, {_number(t.ci_high, t.metric)}] (p {format_p_value(t.p_holm)})"
    )


def build_compare_report(
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | Path,
    *,
    controllers: Sequence[str],
    durations_s: Mapping[str, float],
    reference: str | None = None,
    meta: Mapping[str, Any] | None = None,
    title: str = "fuzzytrack experiment compare",
) -> CompareReport:
    """Write ``runs.csv``, ``summary.csv``, ``comparison.csv``, the plots and ``report.md``/``.html``.

    Parameters
    ----------
    rows : sequence of mapping
        Runs of every cell (``runs.csv`` rows).
    out_dir : path
        Where the files go (written atomically).
    controllers : sequence of str
        Labels in table order.
    durations_s : mapping
        Each family's run duration (the objective's time term).
    reference : str, optional
        Compare against this controller only.
    meta : mapping, optional
        Set-up lines for the report (``compare.json`` holds them too).
    title : str
        The report's heading.
    """
    from fuzzytrack.analysis.html import write_html

    if not rows:
        raise ValueError("no runs to compare")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs_csv = write_csv_atomic(out / "runs.csv", RUN_COLUMNS, rows)
    scored = with_objective(rows, durations_s)
    table = comparison_table(scored, controllers, reference=reference)
    summary = cell_summaries(scored, controllers)
    cells = list(dict.fromkeys((r["plant"], r["dropout"]) for r in rows))
    c_csv = write_csv_atomic(out / "comparison.csv", COMPARISON_COLUMNS, (asdict(t) for t in table))
    s_csv = write_csv_atomic(out / "summary.csv", CELL_SUMMARY_COLUMNS, (asdict(s) for s in summary))
    plots = (
        _plot_forest(table, cells, out / "forest.png"),
        _plot_success(summary, controllers, cells, out / "success.png"),
    )
    md = [f"# {title}", ""]
    if meta:
        md += ["## Set-up", "", *(f"- **{k}**: {v}" for k, v in meta.items()), ""]
    md += [
        "Within each (plant, dropout) cell every controller ran the same (family, seed) runs, so "
        "each comparison is paired on them, pooled over the families. Differences are a - b: the "
        "mean paired difference with its bootstrap 95 % CI (percentage points for yes/no metrics); "
        "tests: exact McNemar for success and approach contact, Wilcoxon signed-rank otherwise; "
        f"p-values Holm-adjusted across all {len(table)} tests of the table. Where the adjusted "
        f"p >= {ALPHA:g} the table says n.d. (no detectable difference). `objective` is the tuning "
        "objective per run (lower is better).",
        "",
        "![paired differences](forest.png)",
        "",
        "![success](success.png)",
        "",
    ]
    by_s = {(s.plant, s.dropout, s.controller, s.metric): s for s in summary}
    by_t = {(t.plant, t.dropout, t.controller_a, t.controller_b, t.metric): t for t in table}
    pairs = list(dict.fromkeys((t.controller_a, t.controller_b) for t in table))
    for plant, dropout in cells:
        md += [f"## plant {plant}, dropout {dropout}", ""]
        srows = []
        for c in controllers:
            cells_txt = [c]
            for m in COMPARE_METRICS:
                s = by_s.get((plant, dropout, c, m))
                if s is None:
                    cells_txt.append("-")
                elif m in _BINARY:
                    cells_txt.append(f"{s.detail} ({100 * s.ci_low:.0f}-{100 * s.ci_high:.0f} %)")
                else:
                    cells_txt.append(f"{_fmt(s.estimate, m)} [{_fmt(s.ci_low, m)}, {_fmt(s.ci_high, m)}]")
            srows.append(cells_txt)
        md += [markdown_table(["controller", *COMPARE_METRICS], srows), ""]
        drows = []
        for a, b in pairs:
            row = [f"{a} - {b}"]
            for m in COMPARE_METRICS:
                t = by_t.get((plant, dropout, a, b, m))
                row.append("-" if t is None else _short(t))
            drows.append(row)
        md += [markdown_table(["a - b", *COMPARE_METRICS], drows), ""]
    md += [
        "Every run: `runs.csv`; every estimate: `summary.csv`; every comparison, with the raw and "
        "adjusted p-values and the test used: `comparison.csv`.",
        "",
    ]
    text = "\n".join(md)
    md_path = write_text_atomic(out / "report.md", text)
    html_path = write_html(text, out / "report.html", title=title)
    if meta is not None:
        write_text_atomic(out / "compare.json", json.dumps(dict(meta), indent=2))
    return CompareReport(runs_csv, s_csv, c_csv, md_path, html_path, plots, summary, table)
