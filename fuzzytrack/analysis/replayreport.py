"""Write open-loop replays (:class:`fuzzytrack.analysis.replay.LogReplay`) as a report.

Files: ``report.md``, ``report.html`` (images inlined), ``replay.csv`` (one row per log,
pair and figure, with the CI), ``replay.png`` (per log: the replayed turn rates over time
and the distribution of per-frame rate differences).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fuzzy.atomic import atomic_output, write_text_atomic
from fuzzytrack.analysis.html import markdown_table, write_html
from fuzzytrack.analysis.replay import CANNOT_SHOW, DIRECTIONS, LogReplay

__all__ = [
    "ReplayReportFiles",
    "format_replay_table",
    "plot_replays",
    "replay_markdown",
    "replay_sections",
    "write_replay_report",
]


@dataclass(frozen=True, slots=True)
class ReplayReportFiles:
    """Paths of everything :func:`write_replay_report` wrote."""

    markdown: Path
    html: Path
    csv: Path
    plots: tuple[Path, ...]


def _pair_rows(rp: LogReplay) -> list[list[str]]:
    rows = []
    for p in rp.pairs:
        q = p.rate_diff_quantiles
        rows.append(
            [
                f"{p.a} vs {p.b}",
                p.mean_rate_diff.format(".3f"),
                f"{q['median']:.3f} / {q['p90']:.3f} / {q['p99']:.3f} / {q['max']:.3f}",
                p.turn_agreement.format(".3f"),
            ]
        )
    return rows


def format_replay_table(replays: Sequence[LogReplay]) -> str:
    """Plain text: per log and pair, the mean rate difference and the turn agreement with CIs."""
    lines = []
    for rp in replays:
        for p in rp.pairs:
            lines.append(
                f"{rp.log}: {p.a} vs {p.b}: mean |rate difference| {p.mean_rate_diff.format('.3f')}, "
                f"turn direction agreement {p.turn_agreement.format('.3f')} (dead zone {rp.dead_zone:g})"
            )
        for c in rp.controllers:
            lines.append(
                f"{rp.log}: {c.name}: rate total variation per second {c.rate_tv_per_s.format('.2f')}"
            )
    return "\n".join(lines)


def replay_markdown(
    replays: Sequence[LogReplay], *, title: str, plots: Sequence[Path] = (), csv_name: str = ""
) -> str:
    """The report's Markdown."""
    md = [f"# {title}", "", *replay_sections(replays, level=2)]
    if plots:
        md += ["## Plots", "", *(f"![{p.stem}]({p.name})" for p in plots), ""]
    if csv_name:
        md += [f"Figures with CIs: [{csv_name}]({csv_name})", ""]
    return "\n".join(md)


def replay_sections(replays: Sequence[LogReplay], *, level: int = 2) -> list[str]:
    """Markdown lines of the replays: what a replay cannot show, then one section per log."""
    h = "#" * level
    md = ["**What a replay cannot show.** " + CANNOT_SHOW, ""]
    md += [
        "Figures in brackets are 95 % circular-block-bootstrap CIs over frames (blocks of about a second).",
        "",
    ]
    for rp in replays:
        md += [
            f"{h} Open-loop replay of `{rp.log}`",
            "",
            f"{rp.n_frames} frames, logged by `{rp.logged_controller}` (its own logged rates: rate total "
            f"variation {rp.logged_rate_tv_per_s.format('.2f')} per second).",
            "",
            "Wheel-rate vectors compared frame by frame (|difference| in fractions of the maximum step "
            f"rate; turn direction from (left_rate - right_rate)/2 with a dead zone of ±{rp.dead_zone:g}):",
            "",
            markdown_table(
                [
                    "pair",
                    "mean rate-vector difference",
                    "median / p90 / p99 / max",
                    "turn direction agreement",
                ],
                _pair_rows(rp),
            ),
            "",
        ]
        for p in rp.pairs:
            md += [
                f"Turn directions, {p.a} (rows) against {p.b} (columns):",
                "",
                markdown_table(
                    [f"{p.a} \\ {p.b}", *DIRECTIONS],
                    [[d, *(str(v) for v in p.directions[i])] for i, d in enumerate(DIRECTIONS)],
                ),
                "",
            ]
        md += [
            "Smoothness of the replayed rates (rate total variation per second): "
            + "; ".join(f"{c.name}: {c.rate_tv_per_s.format('.2f')}" for c in rp.controllers),
            "",
        ]
    return md


def plot_replays(replays: Sequence[LogReplay], path: Path) -> Path:
    """Per log: replayed turn rates over time and the histogram of per-frame rate differences."""
    from matplotlib.figure import Figure

    n = len(replays)
    fig = Figure(figsize=(12, 3.2 * n))
    axes = fig.subplots(n, 2, squeeze=False)
    for row, rp in enumerate(replays):
        a0, a1 = axes[row]
        for c in rp.controllers:
            a0.plot(rp.series.t_s, (c.left_rate - c.right_rate) / 2, lw=1, label=c.name)
        a0.axhspan(-rp.dead_zone, rp.dead_zone, color="0.9", zorder=0)
        a0.set_ylabel("turn rate (L-R)/2")
        a0.set_xlabel("time (s)")
        a0.set_title(f"{Path(rp.log).name}: replayed turn rates (grey: dead zone)", fontsize=9)
        a0.legend(fontsize=8)
        bins = np.linspace(0, 2 * np.sqrt(2), 41)
        for p in rp.pairs:
            a1.hist(p.rate_diff, bins=bins, histtype="step", label=f"{p.a} vs {p.b}")
        a1.set_xlabel("per-frame |rate difference| (fraction of max step rate)")
        a1.set_ylabel("frames")
        a1.set_title("distribution of per-frame differences", fontsize=9)
        a1.legend(fontsize=8)
        for a in (a0, a1):
            a.grid(alpha=0.3)
    fig.subplots_adjust(hspace=0.6, wspace=0.25)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _write_csv(replays: Sequence[LogReplay], path: Path) -> Path:
    with atomic_output(path, keep_suffix=False) as tmp, tmp.open("x", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["log", "subject", "figure", "estimate", "ci_low", "ci_high"])
        for rp in replays:
            for p in rp.pairs:
                for name, iv in (("mean_rate_diff", p.mean_rate_diff), ("turn_agreement", p.turn_agreement)):
                    w.writerow([rp.log, f"{p.a} vs {p.b}", name, iv.estimate, iv.ci_low, iv.ci_high])
            for c in rp.controllers:
                iv = c.rate_tv_per_s
                w.writerow([rp.log, c.name, "rate_tv_per_s", iv.estimate, iv.ci_low, iv.ci_high])
    return path


def write_replay_report(
    replays: Sequence[LogReplay], out_dir: str | Path, *, title: str = "fuzzytrack compare --replay"
) -> ReplayReportFiles:
    """Write the replay report into ``out_dir`` (created if missing) and return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plots = (plot_replays(replays, out / "replay.png"),)
    csv_path = _write_csv(replays, out / "replay.csv")
    md = replay_markdown(replays, title=title, plots=plots, csv_name=csv_path.name)
    md_path = out / "report.md"
    write_text_atomic(md_path, md)
    html_path = write_html(md, out / "report.html", title=title)
    return ReplayReportFiles(markdown=md_path, html=html_path, csv=csv_path, plots=plots)
