"""Summaries, paired comparisons and the report of an experiment's runs table.

From ``runs.csv`` (:mod:`fuzzytrack.analysis.experiments`) this module makes

``summary.csv``
    per (family, split, controller, metric): ``estimate, ci_low, ci_high, n`` with the
    ``statistic`` used: the mean with a bootstrap 95 % CI for measured values; the rate
    with a Wilson interval for yes/no metrics (``success``, contacts); for
    ``time_to_success_s`` the median over the runs that succeeded (bootstrap CI, ``n``
    successes) with the Kaplan-Meier median over all runs in ``detail`` ("success in
    14 of 20, KM median 3.2 s"): censored runs are never averaged in.
``paired.csv``
    per (family, split, controller pair, metric): the median paired difference
    ``a - b`` on the same seeds, its bootstrap CI, the Wilcoxon signed-rank p-value,
    the Holm-adjusted p-value across the whole table and Cliff's delta.
    ``time_to_success_s`` is compared through ``success`` (censored times have no
    difference); ``letter_switches_per_s`` only between two letter controllers.
``report.md`` / ``report.html``
    those tables with plots: ``success.png`` (rates with Wilson intervals),
    ``distributions.png`` (per-run values per controller), ``paired.png`` (paired
    differences with their CIs).  The HTML is self-contained
    (:mod:`fuzzytrack.analysis.html`).  When firmware-loop rows are present, a section
    "Link and watchdog" tabulates their link metrics
    (:data:`fuzzytrack.analysis.metrics.LINK_METRICS`) per family and loop; the Python
    loop's are empty there (no wire, no watchdog), said so in the section.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fuzzy.atomic import atomic_output, write_text_atomic
from fuzzytrack.analysis.experiments import read_rows, write_csv_atomic
from fuzzytrack.analysis.html import format_p_value, markdown_table
from fuzzytrack.analysis.metrics import LINK_METRICS, LOWER_IS_BETTER, TASK_METRICS
from fuzzytrack.analysis.statistics import estimate, holm, km_median, paired, success_rate

__all__ = [
    "PAIRED_COLUMNS",
    "SUMMARY_COLUMNS",
    "ExperimentReport",
    "PairedRow",
    "SummaryRow",
    "build_report",
    "link_section",
    "paired_table",
    "summary_table",
    "write_experiment_report",
]

SUMMARY_COLUMNS: tuple[str, ...] = (
    "family",
    "split",
    "controller",
    "metric",
    "statistic",
    "estimate",
    "ci_low",
    "ci_high",
    "n",
    "detail",
)
PAIRED_COLUMNS: tuple[str, ...] = (
    "family",
    "split",
    "controller_a",
    "controller_b",
    "metric",
    "median_diff",
    "ci_low",
    "ci_high",
    "p_value",
    "p_holm",
    "effect_size",
    "n",
)
_BOOLEAN = ("success", "approach_contact", "ball_contact")
#: Metrics shown in the report's headline tables and plots.
HEADLINE: tuple[str, ...] = (
    "success",
    "fraction_in_zone",
    "rms_bearing_deg",
    "rms_distance_m",
    "rate_tv_per_s",
    "wheel_jerk_rms_mps3",
    "approach_contact",
    "ball_contact",
)
_UNITS = {
    "time_to_success_s": "s",
    "rms_bearing_deg": "deg",
    "rms_distance_m": "m",
    "rate_tv_per_s": "/s",
    "wheel_jerk_rms_mps3": "m/s^3",
    "letter_switches_per_s": "/s",
    "approach_min_distance_m": "m",
}


@dataclass(frozen=True, slots=True)
class SummaryRow:
    """One row of ``summary.csv``."""

    family: str
    split: str
    controller: str
    metric: str
    statistic: str
    estimate: float
    ci_low: float
    ci_high: float
    n: int
    detail: str


@dataclass(frozen=True, slots=True)
class PairedRow:
    """One row of ``paired.csv``."""

    family: str
    split: str
    controller_a: str
    controller_b: str
    metric: str
    median_diff: float
    ci_low: float
    ci_high: float
    p_value: float
    p_holm: float
    effect_size: float
    n: int


def _groups(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], dict[str, list[Mapping[str, Any]]]]:
    out: dict[tuple[str, str], dict[str, list[Mapping[str, Any]]]] = {}
    for r in rows:
        out.setdefault((r["family"], r["split"]), {}).setdefault(r["controller"], []).append(r)
    return out


def _seed(*parts: str) -> int:
    import zlib

    return zlib.crc32("|".join(parts).encode("utf-8"))


def summary_table(rows: Sequence[Mapping[str, Any]]) -> list[SummaryRow]:
    """Per (family, split, controller, metric) estimates (see the module notes)."""
    out: list[SummaryRow] = []
    for (fam, split), by_ctl in _groups(rows).items():
        for ctl, rs in by_ctl.items():
            for metric in TASK_METRICS:
                if metric in ("censored", "duration_s"):
                    continue
                vals = np.array([r[metric] for r in rs], dtype=float)
                if metric in _BOOLEAN:
                    sr = success_rate(vals > 0.5)
                    out.append(
                        SummaryRow(
                            fam,
                            split,
                            ctl,
                            metric,
                            "rate (Wilson CI)",
                            sr.rate,
                            sr.ci_low,
                            sr.ci_high,
                            sr.n,
                            f"{sr.successes} of {sr.n}",
                        )
                    )
                elif metric == "time_to_success_s":
                    ok = np.array([r["success"] for r in rs], dtype=bool)
                    dur = np.array([r["duration_s"] for r in rs], dtype=float)
                    est = estimate(vals[ok], statistic="median", seed=_seed(fam, split, ctl, metric))
                    km = km_median(vals, ok, dur)
                    km_text = "not reached (under half succeed)" if math.isnan(km) else f"{km:.2f} s"
                    out.append(
                        SummaryRow(
                            fam,
                            split,
                            ctl,
                            metric,
                            "median of successes",
                            est.estimate,
                            est.ci_low,
                            est.ci_high,
                            est.n,
                            f"success in {int(ok.sum())} of {ok.size}; Kaplan-Meier median {km_text}",
                        )
                    )
                else:
                    est = estimate(vals, statistic="mean", seed=_seed(fam, split, ctl, metric))
                    missing = int(np.count_nonzero(~np.isfinite(vals)))
                    detail = f"undefined in {missing} of {vals.size} runs" if missing else ""
                    out.append(
                        SummaryRow(
                            fam,
                            split,
                            ctl,
                            metric,
                            "mean",
                            est.estimate,
                            est.ci_low,
                            est.ci_high,
                            est.n,
                            detail,
                        )
                    )
    return out


def _compared(metric: str) -> bool:
    return metric in LOWER_IS_BETTER and metric != "time_to_success_s"


def paired_table(
    rows: Sequence[Mapping[str, Any]], controllers: Sequence[str] | None = None
) -> list[PairedRow]:
    """Every later controller against every earlier one, per (family, split, metric), Holm across all."""
    raw: list[PairedRow] = []
    for (fam, split), by_ctl in _groups(rows).items():
        names = [c for c in (controllers or list(by_ctl)) if c in by_ctl]
        for j, a in enumerate(names):
            for b in names[:j]:
                ra = {r["seed"]: r for r in by_ctl[a]}
                rb = {r["seed"]: r for r in by_ctl[b]}
                seeds = sorted(set(ra) & set(rb))
                for metric in TASK_METRICS:
                    if not _compared(metric):
                        continue
                    x = np.array([float(ra[s][metric]) for s in seeds])
                    y = np.array([float(rb[s][metric]) for s in seeds])
                    res = paired(x, y, seed=_seed(fam, split, a, b, metric))
                    if res.n == 0:
                        continue
                    raw.append(
                        PairedRow(
                            fam,
                            split,
                            a,
                            b,
                            metric,
                            res.median_diff,
                            res.ci_low,
                            res.ci_high,
                            res.p_value,
                            math.nan,
                            res.effect_size,
                            res.n,
                        )
                    )
    adjusted = holm([r.p_value for r in raw])
    return [PairedRow(**{**asdict(r), "p_holm": p}) for r, p in zip(raw, adjusted, strict=True)]


@dataclass(frozen=True)
class ExperimentReport:
    """Paths of what :func:`write_experiment_report` wrote."""

    summary_csv: Path
    paired_csv: Path
    markdown: Path
    html: Path
    plots: tuple[Path, ...]
    summary: list[SummaryRow]
    paired: list[PairedRow]


def _f(v: float, digits: int = 2) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{digits}f}"


def _interval(v: float, lo: float, hi: float, digits: int) -> str:
    return f"{_f(v, digits)} [{_f(lo, digits)}, {_f(hi, digits)}]"


def _digits(metric: str) -> int:
    return (
        3
        if metric in ("rms_distance_m", "approach_min_distance_m", "fraction_in_zone")
        else 1
        if "jerk" in metric
        else 2
    )


def _colour(i: int) -> str:
    return ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown"][i % 6]


def _plot_success(
    summary: Sequence[SummaryRow], families: Sequence[str], controllers: Sequence[str], path: Path
) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 0.35 * len(families) * len(controllers) + 1.5))
    ax = fig.add_subplot(1, 1, 1)
    by = {(s.family, s.controller): s for s in summary if s.metric == "success"}
    step = 0.8 / max(1, len(controllers))
    for ci, ctl in enumerate(controllers):
        ys, xs, lo, hi = [], [], [], []
        for fi, fam in enumerate(families):
            s = by.get((fam, ctl))
            if s is None:
                continue
            ys.append(fi + ci * step)
            xs.append(s.estimate)
            lo.append(s.estimate - s.ci_low)
            hi.append(s.ci_high - s.estimate)
        ax.errorbar(xs, ys, xerr=[lo, hi], fmt="o", color=_colour(ci), label=ctl, capsize=3)
    ax.set_yticks([i + 0.4 - step / 2 for i in range(len(families))], families)
    ax.invert_yaxis()
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("success rate (inside the target zone for the dwell time), Wilson 95 % CI")
    ax.legend(loc="lower right")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=90)
    return path


def _plot_distributions(
    rows: Sequence[Mapping[str, Any]], families: Sequence[str], controllers: Sequence[str], path: Path
) -> Path:
    from matplotlib.figure import Figure

    metrics = ["fraction_in_zone", "rms_bearing_deg", "rms_distance_m", "rate_tv_per_s"]
    fig = Figure(figsize=(14, 0.32 * len(families) * len(controllers) + 1.8))
    step = 0.8 / max(1, len(controllers))
    fam_index = {f: i for i, f in enumerate(families)}
    rng = np.random.default_rng(0)  # jitter only
    for mi, metric in enumerate(metrics):
        ax = fig.add_subplot(1, len(metrics), mi + 1)
        for ci, ctl in enumerate(controllers):
            sel = [r for r in rows if r["controller"] == ctl and r["family"] in fam_index]
            v = np.array([r[metric] for r in sel], dtype=float)
            y = np.array([fam_index[r["family"]] + ci * step for r in sel], dtype=float)
            ok = np.isfinite(v)
            jitter = rng.uniform(-0.3, 0.3, ok.sum()) * step
            ax.scatter(v[ok], y[ok] + jitter, s=6, color=_colour(ci), alpha=0.5, label=ctl, linewidths=0)
            med = [
                (np.median(v[ok & (y == fi + ci * step)]), fi + ci * step)
                for fi in range(len(families))
                if np.any(ok & (y == fi + ci * step))
            ]
            if med:
                mx, my = zip(*med, strict=True)
                ax.scatter(mx, my, s=40, marker="|", color="k", linewidths=1.5)
        ticks = [i + 0.4 - step / 2 for i in range(len(families))]
        ax.set_yticks(ticks, families if mi == 0 else [""] * len(families))
        ax.invert_yaxis()
        unit = _UNITS.get(metric, "")
        ax.set_xlabel(f"{metric}" + (f" ({unit})" if unit else ""))
        ax.grid(axis="x", alpha=0.3)
        if mi == 0:
            ax.legend(loc="best", fontsize=8, markerscale=3)
    fig.suptitle("per-run values (dots) and medians (bars)")
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _plot_paired(pairs: Sequence[PairedRow], families: Sequence[str], path: Path) -> Path:
    from matplotlib.figure import Figure

    metrics = ["fraction_in_zone", "rms_bearing_deg", "rms_distance_m", "rate_tv_per_s"]
    combos = list(dict.fromkeys((p.controller_a, p.controller_b) for p in pairs))
    fig = Figure(figsize=(14, 0.32 * len(families) * max(1, len(combos)) + 1.8))
    step = 0.8 / max(1, len(combos))
    for mi, metric in enumerate(metrics):
        ax = fig.add_subplot(1, len(metrics), mi + 1)
        for k, (a, b) in enumerate(combos):
            ys, xs, lo, hi = [], [], [], []
            for fi, fam in enumerate(families):
                for p in pairs:
                    if (p.family, p.controller_a, p.controller_b, p.metric) == (fam, a, b, metric):
                        ys.append(fi + k * step)
                        xs.append(p.median_diff)
                        lo.append(max(0.0, p.median_diff - p.ci_low) if math.isfinite(p.ci_low) else 0.0)
                        hi.append(max(0.0, p.ci_high - p.median_diff) if math.isfinite(p.ci_high) else 0.0)
            ax.errorbar(xs, ys, xerr=[lo, hi], fmt="o", color=_colour(k + 1), capsize=3, label=f"{a} - {b}")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_yticks(
            [i + 0.4 - step / 2 for i in range(len(families))], families if mi == 0 else [""] * len(families)
        )
        ax.invert_yaxis()
        better = "lower" if LOWER_IS_BETTER[metric] else "higher"
        ax.set_xlabel(f"{metric}: median paired difference ({better} is better for a)")
        ax.grid(axis="x", alpha=0.3)
        if mi == 0 and combos:
            ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=90)
    return path


def _claims(pairs: Sequence[PairedRow], families: Sequence[str]) -> list[str]:
    """One sentence per (pair, headline metric): the measured difference and its verdict by Holm p."""
    lines = []
    combos = list(dict.fromkeys((p.controller_a, p.controller_b) for p in pairs))
    for a, b in combos:
        for metric in ("success", "fraction_in_zone", "rms_bearing_deg", "rms_distance_m", "rate_tv_per_s"):
            sel = [
                p
                for p in pairs
                if (p.controller_a, p.controller_b, p.metric) == (a, b, metric) and p.family in families
            ]
            if not sel:
                continue
            good = "lower" if LOWER_IS_BETTER[metric] else "higher"
            better = [
                p
                for p in sel
                if p.p_holm < 0.05 and ((p.median_diff < 0) == LOWER_IS_BETTER[metric]) and p.median_diff != 0
            ]
            worse = [
                p
                for p in sel
                if p.p_holm < 0.05 and ((p.median_diff > 0) == LOWER_IS_BETTER[metric]) and p.median_diff != 0
            ]
            lines.append(
                f"- **{metric}** ({good} is better), {a} - {b}: significantly better for {a} in "
                f"{len(better)} of {len(sel)} families, significantly worse in {len(worse)} "
                "(Holm-adjusted p < 0.05); no significant difference in "
                f"{len(sel) - len(better) - len(worse)}."
            )
    return lines


def _has_link(row: Mapping[str, Any]) -> bool:
    v = row.get("watchdog_stops", math.nan)
    return isinstance(v, int | float) and math.isfinite(v)


def link_section(
    rows: Sequence[Mapping[str, Any]], families: Sequence[str], controllers: Sequence[str]
) -> list[str]:
    """Markdown lines of the "Link and watchdog" section; none without firmware-loop rows."""
    if not any(_has_link(r) for r in rows):
        return []
    md = [
        "## Link and watchdog (firmware loops)",
        "",
        "Per family and loop over its runs: runs with a watchdog stop / runs, the stops counted "
        "(the chip's link watchdog stops both motors when no valid frame has come for 500 ms), the "
        "mean time stopped per run, and per run the mean host bytes the wire dropped, corrupted "
        "and lost to a link cut, and the chip's own counters of discarded bytes and abandoned "
        "frames. The wire faults come from the family's or scenario's `faults` and the command "
        "line's `--wire-drop`/`--wire-corrupt`/`--link-cut` (see the set-up). A loop without "
        "firmware (the Python loop) has no wire and no watchdog: its cells say so and its "
        "`runs.csv` columns are empty.",
        "",
    ]
    head = ["family", "loop", "runs stopped", "stops", "stopped s/run", *LINK_METRICS[2:]]
    out = []
    for fam in families:
        for c in controllers:
            runs = [r for r in rows if r["family"] == fam and r["controller"] == c]
            if not runs:
                continue
            link = [r for r in runs if _has_link(r)]
            if not link:
                out.append([fam, c, "no wire (no firmware)", "-", "-", *("-" for _ in LINK_METRICS[2:])])
                continue
            stops = [float(r["watchdog_stops"]) for r in link]
            out.append(
                [
                    fam,
                    c,
                    f"{sum(x > 0 for x in stops)} / {len(link)}",
                    f"{sum(stops):.0f}",
                    _f(float(np.mean([float(r["watchdog_stopped_s"]) for r in link]))),
                    *(_f(float(np.mean([float(r[m]) for r in link])), 1) for m in LINK_METRICS[2:]),
                ]
            )
    return [*md, markdown_table(head, out), ""]


def build_report(
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | Path,
    *,
    meta: Mapping[str, Any] | None = None,
    title: str = "fuzzytrack experiment",
    controllers: Sequence[str] | None = None,
) -> ExperimentReport:
    """Write ``summary.csv``, ``paired.csv``, the plots, ``report.md`` and ``report.html`` for ``rows``."""
    from fuzzytrack.analysis.html import write_html

    if not rows:
        raise ValueError("no runs to report on")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ctl_names = list(controllers) if controllers else list(dict.fromkeys(r["controller"] for r in rows))
    families = list(dict.fromkeys(r["family"] for r in rows))
    summary = summary_table(rows)
    pairs = paired_table(rows, ctl_names)
    s_csv = write_csv_atomic(out / "summary.csv", SUMMARY_COLUMNS, (asdict(s) for s in summary))
    p_csv = write_csv_atomic(out / "paired.csv", PAIRED_COLUMNS, (asdict(p) for p in pairs))
    plots = (
        _plot_success(summary, families, ctl_names, out / "success.png"),
        _plot_distributions(rows, families, ctl_names, out / "distributions.png"),
        _plot_paired(pairs, families, out / "paired.png"),
    )
    md: list[str] = [f"# {title}", ""]
    m = dict(meta or {})
    if m:
        md += ["## Set-up", ""]
        for k, v in m.items():
            md.append(f"- **{k}**: {v}")
        md.append("")
    md += [
        "Every run is one (family, split, seed); all controllers run on the same seeds, so the "
        "comparisons are paired. Metrics are defined by the task in world terms "
        "(`fuzzytrack/analysis/metrics.py`): success = inside the target zone (bearing and distance "
        "around the paper's stop distance) continuously for the dwell time; runs that never succeed "
        "are censored, never averaged in.",
        "",
        "## Claims as measured differences",
        "",
        *_claims(pairs, families),
        "",
        "## Success",
        "",
        "![success rates](success.png)",
        "",
    ]
    by = {(s.family, s.controller, s.metric): s for s in summary}
    head = ["family", *ctl_names]
    srows = []
    for fam in families:
        cells = [fam]
        for c in ctl_names:
            s = by.get((fam, c, "success"))
            t = by.get((fam, c, "time_to_success_s"))
            if s is None or t is None:
                cells.append("-")
                continue
            cells.append(
                f"{s.detail} ({_f(100 * s.ci_low, 0)}-{_f(100 * s.ci_high, 0)} %); median time "
                f"{_f(t.estimate)} s; {t.detail.split('; ')[1]}"
            )
        srows.append(cells)
    md += [markdown_table(head, srows), "", "## Metrics (mean [95 % bootstrap CI]; rates [Wilson CI])", ""]
    metric_cols = [h for h in HEADLINE if h != "success"]
    for fam in families:
        md += [f"### {fam}", ""]
        trows = []
        for c in ctl_names:
            cells = [c]
            for metric in metric_cols:
                s = by.get((fam, c, metric))
                d = _digits(metric)
                cells.append(
                    "-" if s is None else f"{_f(s.estimate, d)} [{_f(s.ci_low, d)}, {_f(s.ci_high, d)}]"
                )
            trows.append(cells)
        md += [markdown_table(["controller", *metric_cols], trows), ""]
    md += link_section(rows, families, ctl_names)
    md += [
        "## Distributions",
        "",
        "![per-run distributions](distributions.png)",
        "",
        "## Paired differences (a - b on the same seeds)",
        "",
        "Median paired difference with its bootstrap 95 % CI, Wilcoxon signed-rank p-value, "
        "Holm-adjusted across this whole table, and Cliff's delta (P(a > b) - P(a < b)).",
        "",
        "![paired differences](paired.png)",
        "",
    ]
    prows = [
        [
            p.family,
            f"{p.controller_a} - {p.controller_b}",
            p.metric,
            _interval(p.median_diff, p.ci_low, p.ci_high, _digits(p.metric)),
            format_p_value(p.p_value),
            format_p_value(p.p_holm),
            _f(p.effect_size),
            str(p.n),
        ]
        for p in pairs
        if p.metric in HEADLINE
    ]
    md += [
        markdown_table(
            ["family", "pair", "metric", "median diff [CI]", "p", "p Holm", "Cliff's delta", "n"], prows
        ),
        "",
    ]
    md += [
        "All metrics of every run: `runs.csv`; every estimate: `summary.csv`; "
        "every comparison: `paired.csv`.",
        "",
    ]
    text = "\n".join(md)
    md_path = out / "report.md"
    write_text_atomic(md_path, text)
    html_path = write_html(text, out / "report.html", title=title)
    return ExperimentReport(s_csv, p_csv, md_path, html_path, plots, summary, pairs)


def write_experiment_report(out_dir: str | Path, *, title: str = "fuzzytrack experiment") -> ExperimentReport:
    """Rebuild every report file of ``out_dir`` from its ``runs.csv`` (and ``experiment.json``)."""
    out = Path(out_dir)
    runs = out / "runs.csv"
    if not runs.is_file():
        raise ValueError(f"{runs}: no runs table (run `fuzzytrack experiment run ... --out {out}` first)")
    rows = read_rows(runs)
    meta: dict[str, Any] = {}
    meta_path = out / "experiment.json"
    controllers = None
    if meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{meta_path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
        controllers = meta.get("controllers")
    return build_report(rows, out, meta=meta, title=title, controllers=controllers)
