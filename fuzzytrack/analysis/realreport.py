"""Write a comparison of real runs (:class:`fuzzytrack.analysis.realruns.RealComparison`) as a report.

Files: ``report.md``, ``report.html`` (:mod:`fuzzytrack.analysis.html`, images inlined),
``metrics.csv`` (one row per run and metric, with the CI), ``signals.png`` (what each
controller saw, and its wheel rates, over time) and ``metrics.png`` (each metric with its
CI per run).  Only what a real log can know is reported: no distances, no collision.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fuzzy.atomic import atomic_output, write_text_atomic
from fuzzytrack.analysis.html import markdown_table, write_html
from fuzzytrack.analysis.realruns import METRICS, RealComparison, RealRun

__all__ = ["RealReportFiles", "format_real_table", "real_markdown", "write_real_report"]


@dataclass(frozen=True, slots=True)
class RealReportFiles:
    """Paths of everything :func:`write_real_report` wrote."""

    markdown: Path
    html: Path
    csv: Path
    plots: tuple[Path, ...]


def _label(run: RealRun, i: int) -> str:
    return f"{i + 1}: {run.facts.controller}"


def _rules(run: RealRun) -> str:
    f = run.facts
    if f.rule_file is None:
        return "none logged" if f.controller == "crisp" else "packaged default (no rule file logged)"
    sha = f.rule_sha256 or "sha256 not recorded"
    return f"`{f.rule_file}` (sha256 `{sha}`)"


def format_real_table(cmp: RealComparison) -> str:
    """Plain-text metrics table: one line per metric, one column per run, ``value [CI]``."""
    heads = ["metric", *(_label(r, i) for i, r in enumerate(cmp.runs))]
    rows = [heads]
    for spec in METRICS:
        if not any(spec.key in r.metrics for r in cmp.runs):
            continue
        rows.append(
            [
                spec.words,
                *(
                    r.metrics[spec.key].format(spec.spec) if spec.key in r.metrics else "absent"
                    for r in cmp.runs
                ),
            ]
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(heads))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def real_markdown(
    cmp: RealComparison, *, title: str, plots: tuple[Path, ...] = (), csv_name: str = ""
) -> str:
    """The report's Markdown."""
    cfg = cmp.settings
    b = cfg.bands
    md = [f"# {title}", ""]
    md += [
        "Closed-loop runs compared from their logs alone: there is no ground truth in a real log, so "
        "every figure is defined on what the controller saw and commanded. Each figure is the value over "
        "the run with its 95 % circular-block-bootstrap CI in brackets "
        f"(blocks of about {cfg.block_s:g} s of frames, {cfg.reps} replicates).",
        "",
        "## Runs",
        "",
    ]
    rows = []
    for i, r in enumerate(cmp.runs):
        f = r.facts
        rows.append(
            [
                _label(r, i),
                f"`{f.log}`",
                f.controller,
                _rules(r),
                f.firmware,
                f"{f.link} ({f.mode})",
                f"`{f.source}`, {f.detector}",
                f"{f.frames} frames, {f.duration_s:.2f} s ({f.time_base})",
                f.rate_source,
            ]
        )
    md += [
        markdown_table(
            [
                "run",
                "log",
                "controller",
                "rules",
                "firmware",
                "link (mode)",
                "source, detector",
                "length",
                "rates",
            ],
            rows,
        ),
        "",
        "## Metrics",
        "",
    ]
    heads = ["metric", *(_label(r, i) for i, r in enumerate(cmp.runs))]
    mrows = []
    for spec in METRICS:
        if not any(spec.key in r.metrics for r in cmp.runs):
            continue
        mrows.append(
            [
                spec.words,
                *(
                    r.metrics[spec.key].format(spec.spec) if spec.key in r.metrics else "absent"
                    for r in cmp.runs
                ),
            ]
        )
    md += [markdown_table(heads, mrows), ""]
    md += [
        "Acquisitions (censored: lost again or cut by the end before centring, left out of the re-centre "
        "time): "
        + "; ".join(
            f"{_label(r, i)}: {r.acquisitions} ({r.censored} censored)" for i, r in enumerate(cmp.runs)
        ),
        "",
    ]
    if cmp.paired:
        md += [
            "## Paired by segment",
            "",
            f"The runs share a script (the same source), so each is cut into the same {cfg.segment_s:g} s "
            "segments and compared segment by segment: the mean over segments of "
            "(run - run 1) with a bootstrap CI over segments.",
            "",
        ]
        label = {r.facts.log: _label(r, i) for i, r in enumerate(cmp.runs)}
        words = {s.key: s for s in METRICS}
        prow = [
            [
                words[p.metric].words,
                f"{label[p.other]} - {label[p.base]}",
                p.difference.format(words[p.metric].spec),
                str(p.segments),
            ]
            for p in cmp.paired
        ]
        md += [markdown_table(["metric", "difference", "mean [95 % CI]", "segments"], prow), ""]
    elif len(cmp.runs) >= 2:
        md += [
            "## Paired by segment",
            "",
            "Not paired: "
            + (
                "runs shorter than two segments"
                if cmp.shared_script
                else "the runs do not share a script (different sources); compare the CIs above"
            ),
            "",
        ]
    if cmp.notes:
        md += ["## Notes", "", *(f"- {n}" for n in cmp.notes), ""]
    md += ["## Gaps in the logs", ""]
    for i, r in enumerate(cmp.runs):
        gaps = [g.describe() for g in r.gaps] or ["none"]
        md += [f"- {_label(r, i)} (`{r.facts.log}`): " + "; ".join(gaps)]
    md += [
        "",
        "## Definitions",
        "",
        f"- centred and at stop distance: ball seen, |x_offset_px| <= {b.centre_band_px:g} and "
        f"{b.stop_min_px:g} <= box_size_px <= {b.stop_max_px:g}, as a share of all frames;",
        f"- acquisition: the first detection, and each one after the ball was lost for at least "
        f"{cfg.min_lost_s:g} s; time to re-centre: to the first frame with "
        f"|x_offset_px| <= {b.centre_band_px:g};",
        f"- RMS x-offset and RMS box-size error (against {b.target_box_px:g} px) over the frames "
        "with the ball seen;",
        "- time lost: the frames without a detection, each counting the time to the next frame;",
        "- rate total variation: summed |change| of both wheel rates (fractions of the maximum step rate) "
        "per second; wheel jerk: RMS second time derivative of the wheel rates;",
        "- link errors: corrupt, lost and unsent messages per message attempted (per-frame link counters).",
        "",
        "Not in this report, because a real log cannot know them: the robot's and the ball's positions, "
        "distances, collisions.",
        "",
    ]
    if plots:
        md += ["## Plots", "", *(f"![{p.stem}]({p.name})" for p in plots), ""]
    if csv_name:
        md += [f"Per-run metrics with CIs: [{csv_name}]({csv_name})", ""]
    return "\n".join(md)


def _plot_signals(cmp: RealComparison, path: Path) -> Path:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 7))
    axes = fig.subplots(3, 1, sharex=True)
    b = cmp.settings.bands
    for i, r in enumerate(cmp.runs):
        s = r.series
        lab = _label(r, i)
        axes[0].plot(s.t_s, s.x_offset_px, lw=1, label=lab)
        axes[1].plot(s.t_s, s.box_size_px, lw=1, label=lab)
        axes[2].plot(s.t_s, (s.left_rate - s.right_rate) / 2, lw=1, label=lab)
    axes[0].axhspan(-b.centre_band_px, b.centre_band_px, color="0.9", zorder=0)
    axes[1].axhspan(b.stop_min_px, b.stop_max_px, color="0.9", zorder=0)
    axes[0].set_ylabel("x_offset_px (px)")
    axes[1].set_ylabel("box_size_px (px)")
    axes[2].set_ylabel("turn rate (L-R)/2\n(fraction of max)")
    axes[2].set_xlabel("time (s)")
    for a in axes:
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="upper right")
    fig.suptitle("What each controller saw (grey: centre and stop bands) and its turn command")
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _plot_metrics(cmp: RealComparison, path: Path) -> Path:
    from matplotlib.figure import Figure

    shown = [s for s in METRICS if any(s.key in r.metrics for r in cmp.runs)]
    cols = 4
    rows = math.ceil(len(shown) / cols)
    fig = Figure(figsize=(14, 3 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, spec in zip(axes.flat, shown, strict=False):
        for i, r in enumerate(cmp.runs):
            iv = r.metrics.get(spec.key)
            if iv is None or math.isnan(iv.estimate):
                continue
            lo = iv.estimate - iv.ci_low if not math.isnan(iv.ci_low) else 0.0
            hi = iv.ci_high - iv.estimate if not math.isnan(iv.ci_high) else 0.0
            ax.errorbar([i], [iv.estimate], yerr=np.array([[lo], [hi]]), fmt="o", capsize=4)
        ax.set_xticks(range(len(cmp.runs)), [_label(r, i) for i, r in enumerate(cmp.runs)], fontsize=8)
        ax.set_title(spec.words, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(shown) :]:
        ax.axis("off")
    fig.suptitle("Metrics per run with 95 % block-bootstrap CIs")
    fig.subplots_adjust(hspace=0.5, wspace=0.3)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _write_csv(cmp: RealComparison, path: Path) -> Path:
    with atomic_output(path, keep_suffix=False) as tmp, tmp.open("x", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["run", "log", "controller", "metric", "estimate", "ci_low", "ci_high", "n", "block"])
        for i, r in enumerate(cmp.runs):
            for key, iv in r.metrics.items():
                w.writerow(
                    [
                        i + 1,
                        r.facts.log,
                        r.facts.controller,
                        key,
                        iv.estimate,
                        iv.ci_low,
                        iv.ci_high,
                        iv.n,
                        iv.block,
                    ]
                )
    return path


def write_real_report(
    cmp: RealComparison, out_dir: str | Path, *, title: str = "fuzzytrack compare: real runs"
) -> RealReportFiles:
    """Write the report files into ``out_dir`` (created if missing) and return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plots = (_plot_signals(cmp, out / "signals.png"), _plot_metrics(cmp, out / "metrics.png"))
    csv_path = _write_csv(cmp, out / "metrics.csv")
    md = real_markdown(cmp, title=title, plots=plots, csv_name=csv_path.name)
    md_path = out / "report.md"
    write_text_atomic(md_path, md)
    html_path = write_html(md, out / "report.html", title=title)
    return RealReportFiles(markdown=md_path, html=html_path, csv=csv_path, plots=plots)
