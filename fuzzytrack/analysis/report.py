"""Write a comparison as ``report.md``, ``report.html``, ``metrics.csv`` and PNG plots.

Plots (matplotlib, Agg): ``paths.png`` top views of robot and ball per scenario;
``signals.png`` x-offset and box size over time; ``rates.png`` wheel rates over time;
``metrics.png`` the metrics side by side; ``describing.png`` the describing-function
analysis when present; ``replay.png`` replayed turn rates and rate differences of real logs.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fuzzy.atomic import atomic_output, write_text_atomic
from fuzzytrack.analysis.compare import Comparison, Trace
from fuzzytrack.analysis.html import markdown_table, write_html
from fuzzytrack.analysis.replayreport import plot_replays, replay_sections
from fuzzytrack.sim.metrics import METRIC_NAMES, MetricSettings

__all__ = [
    "MISSING_TEXT",
    "TABLE_COLUMNS",
    "ReportFiles",
    "format_table",
    "setup_markdown",
    "summary_json",
    "write_report",
]

#: (metric field, column heading, format, name in words with unit) of the metrics table:
#: the heading is the short one of the printed table, the words label the report and plots.
TABLE_COLUMNS: tuple[tuple[str, str, str, str], ...] = (
    ("time_to_acquire_s", "acquire s", "{:.2f}", "time to acquire (s)"),
    ("rms_x_offset_px", "RMS x px", "{:.1f}", "RMS x-offset after acquisition (px)"),
    ("rms_box_error_px", "RMS box err px", "{:.1f}", "RMS box-size error after acquisition (px)"),
    ("rms_x_in_view_px", "RMS x in view", "{:.1f}", "RMS x-offset, ball in view (px)"),
    ("switches_per_s", "switches/s", "{:.2f}", "command switches per second"),
    ("turn_reversals_per_s", "reversals/s", "{:.2f}", "turn reversals per second"),
    ("rate_tv_per_s", "rate TV/s", "{:.2f}", "rate total variation per second"),
    ("min_distance_m", "min dist m", "{:.3f}", "minimum distance to the ball (m)"),
    ("collision", "collision", "{}", "collision"),
    ("lost_s", "lost s", "{:.2f}", "time without a detection (s)"),
)

#: How a missing (NaN) metric reads: a time to acquire that never came is "never".
MISSING_TEXT: dict[str, str] = {"time_to_acquire_s": "never"}


@dataclass(frozen=True, slots=True)
class ReportFiles:
    """Paths of everything :func:`write_report` wrote."""

    markdown: Path
    html: Path
    csv: Path
    plots: tuple[Path, ...]

    @property
    def all(self) -> tuple[Path, ...]:
        """Every file, report first."""
        return (self.markdown, self.html, self.csv, *self.plots)


def _json_value(v: Any) -> Any:
    """Strict JSON: a missing (NaN) metric is null."""
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, np.generic):
        return _json_value(v.item())
    return v


def summary_json(cmp: Comparison, files: ReportFiles | None = None) -> dict[str, Any]:
    """The comparison as plain data for ``--json``: per-run metrics, claim checks, replays, files.

    Missing metrics are ``null`` (never NaN, which strict JSON does not have).
    """
    out: dict[str, Any] = {
        "runs": [
            {
                "scenario": s.scenario,
                "controller": s.controller,
                "simulated": s.simulated,
                "metrics": {k: _json_value(v) for k, v in s.metrics.as_dict().items()},
            }
            for s in cmp.runs
        ],
        "claims": [
            {
                "scenario": c.scenario,
                "fuzzy": c.fuzzy,
                "fewer_switches": c.fewer_switches,
                "lower_rms_x": c.lower_rms_x,
                "not_slower": c.not_slower,
                "no_collision": c.no_collision,
                "holds": c.holds,
                "detail": c.detail,
            }
            for c in cmp.claims
        ],
        "claim_holds": sum(c.holds for c in cmp.claims),
        "replays": [
            {
                "log": str(rp.log),
                "frames": rp.n_frames,
                "dead_zone": rp.dead_zone,
                "pairs": [
                    {
                        "a": p.a,
                        "b": p.b,
                        "mean_rate_diff": _json_value(float(p.mean_rate_diff.estimate)),
                        "turn_agreement": _json_value(float(p.turn_agreement.estimate)),
                    }
                    for p in rp.pairs
                ],
            }
            for rp in cmp.replays
        ],
        "notes": list(cmp.notes),
    }
    if files is not None:
        out["report"] = str(files.markdown)
        out["wrote"] = [str(p) for p in files.all]
    return out


def _fmt(value: Any, spec: str, key: str = "") -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float) and math.isnan(value):
        return MISSING_TEXT.get(key, "n/a")
    return spec.format(value)


def _rows(cmp: Comparison) -> list[list[str]]:
    verdict = {(c.scenario, c.fuzzy): c for c in cmp.claims}
    rows = []
    for s in cmp.runs:
        m = s.metrics.as_dict()
        claim = verdict.get((s.scenario, s.controller))
        mark = "" if claim is None else ("holds" if claim.holds else "FAILS")
        rows.append([s.scenario, s.controller, *(_fmt(m[k], f, k) for k, _, f, _ in TABLE_COLUMNS), mark])
    return rows


def _headers(*, words: bool = False) -> list[str]:
    return ["scenario", "controller", *(w if words else h for _, h, _, w in TABLE_COLUMNS), "claim"]


def format_table(cmp: Comparison) -> str:
    """The metrics table as aligned plain text (one row per run)."""
    rows = [_headers(), *_rows(cmp)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for i, r in enumerate(rows):
        lines.append(
            "  ".join(
                c.ljust(w) if j < 2 else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
        if i == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _by_scenario(traces: Sequence[Trace]) -> dict[str, list[Trace]]:
    out: dict[str, list[Trace]] = {}
    for t in traces:
        out.setdefault(t.scenario, []).append(t)
    return out


#: The bands the plots shade and the set-up text names: those of the metric definitions.
_BANDS = MetricSettings()

_COLOURS = {"crisp": "tab:red", "fuzzy": "tab:blue", "fuzzy-fixed": "tab:green"}

#: Line style per controller: fuzzy-fixed follows fuzzy within a table step, so it is drawn
#: dashed and thinner on top of fuzzy's wide solid line, and both stay visible.
_LINE_STYLES: dict[str, dict[str, Any]] = {
    "crisp": {"ls": "-", "lw": 1.0, "zorder": 2},
    "fuzzy": {"ls": "-", "lw": 2.4, "alpha": 0.55, "zorder": 3},
    "fuzzy-fixed": {"ls": (0, (4, 2)), "lw": 1.1, "zorder": 4},
}

#: Font sizes (points) of the report figures, saved at 80 dpi.
_LABEL_PT = 10
_TICK_PT = 9
_LEGEND_PT = 9

#: Axis label of a wheel rate: fuzzytrack's rates are fractions of the drive's maximum step rate.
_RATE_UNIT = "fraction of max step rate"


def _colour(name: str) -> str:
    return _COLOURS.get(name, "tab:purple")


def _style(name: str) -> dict[str, Any]:
    """Colour, dash pattern, width and stacking order of one controller's line."""
    return {"color": _colour(name), **_LINE_STYLES.get(name, {"ls": "-.", "lw": 1.0, "zorder": 2})}


def _layout(
    fig: Any,
    *,
    left: float = 0.8,
    right: float = 0.2,
    top: float = 0.6,
    bottom: float = 0.6,
    hspace: float = 0.45,
    wspace: float = 0.3,
) -> None:
    """Fixed margins in inches (``tight_layout`` costs about a second per figure)."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(
        left=left / w, right=1 - right / w, top=1 - top / h, bottom=bottom / h, hspace=hspace, wspace=wspace
    )


def _plot_paths(groups: dict[str, list[Trace]], path: Path) -> Path:
    from matplotlib.figure import Figure

    n = len(groups)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(4 * cols, 4 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, (name, traces) in zip(axes.flat, groups.items(), strict=False):
        ball_drawn = False
        for tr in traces:
            if not tr.simulated:
                continue
            if not ball_drawn:
                ax.plot(tr.ball_x_m, tr.ball_y_m, color="0.5", lw=2, ls=":", label="ball")
                ax.plot(tr.ball_x_m[0], tr.ball_y_m[0], "o", color="0.5")
                ball_drawn = True
            ax.plot(tr.x_m, tr.y_m, label=tr.controller, **_style(tr.controller))
            ax.plot(tr.x_m[-1], tr.y_m[-1], "s", color=_colour(tr.controller), ms=4)
        ax.set_title(name, fontsize=_LABEL_PT)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)", fontsize=_LABEL_PT)
        ax.set_ylabel("y (m)", fontsize=_LABEL_PT)
        ax.tick_params(labelsize=_TICK_PT)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=_LEGEND_PT)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle("Top view: robot paths (squares: end) and the ball (dotted)")
    _layout(fig, wspace=0.35)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _plot_signals(groups: dict[str, list[Trace]], path: Path, *, rates: bool) -> Path:
    from matplotlib.figure import Figure

    n = len(groups)
    fig = Figure(figsize=(12, 2.6 * n))
    axes = fig.subplots(n, 2, squeeze=False)
    for row, (name, traces) in enumerate(groups.items()):
        a0, a1 = axes[row]
        for tr in traces:
            st = _style(tr.controller)
            if rates:
                a0.plot(tr.t_s, tr.left_rate, label=tr.controller, **st)
                a1.plot(tr.t_s, tr.right_rate, label=tr.controller, **st)
            else:
                xo = np.where(tr.found, tr.x_offset_px, np.nan)
                bs = np.where(tr.found, tr.box_size_px, np.nan)
                a0.plot(tr.t_s, xo, label=tr.controller, **st)
                a1.plot(tr.t_s, bs, label=tr.controller, **st)
        if rates:
            a0.set_ylabel(f"{name}\nleft_rate\n({_RATE_UNIT})", fontsize=_LABEL_PT)
            a1.set_ylabel(f"right_rate\n({_RATE_UNIT})", fontsize=_LABEL_PT)
            a0.set_ylim(-1.05, 1.05)
            a1.set_ylim(-1.05, 1.05)
        else:
            a0.axhspan(-_BANDS.centre_band_px, _BANDS.centre_band_px, color="0.9", zorder=0)
            a1.axhspan(_BANDS.stop_min_px, _BANDS.stop_max_px, color="0.9", zorder=0)
            a1.axhline(_BANDS.target_box_px, color="k", lw=0.6, ls="--")
            a0.set_ylabel(f"{name}\nx_offset_px (px)", fontsize=_LABEL_PT)
            a1.set_ylabel("box_size_px (px)", fontsize=_LABEL_PT)
        for a in (a0, a1):
            a.grid(alpha=0.3)
            a.tick_params(labelsize=_TICK_PT)
            a.legend(fontsize=_LEGEND_PT, loc="upper right")
    axes[-1][0].set_xlabel("time (s)", fontsize=_LABEL_PT)
    axes[-1][1].set_xlabel("time (s)", fontsize=_LABEL_PT)
    fig.suptitle(
        "Wheel rates over time"
        if rates
        else f"What the controller saw: x-offset (band ±{_BANDS.centre_band_px:g}) and box size "
        f"(stop {_BANDS.stop_min_px:g}..{_BANDS.stop_max_px:g})"
    )
    _layout(fig, left=1.2, hspace=0.35, wspace=0.25)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _plot_metrics(cmp: Comparison, path: Path) -> Path:
    from matplotlib.figure import Figure

    shown = [(k, w) for k, _, _, w in TABLE_COLUMNS if k != "collision"]
    scenarios = list(dict.fromkeys(s.scenario for s in cmp.runs))
    controllers = list(dict.fromkeys(s.controller for s in cmp.runs))
    by = {(s.scenario, s.controller): s.metrics.as_dict() for s in cmp.runs}
    fig = Figure(figsize=(max(8, 1.3 * len(scenarios)), 2.2 * len(shown)))
    axes = fig.subplots(len(shown), 1, sharex=True)
    x = np.arange(len(scenarios))
    w = 0.8 / max(1, len(controllers))
    for ax, (key, head) in zip(np.atleast_1d(axes), shown, strict=True):
        for i, c in enumerate(controllers):
            vals = [float(by.get((s, c), {}).get(key, math.nan)) for s in scenarios]
            ax.bar(x + (i - (len(controllers) - 1) / 2) * w, vals, w, color=_colour(c), label=c)
        # The metric's name in words as the panel's title: a y label that long would not fit.
        ax.set_title(head, fontsize=_LABEL_PT, loc="left")
        ax.tick_params(labelsize=_TICK_PT)
        ax.grid(axis="y", alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=_LEGEND_PT, ncol=len(controllers), loc="upper right")
    np.atleast_1d(axes)[-1].set_xticks(x, scenarios, rotation=20, fontsize=_TICK_PT)
    fig.suptitle("Metrics side by side (missing bar: undefined, e.g. never acquired)")
    _layout(fig, bottom=1.0, hspace=0.45)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=80)
    return path


def _write_csv(cmp: Comparison, path: Path) -> Path:
    with atomic_output(path, keep_suffix=False) as tmp, tmp.open("x", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scenario", "controller", "vision", "source", *METRIC_NAMES])
        for s in cmp.runs:
            m = s.metrics.as_dict()
            w.writerow([s.scenario, s.controller, s.vision, s.source, *(m[k] for k in METRIC_NAMES)])
    return path


def write_report(
    cmp: Comparison, out_dir: str | Path, *, title: str = "fuzzytrack: crisp versus fuzzy", preamble: str = ""
) -> ReportFiles:
    """Write the report files into ``out_dir`` (created if missing) and return their paths.

    Parameters
    ----------
    cmp : Comparison
        Runs, claim checks, replays, traces, notes and the optional analysis
        (an object with ``markdown()`` and ``plot(path)``, e.g.
        :class:`fuzzytrack.analysis.describing.LimitCycleAnalysis`).
    out_dir : path
        Output folder.
    title, preamble : str
        Heading and an introductory Markdown paragraph (setup, definitions).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups = _by_scenario(cmp.traces)
    plots: list[Path] = []
    if any(t.simulated for t in cmp.traces):
        plots.append(
            _plot_paths({k: v for k, v in groups.items() if any(t.simulated for t in v)}, out / "paths.png")
        )
    if groups:
        plots.append(_plot_signals(groups, out / "signals.png", rates=False))
        plots.append(_plot_signals(groups, out / "rates.png", rates=True))
    if cmp.runs:
        plots.append(_plot_metrics(cmp, out / "metrics.png"))
    if cmp.replays:
        plots.append(plot_replays(cmp.replays, out / "replay.png"))
    if cmp.analysis is not None:
        plots.append(cmp.analysis.plot(out / "describing.png"))
    csv_path = _write_csv(cmp, out / "metrics.csv")

    md: list[str] = [f"# {title}", ""]
    if preamble:
        md += [preamble, ""]
    if cmp.runs:
        md += ["## Metrics", "", markdown_table(_headers(words=True), _rows(cmp)), ""]
    if cmp.claims:
        held = sum(c.holds for c in cmp.claims)
        md += [
            "## The claim",
            "",
            "*Fuzzy has fewer command switches and lower RMS x-offset than crisp on every scenario, "
            "without slower acquisition (more than one frame later) or any collision.* "
            "(Unless both controllers acquire, RMS x-offset is taken over all frames "
            "with the ball in view: a missing value never counts as a win.)",
            "",
            f"It holds on {held} of {len(cmp.claims)} (scenario, fuzzy controller) pairs.",
            "",
        ]
        rows = [
            [
                c.scenario,
                c.fuzzy,
                *(
                    "yes" if v else "NO"
                    for v in (c.fewer_switches, c.lower_rms_x, c.not_slower, c.no_collision)
                ),
                "holds" if c.holds else "FAILS",
                c.detail,
            ]
            for c in cmp.claims
        ]
        md += [
            markdown_table(
                [
                    "scenario",
                    "fuzzy",
                    "fewer switches",
                    "lower RMS x",
                    "not slower",
                    "no collision",
                    "verdict",
                    "fuzzy vs crisp",
                ],
                rows,
            ),
            "",
        ]
    if cmp.analysis is not None:
        md += [cmp.analysis.markdown(), ""]
    if cmp.replays:
        md += replay_sections(cmp.replays, level=2)
    if cmp.notes:
        md += ["## Notes", "", *(f"- {n}" for n in cmp.notes), ""]
    md += ["## Plots", ""]
    md += [f"![{p.stem}]({p.name})" for p in plots]
    md += ["", f"Per-run metrics: [metrics.csv]({csv_path.name})", ""]
    md_path = out / "report.md"
    write_text_atomic(md_path, "\n".join(md))
    html_path = write_html("\n".join(md), out / "report.html", title=title)
    return ReportFiles(markdown=md_path, html=html_path, csv=csv_path, plots=tuple(plots))


def setup_markdown(config: Any, scenarios: Sequence[Any], controllers: Sequence[str]) -> str:
    """The report's set-up paragraph: robot, camera, scenarios, controllers, metric definitions."""
    d, c = config.drive, config.camera
    lines = [
        f"Closed-loop simulation at {1 / config.dt_s:.0f} Hz (python-control discrete-time interconnection).",
        "",
        f"- Robot: wheel radius {d.wheel_radius_m * 100:.1f} cm, wheel base {d.wheel_base_m * 100:.0f} cm, "
        f"{d.steps_per_rev} steps/rev, max {d.max_step_rate_sps:.0f} steps/s ({d.max_speed_mps:.2f} m/s), "
        f"acceleration limit {d.accel_sps2:.0f} steps/s^2, footprint radius {d.body_radius_m * 100:.0f} cm.",
        f"- Camera: {c.width_px}x{c.height_px} pinhole, {c.hfov_deg:g} deg horizontal FOV "
        f"(f = {c.focal_px:.1f} px), "
        f"{c.height_m * 100:.0f} cm high, {c.forward_m * 100:.0f} cm ahead of the axle, "
        f"tilted {c.tilt_deg:g} deg down; "
        f"ball {c.ball_diameter_m * 100:.1f} cm; noise {c.noise_x_px:g} px (centre), "
        f"{c.noise_box_px:g} px (box); "
        f"dropouts {c.dropout_prob:.0%}; latency {c.latency_frames} frame(s).",
        "- Controllers: " + ", ".join(controllers) + ".",
        "- Scenarios: "
        + "; ".join(
            f"**{s.name}**" + (" (vision in the loop)" if s.vision else "") + f": {s.description.rstrip('.')}"
            for s in scenarios
        ),
        f"- Metrics: acquisition = first frame with |x_offset| <= {_BANDS.centre_band_px:g} px and box "
        f"{_BANDS.stop_min_px:g}..{_BANDS.stop_max_px:g} px "
        "(noise-free image); "
        f"RMS x-offset and RMS box error (vs {_BANDS.target_box_px:g} px) from acquisition on, and RMS "
        "x-offset over all "
        "frames with the ball in view (used by the claim unless both controllers acquire); "
        "a *switch* is a change of motion class "
        f"(sign of turn rate, sign of drive rate, dead band {_BANDS.rate_deadband:g}) between frames, "
        "the same definition for crisp and fuzzy; "
        "a *reversal* is a flip of the turning direction (L to R, through F or not); "
        "rate total variation = summed |change| of both wheel rates per second; "
        "collision = ball centre closer than "
        f"{(d.body_radius_m + c.ball_diameter_m / 2) * 100:.1f} cm to the axle centre; "
        "lost = time without a detection.",
    ]
    return "\n".join(lines)
