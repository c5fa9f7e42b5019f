"""Real closed-loop runs compared from their logs alone: image-domain metrics with block-bootstrap CIs.

A run log of ``fuzzytrack track`` on the robot has no ground truth: no robot or ball
position, no distance, no collision.  What it has is what the controller saw (the
detections) and what it commanded (the rates, and the chip's reply).  The metrics here
are defined on those alone (thresholds from :class:`fuzzytrack.sim.metrics.MetricSettings`,
the paper's bands):

* ``in_band_fraction`` — share of all frames with the ball seen, ``|x_offset_px| <= 70``
  and ``130 <= box_size_px <= 230`` (centred, at stop distance);
* ``recentre_s`` — mean time from each acquisition (the first detection, and each
  detection after the ball was lost for at least ``min_lost_s``) to the first centred
  frame (``|x_offset_px| <= 70``); an acquisition lost again, or cut by the end of the
  log, before it is centred is *censored* and left out (their number is reported);
* ``rms_x_px`` — RMS ``x_offset_px`` over frames with the ball seen;
* ``rms_box_error_px`` — RMS of ``box_size_px - 136`` over frames with the ball seen;
* ``lost_s`` — time without a detection (each frame counts the time to the next);
* ``rate_tv_per_s`` — summed ``|change|`` of both wheel rates per second;
* ``rms_jerk`` — RMS second time derivative of the wheel rates (fractions of the maximum
  step rate per s², both wheels), the jerk of the wheel motion;
* ``link_error_fraction`` — messages corrupt, lost or unsent per message attempted,
  from the per-frame link counters (absent without a link).

Rates are the commanded ones, or the chip-reported ones (``link.chip_*_rate_q``) for an
``on-chip`` run, where the chip decides.  Times are the source's frame timestamps when
every frame has one (a video played faster than real time), else the host clock
``t_s``.

Each metric is a ratio of per-frame sums, so its 95 % CI comes from one circular block
bootstrap of frames (:mod:`fuzzytrack.analysis.bootstrap`, blocks of about a second).
Runs that share a script (the same source file, e.g. one video, or a ball path the user
repeats and says so) are also compared segment by segment: the same ``segment_s``
windows of each run, the per-segment difference of every metric, and its mean with a
bootstrap CI over segments.

The log's gaps (link lost, frames dropped, long stalls, a truncated last line, no
``stop`` event, a failed source) are listed with their times.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from fuzzytrack.analysis.bootstrap import Interval, block_length, ratio_interval
from fuzzytrack.robot.protocol import dequantise_rate
from fuzzytrack.runlog import RunLog, TruncatedRunLogWarning, read_runlog
from fuzzytrack.sim.metrics import MetricSettings

__all__ = [
    "METRICS",
    "Gap",
    "LogSettings",
    "MetricSpec",
    "PairedSegments",
    "RealComparison",
    "RealRun",
    "RunFacts",
    "Series",
    "analyse_log",
    "compare_real_logs",
    "log_gaps",
    "log_series",
    "metric_series",
    "read_real_log",
]


@dataclass(frozen=True, slots=True)
class LogSettings:
    """Thresholds and bootstrap settings of the real-log metrics.

    Parameters
    ----------
    bands : MetricSettings
        Centre band, stop band and box target (the simulator's metric definitions).
    min_lost_s : float
        A loss at least this long makes the next detection a re-acquisition; shorter
        dropouts are detector flicker.
    block_s : float
        Bootstrap block duration (about one second: the loop's memory).
    segment_s : float
        Segment length for runs that share a script.
    stall_factor : float
        A frame period longer than this many median periods (and 0.25 s) is a stall gap.
    reps, seed : int
        Bootstrap replicates and seed.
    """

    bands: MetricSettings = field(default_factory=MetricSettings)
    min_lost_s: float = 0.5
    block_s: float = 1.0
    segment_s: float = 5.0
    stall_factor: float = 3.0
    reps: int = 2000
    seed: int = 0


@dataclass(frozen=True, slots=True)
class MetricSpec:
    """One metric: its key, its name in words with unit, the number format."""

    key: str
    words: str
    spec: str


#: The metrics in report order.
METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("in_band_fraction", "frames centred and at stop distance (share)", ".3f"),
    MetricSpec("recentre_s", "time to re-centre after an acquisition (s)", ".2f"),
    MetricSpec("rms_x_px", "RMS x-offset, ball seen (px)", ".1f"),
    MetricSpec("rms_box_error_px", "RMS box-size error, ball seen (px)", ".1f"),
    MetricSpec("lost_s", "time with the ball lost (s)", ".2f"),
    MetricSpec("rate_tv_per_s", "rate total variation per second", ".2f"),
    MetricSpec("rms_jerk", "RMS wheel jerk (rate/s^2)", ".1f"),
    MetricSpec("link_error_fraction", "link errors per message", ".4f"),
)


@dataclass(frozen=True, slots=True)
class Gap:
    """One hole or defect of a log.

    Parameters
    ----------
    kind : str
        ``link lost``, ``frames dropped``, ``stall``, ``truncated end``, ``no stop event``,
        ``source failed``.
    t_s : float
        Start, host clock ``t_s`` of the log (seconds since the run started).
    end_s : float or None
        End (None: an instant, or open until the end of the log).
    frame_index : int or None
        The frame at the start, when known.
    detail : str
    """

    kind: str
    t_s: float
    end_s: float | None
    frame_index: int | None
    detail: str

    def describe(self) -> str:
        """One line: kind, time span, detail."""
        span = f"t={self.t_s:.2f} s" if self.end_s is None else f"t={self.t_s:.2f}..{self.end_s:.2f} s"
        frame = "" if self.frame_index is None else f" (frame {self.frame_index})"
        return f"{self.kind} at {span}{frame}" + (f": {self.detail}" if self.detail else "")


@dataclass(frozen=True, slots=True)
class RunFacts:
    """What a log says about its run: who drove, with what, over which link."""

    log: str
    controller: str
    rule_file: str | None
    rule_sha256: str | None
    firmware: str
    link: str
    mode: str
    source: str
    detector: str
    frames: int
    duration_s: float
    time_base: str
    rate_source: str
    start_time: str


@dataclass(frozen=True)
class Series:
    """Per-frame signals of one run, shape ``(n,)`` each; NaN where not seen."""

    t_s: npt.NDArray[np.float64]
    found: npt.NDArray[np.bool_]
    x_offset_px: npt.NDArray[np.float64]
    box_size_px: npt.NDArray[np.float64]
    left_rate: npt.NDArray[np.float64]
    right_rate: npt.NDArray[np.float64]
    attempted: npt.NDArray[np.float64] | None
    errors: npt.NDArray[np.float64] | None


@dataclass(frozen=True)
class RealRun:
    """One real run: facts, gaps, metrics with CIs, and the signals for plots."""

    facts: RunFacts
    gaps: list[Gap]
    metrics: dict[str, Interval]
    acquisitions: int
    censored: int
    series: Series = field(repr=False)


@dataclass(frozen=True, slots=True)
class PairedSegments:
    """``other - base`` on shared-script segments: mean per-segment difference with its CI."""

    base: str
    other: str
    metric: str
    difference: Interval
    segments: int


@dataclass(frozen=True)
class RealComparison:
    """Real runs side by side, and their segment-paired differences when they share a script."""

    runs: list[RealRun]
    paired: list[PairedSegments]
    shared_script: bool
    settings: LogSettings
    notes: list[str] = field(default_factory=list)


def read_real_log(path: str | Path) -> RunLog:
    """Read a run log; a truncated last line is kept as a gap instead of a warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TruncatedRunLogWarning)
        return read_runlog(path)


def _opt(values: Any) -> npt.NDArray[np.float64]:
    return np.array([math.nan if v is None else float(v) for v in values], dtype=float)


def _time_base(log: RunLog) -> tuple[npt.NDArray[np.float64], str]:
    recs = log.records
    stamps = [r.frame_timestamp_s for r in recs]
    if recs and all(s is not None for s in stamps):
        t = np.array(stamps, dtype=float)
        if np.all(np.diff(t) >= 0):
            return t - t[0], "source frame timestamps"
    t = np.array([r.t_s for r in recs], dtype=float)
    return t - (t[0] if t.size else 0.0), "host clock t_s"


def log_series(log: RunLog) -> tuple[Series, str, str]:
    """The per-frame signals of a log, the name of its time base and of its rate source."""
    recs = log.records
    t, base = _time_base(log)
    found = np.array([r.found for r in recs], dtype=bool)
    x = np.where(found, _opt(r.x_offset_px for r in recs), np.nan)
    box = np.where(found, _opt(r.box_size_px for r in recs), np.nan)
    left = np.array([r.left_rate for r in recs], dtype=float)
    right = np.array([r.right_rate for r in recs], dtype=float)
    links = [r.link for r in recs]
    source = "commanded"
    chip = [
        (lk.chip_left_rate_q, lk.chip_right_rate_q)
        if lk is not None and lk.chip_left_rate_q is not None and lk.chip_right_rate_q is not None
        else None
        for lk in links
    ]
    if log.header.mode == "on-chip" and chip and all(c is not None for c in chip):
        # On-chip runs: the chip decides, so its reported rates are what the wheels got.
        left = np.array([dequantise_rate(c[0]) for c in chip if c is not None], dtype=float)
        right = np.array([dequantise_rate(c[1]) for c in chip if c is not None], dtype=float)
        source = "chip-reported"
    attempted = errors = None
    if links and all(lk is not None for lk in links):
        sent = np.array([lk.sent + lk.unsent for lk in links if lk is not None], dtype=float)
        bad = np.array([lk.corrupt + lk.lost + lk.unsent for lk in links if lk is not None], dtype=float)
        # Running totals -> per-frame increments (a counter reset on reconnection counts as 0).
        attempted = np.maximum(np.diff(sent, prepend=0.0), 0.0)
        errors = np.maximum(np.diff(bad, prepend=0.0), 0.0)
    return Series(t, found, x, box, left, right, attempted, errors), base, source


def _frame_periods(t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Time each frame stands for: to the next frame; the last one gets the median period."""
    if t.size < 2:
        return np.zeros(t.shape)
    dt = np.diff(t)
    return np.append(dt, np.median(dt))


def _episodes(s: Series, settings: LogSettings) -> list[tuple[int, float | None]]:
    """``(start frame, time to re-centre or None if censored)`` per acquisition."""
    found, t = s.found, s.t_s
    n = found.size
    band = settings.bands.centre_band_px
    centred = found & (np.abs(np.nan_to_num(s.x_offset_px, nan=np.inf)) <= band)
    # Long losses: runs of not-found frames lasting at least min_lost_s (to the next detection).
    starts: list[int] = []
    long_loss_at: list[int] = []  # first frame of each long loss
    k = 0
    first = int(np.argmax(found)) if found.any() else -1
    if first >= 0:
        starts.append(first)
    while k < n:
        if found[k]:
            k += 1
            continue
        j = k
        while j < n and not found[j]:
            j += 1
        end_t = t[j] if j < n else t[-1] + (_frame_periods(t)[-1] if n else 0.0)
        if end_t - t[k] >= settings.min_lost_s - 1e-9:
            long_loss_at.append(k)
            if j < n and k > first:
                starts.append(j)
        k = j
    out: list[tuple[int, float | None]] = []
    for st in sorted(set(starts)):
        stop = min([q for q in long_loss_at if q > st], default=n)
        hit = np.nonzero(centred[st:stop])[0]
        out.append((st, float(t[st + hit[0]] - t[st]) if hit.size else None))
    return out


def metric_series(
    s: Series, settings: LogSettings
) -> tuple[dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None, bool]], int, int]:
    """Per-frame ``(numerator, denominator or None, sqrt)`` of each metric, acquisitions, censored.

    Each metric is ``sqrt?(sum(numerator) / sum(denominator))`` over any set of frames
    (the whole run, a segment, a bootstrap resample); without a denominator it is the sum.
    """
    b = settings.bands
    n = s.t_s.size
    found = s.found
    one = np.ones(n)
    x = np.nan_to_num(s.x_offset_px)
    box = np.nan_to_num(s.box_size_px)
    in_band = found & (np.abs(x) <= b.centre_band_px) & (box >= b.stop_min_px) & (box <= b.stop_max_px)
    out: dict[str, tuple[npt.NDArray[np.float64], npt.NDArray[np.float64] | None, bool]] = {}
    out["in_band_fraction"] = (in_band.astype(float), one, False)
    eps = _episodes(s, settings)
    rc_num, rc_den = np.zeros(n), np.zeros(n)
    for st, took in eps:
        if took is not None:
            rc_num[st], rc_den[st] = took, 1.0
    out["recentre_s"] = (rc_num, rc_den, False)
    seen = found.astype(float)
    out["rms_x_px"] = (seen * x**2, seen, True)
    out["rms_box_error_px"] = (seen * (box - b.target_box_px) ** 2, seen, True)
    out["lost_s"] = ((~found).astype(float) * _frame_periods(s.t_s), None, False)
    tv_num, tv_den = np.zeros(n), np.zeros(n)
    if n >= 2:
        dt = np.diff(s.t_s)
        tv_num[1:] = np.abs(np.diff(s.left_rate)) + np.abs(np.diff(s.right_rate))
        tv_den[1:] = dt
    out["rate_tv_per_s"] = (tv_num, tv_den, False)
    j_num, j_den = np.zeros(n), np.zeros(n)
    if n >= 3:
        dt = np.diff(s.t_s)
        ok = dt > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            # Acceleration per interval, then its change over the mean of two intervals:
            # the second derivative of the rate on a possibly uneven time grid.
            acc_l = np.where(ok, np.diff(s.left_rate) / np.where(ok, dt, 1.0), 0.0)
            acc_r = np.where(ok, np.diff(s.right_rate) / np.where(ok, dt, 1.0), 0.0)
            mid = (dt[1:] + dt[:-1]) / 2
            good = ok[1:] & ok[:-1] & (mid > 0)
            jl = np.where(good, np.diff(acc_l) / np.where(good, mid, 1.0), 0.0)
            jr = np.where(good, np.diff(acc_r) / np.where(good, mid, 1.0), 0.0)
        j_num[2:] = (jl**2 + jr**2) / 2
        j_den[2:] = good.astype(float)
    out["rms_jerk"] = (j_num, j_den, True)
    if s.attempted is not None and s.errors is not None:
        out["link_error_fraction"] = (s.errors, s.attempted, False)
    censored = sum(1 for _, took in eps if took is None)
    return out, len(eps), censored


def _estimate(
    num: npt.NDArray[np.float64],
    den: npt.NDArray[np.float64] | None,
    root: bool,
    *,
    block: int,
    settings: LogSettings,
) -> Interval:
    return ratio_interval(
        num, den, block=block, transform=np.sqrt if root else None, reps=settings.reps, seed=settings.seed
    )


def _point(num: npt.NDArray[np.float64], den: npt.NDArray[np.float64] | None, root: bool) -> float:
    top = float(num.sum())
    if den is None:
        return top
    bottom = float(den.sum())
    if bottom == 0:
        return math.nan
    return math.sqrt(top / bottom) if root else top / bottom


def log_gaps(log: RunLog, *, settings: LogSettings | None = None) -> list[Gap]:
    """The gaps of a log, in time order (host clock ``t_s``).

    Link lost (``link_lost`` to ``link_restored`` events, or runs of frames logged
    disconnected when there are no such events), frames dropped (``frame_index`` jumps),
    stalls (a frame period over ``stall_factor`` median periods and 0.25 s), a failed
    source, a truncated last line, and no ``stop`` event.
    """
    cfg = settings if settings is not None else LogSettings()
    recs = log.records
    gaps: list[Gap] = []
    lost_at: tuple[float, int | None, str] | None = None
    saw_link_events = False
    for ev in log.events:
        if ev.event == "link_lost":
            saw_link_events = True
            if lost_at is None:
                lost_at = (ev.t_s, ev.frame_index, ev.detail)
        elif ev.event == "link_restored" and lost_at is not None:
            gaps.append(Gap("link lost", lost_at[0], ev.t_s, lost_at[1], lost_at[2]))
            lost_at = None
        elif ev.event == "source_failed":
            gaps.append(Gap("source failed", ev.t_s, None, ev.frame_index, ev.detail))
    if lost_at is not None:
        gaps.append(
            Gap("link lost", lost_at[0], None, lost_at[1], f"{lost_at[2]}; not restored before the end")
        )
    if not saw_link_events:
        k = 0
        while k < len(recs):
            lk = recs[k].link
            if lk is not None and not lk.connected:
                j = k
                while j + 1 < len(recs) and recs[j + 1].link is not None and not recs[j + 1].link.connected:  # type: ignore[union-attr]
                    j += 1
                gaps.append(
                    Gap(
                        "link lost",
                        recs[k].t_s,
                        recs[j].t_s,
                        recs[k].frame_index,
                        f"{j - k + 1} frame(s) disconnected",
                    )
                )
                k = j + 1
            else:
                k += 1
    if len(recs) >= 2:
        t = np.array([r.t_s for r in recs], dtype=float)
        dt = np.diff(t)
        med = float(np.median(dt))
        for k in range(1, len(recs)):
            a, b = recs[k - 1], recs[k]
            jump = b.frame_index - a.frame_index
            if jump > 1:
                gaps.append(
                    Gap(
                        "frames dropped",
                        a.t_s,
                        b.t_s,
                        a.frame_index,
                        f"{jump - 1} frame(s) skipped (index {a.frame_index} -> {b.frame_index})",
                    )
                )
            elif dt[k - 1] > max(cfg.stall_factor * med, 0.25):
                gaps.append(Gap("stall", a.t_s, b.t_s, a.frame_index, f"{dt[k - 1]:.2f} s between frames"))
    last_t = recs[-1].t_s if recs else 0.0
    last_i = recs[-1].frame_index if recs else None
    if log.truncated:
        gaps.append(Gap("truncated end", last_t, None, last_i, "last line cut off; the log ends mid-record"))
    if not any(ev.event == "stop" for ev in log.events):
        gaps.append(Gap("no stop event", last_t, None, last_i, "the run did not end through the stop path"))
    return sorted(gaps, key=lambda g: g.t_s)


def _facts(log: RunLog, s: Series, base: str, rate_source: str) -> RunFacts:
    h = log.header
    # ``track`` logs the robot's identify reply (firmware, protocol version, tables hash) as "robot".
    fw = h.extra.get("firmware") or h.extra.get("robot")
    firmware = (
        str(fw) if fw else ("virtual robot (host model)" if h.extra.get("virtual_robot") else "not recorded")
    )
    link = h.port if h.port else "none"
    return RunFacts(
        log=str(log.path) if log.path is not None else "",
        controller=h.controller,
        rule_file=h.rule_file,
        rule_sha256=h.rule_sha256,
        firmware=firmware,
        link=link,
        mode=h.mode,
        source=h.source,
        detector=h.detector,
        frames=len(log.records),
        # The time the frames cover: the last frame stands for one more period.
        duration_s=float(s.t_s[-1] - s.t_s[0] + _frame_periods(s.t_s)[-1]) if s.t_s.size else 0.0,
        time_base=base,
        rate_source=rate_source,
        start_time=h.start_time,
    )


def analyse_log(log: RunLog, *, settings: LogSettings | None = None) -> RealRun:
    """Facts, gaps and the metrics (with CIs) of one real run log.

    Raises
    ------
    ValueError
        The log is of a simulated run (it has ground truth), or has fewer than 2 frames;
        the message names the file.
    """
    cfg = settings if settings is not None else LogSettings()
    where = log.path if log.path is not None else "run log"
    if len(log.records) < 2:
        raise ValueError(f"{where}: run log has {len(log.records)} frame(s); need at least 2 to compare")
    if log.header.scenario is not None and all(r.truth is not None for r in log.records):
        raise ValueError(f"{where}: a simulated run (it has ground truth); real-log metrics need a real run")
    s, base, rate_source = log_series(log)
    block = block_length(s.t_s, seconds=cfg.block_s)
    parts, acq, censored = metric_series(s, cfg)
    metrics = {k: _estimate(*v, block=block, settings=cfg) for k, v in parts.items()}
    return RealRun(
        facts=_facts(log, s, base, rate_source),
        gaps=log_gaps(log, settings=cfg),
        metrics=metrics,
        acquisitions=acq,
        censored=censored,
        series=s,
    )


def _segment_values(run: RealRun, cfg: LogSettings, n_seg: int) -> dict[str, npt.NDArray[np.float64]]:
    parts, _, _ = metric_series(run.series, cfg)
    # 1e-9: a frame logged at 5.0 s belongs to the second 5 s segment despite float rounding.
    seg = np.floor(run.series.t_s / cfg.segment_s + 1e-9).astype(int)
    out: dict[str, npt.NDArray[np.float64]] = {}
    for key, (num, den, root) in parts.items():
        vals = np.full(n_seg, math.nan)
        for i in range(n_seg):
            m = seg == i
            if m.any():
                vals[i] = _point(num[m], None if den is None else den[m], root)
        out[key] = vals
    return out


def _shares_script(runs: Sequence[RealRun]) -> bool:
    sources = {r.facts.source for r in runs}
    # A camera index is a live scene, never the same twice; one file is one script.
    return len(sources) == 1 and not next(iter(sources)).isdigit()


def compare_real_logs(
    paths: Sequence[str | Path | RunLog],
    *,
    settings: LogSettings | None = None,
    shared_script: bool | None = None,
) -> RealComparison:
    """Analyse real run logs and, when they share a script, pair them by segment.

    Parameters
    ----------
    paths : sequence of path or RunLog
        Two or more real run logs (one is allowed: no pairing).
    settings : LogSettings, optional
    shared_script : bool, optional
        Whether the runs follow the same script (the same ball path, the same video).
        None: yes when every log names the same source file.

    Returns
    -------
    RealComparison
        ``paired`` holds, for each run after the first, ``run - first`` per metric over
        the ``segment_s`` windows covered by both runs (the last, partial window dropped).
    """
    cfg = settings if settings is not None else LogSettings()
    runs = [analyse_log(p if isinstance(p, RunLog) else read_real_log(p), settings=cfg) for p in paths]
    shared = _shares_script(runs) if shared_script is None else shared_script
    paired: list[PairedSegments] = []
    notes: list[str] = []
    first = runs[0].series
    if len(runs) >= 2 and all(
        r.series.found.shape == first.found.shape
        and np.array_equal(r.series.found, first.found)
        and np.allclose(np.nan_to_num(r.series.x_offset_px), np.nan_to_num(first.x_offset_px))
        for r in runs[1:]
    ):
        notes.append(
            "every run saw the same detections frame for frame: the source is a recording, which the "
            "robot's motion cannot change, so the image metrics (centring, box size, losses) are equal by "
            "construction; only the rate and link figures tell the controllers apart"
        )
    if shared and len(runs) >= 2:
        # Whole segments covered by every run: a partial last window would compare unlike spans.
        n_seg = int(min(r.facts.duration_s for r in runs) / cfg.segment_s + 1e-9)
        if n_seg < 2:
            notes.append(
                f"runs share a script but are shorter than two {cfg.segment_s:g} s segments: "
                "no segment pairing"
            )
        else:
            base = runs[0]
            base_vals = _segment_values(base, cfg, n_seg)
            for other in runs[1:]:
                vals = _segment_values(other, cfg, n_seg)
                for spec in METRICS:
                    if spec.key not in vals or spec.key not in base_vals:
                        continue
                    d = vals[spec.key] - base_vals[spec.key]
                    d = d[np.isfinite(d)]
                    ci = ratio_interval(d, np.ones_like(d), block=1, reps=cfg.reps, seed=cfg.seed)
                    paired.append(PairedSegments(base.facts.log, other.facts.log, spec.key, ci, int(d.size)))
    return RealComparison(runs=runs, paired=paired, shared_script=shared, settings=cfg, notes=notes)
