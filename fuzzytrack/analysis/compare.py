"""Crisp against fuzzy: closed-loop scenario runs, the claim check, and open-loop replays of real logs.

* Simulated runs (from :func:`fuzzytrack.sim.simulate`, or their run logs written by
  :func:`fuzzytrack.sim.run.save_run`) get the closed-loop metrics of :mod:`fuzzytrack.sim.metrics`.
* Real logs (from ``fuzzytrack track``: no ``truth`` per frame) get no metrics row here
  (a real log knows no distance or collision): :func:`compare_logs` replays them open
  loop (:func:`fuzzytrack.analysis.replay.replay_log`: wheel-rate vectors, turn direction
  agreement, smoothness).  Real closed-loop runs are compared by
  :func:`fuzzytrack.analysis.realruns.compare_real_logs`.
* :func:`check_claim` tests the project's claim per scenario: fuzzy has fewer command
  switches and lower RMS x-offset than crisp, without slower acquisition (more than one
  frame later) and without a collision.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller
from fuzzytrack.analysis.replay import LogReplay, replay_log
from fuzzytrack.sim.camera import Sensor
from fuzzytrack.sim.metrics import MetricSettings, RunMetrics, compute_metrics, metrics_of_run
from fuzzytrack.sim.run import SimConfig, SimRun, save_run, simulate
from fuzzytrack.sim.scenarios import Scenario

__all__ = [
    "ClaimCheck",
    "Comparison",
    "RunSummary",
    "Trace",
    "check_claim",
    "compare_logs",
    "simulate_all",
    "summarise_runs",
    "trace_from_log",
    "trace_from_run",
]


@dataclass(frozen=True)
class Trace:
    """Per-frame signals of one run for plots and metrics (arrays of shape ``(n,)``).

    Robot and ball positions are NaN for real logs (no ground truth).
    """

    scenario: str
    controller: str
    t_s: npt.NDArray[np.float64]
    x_m: npt.NDArray[np.float64]
    y_m: npt.NDArray[np.float64]
    ball_x_m: npt.NDArray[np.float64]
    ball_y_m: npt.NDArray[np.float64]
    found: npt.NDArray[np.bool_]
    x_offset_px: npt.NDArray[np.float64]
    box_size_px: npt.NDArray[np.float64]
    left_rate: npt.NDArray[np.float64]
    right_rate: npt.NDArray[np.float64]
    command: npt.NDArray[np.str_]
    simulated: bool


@dataclass(frozen=True)
class RunSummary:
    """Metrics of one (scenario, controller) run."""

    scenario: str
    controller: str
    metrics: RunMetrics
    source: str = "simulated"
    vision: bool = False
    simulated: bool = True


@dataclass(frozen=True)
class ClaimCheck:
    """The claim on one scenario: each part, and whether all hold."""

    scenario: str
    fuzzy: str
    fewer_switches: bool
    lower_rms_x: bool
    not_slower: bool
    no_collision: bool
    detail: str

    @property
    def holds(self) -> bool:
        """All four parts hold."""
        return self.fewer_switches and self.lower_rms_x and self.not_slower and self.no_collision


@dataclass(frozen=True)
class Comparison:
    """Everything a report shows."""

    runs: list[RunSummary]
    claims: list[ClaimCheck]
    replays: list[LogReplay]
    traces: list[Trace]
    notes: list[str] = field(default_factory=list)
    analysis: Any = None


def trace_from_run(run: SimRun) -> Trace:
    """The plotting trace of a simulated run (signals as the controller saw them)."""
    return Trace(
        scenario=run.scenario,
        controller=run.controller,
        t_s=run.t_s,
        x_m=run.x_m,
        y_m=run.y_m,
        ball_x_m=run.ball_x_m,
        ball_y_m=run.ball_y_m,
        found=run.found,
        x_offset_px=run.x_offset_px,
        box_size_px=run.box_size_px,
        left_rate=run.left_rate,
        right_rate=run.right_rate,
        command=run.command,
        simulated=True,
    )


def _opt(values: Iterable[float | None]) -> npt.NDArray[np.float64]:
    return np.array([math.nan if v is None else float(v) for v in values], dtype=float)


def trace_from_log(log: Any) -> tuple[Trace, RunMetrics | None]:
    """Trace of a :class:`fuzzytrack.runlog.RunLog`, and its closed-loop metrics when it is simulated.

    A log counts as simulated when its header has a ``scenario`` and every frame has
    ``truth``; the metrics then use the noise-free image kept in ``truth.extra`` (see
    :func:`fuzzytrack.sim.run.save_run`), or the detections when that is absent.
    """
    recs = log.records
    if len(recs) < 2:
        raise ValueError(f"{log.path}: run log has {len(recs)} frame(s); need at least 2 to compare")
    hdr = log.header
    simulated = hdr.scenario is not None and all(r.truth is not None for r in recs)
    name = str(hdr.scenario.get("name", "?")) if hdr.scenario else Path(str(log.path or "log")).stem
    t = np.array([r.t_s for r in recs], dtype=float)
    stamps = [r.frame_timestamp_s for r in recs]
    if not simulated and all(s is not None for s in stamps):
        # A video replayed faster than real time: the source's own clock is the one
        # the per-second metrics mean.
        t = np.array(stamps, dtype=float)
    found = np.array([r.found for r in recs], dtype=bool)
    x = np.where(found, np.nan_to_num(_opt(r.x_offset_px for r in recs)), 0.0)
    box = np.where(found, np.nan_to_num(_opt(r.box_size_px for r in recs)), 0.0)
    left = np.array([r.left_rate for r in recs], dtype=float)
    right = np.array([r.right_rate for r in recs], dtype=float)
    letters = np.array([r.command or "" for r in recs], dtype="<U1")
    nan = np.full(t.shape, math.nan)
    if simulated:
        rx = np.array([r.truth.robot_x_m for r in recs])
        ry = np.array([r.truth.robot_y_m for r in recs])
        bx = np.array([r.truth.ball_x_m for r in recs])
        by = np.array([r.truth.ball_y_m for r in recs])
    else:
        rx = ry = bx = by = nan
    trace = Trace(name, hdr.controller, t, rx, ry, bx, by, found, x, box, left, right, letters, simulated)
    if not simulated:
        return trace, None
    extra = [r.truth.extra for r in recs]
    if all("true_found" in e for e in extra):
        tf = np.array([e["true_found"] > 0.5 for e in extra])
        tx = np.array([e["true_x_offset_px"] for e in extra], dtype=float)
        tb = np.array([e["true_box_size_px"] for e in extra], dtype=float)
    else:
        tf, tx, tb = found, x, box
    settings = MetricSettings()
    drive = (hdr.scenario or {}).get("drive", {})
    camera = (hdr.scenario or {}).get("camera", {})
    if "body_radius_m" in drive and "ball_diameter_m" in camera:
        settings = MetricSettings(
            collision_distance_m=float(drive["body_radius_m"]) + float(camera["ball_diameter_m"]) / 2
        )
    metrics = compute_metrics(
        t,
        tx,
        tb,
        tf,
        left,
        right,
        command=letters if (letters != "").all() else None,
        seen_found=found,
        ball_distance_m=np.hypot(bx - rx, by - ry),
        settings=settings,
    )
    return trace, metrics


def _num(value: float, spec: str) -> str:
    """``value`` formatted, or ``n/a`` when missing (never the text ``nan``)."""
    return "n/a" if math.isnan(value) else format(value, spec)


def check_claim(
    scenario: str, crisp: RunMetrics, fuzzy: RunMetrics, *, dt_s: float, fuzzy_name: str = "fuzzy"
) -> ClaimCheck:
    """Test the claim on one scenario; a missing (NaN) value never counts as a win.

    "Lower RMS x" compares the RMS after acquisition when both controllers acquire, else
    ``rms_x_in_view_px`` (defined whenever the ball is seen): an RMS that is missing
    because one side never acquired is not "lower" for the other.  A comparison with a
    value still missing on either side does not hold.  "Not slower" allows one frame;
    a time to acquire that never came is later than any that did.
    """

    def less(a: float, b: float) -> bool:
        return not math.isnan(a) and not math.isnan(b) and a < b

    fewer = less(fuzzy.switches_per_s, crisp.switches_per_s)
    # RMS after acquisition when both sides acquire; otherwise (a ball that never stops in
    # the window, or one controller that never settles) the RMS over all frames in view.
    both_undefined = math.isnan(fuzzy.rms_x_offset_px) or math.isnan(crisp.rms_x_offset_px)
    if both_undefined:
        lower = less(fuzzy.rms_x_in_view_px, crisp.rms_x_in_view_px)
    else:
        lower = less(fuzzy.rms_x_offset_px, crisp.rms_x_offset_px)
    ta, tb = fuzzy.time_to_acquire_s, crisp.time_to_acquire_s
    not_slower = (math.isnan(ta) and math.isnan(tb)) or (
        not math.isnan(ta) and (math.isnan(tb) or ta <= tb + dt_s + 1e-9)
    )
    no_coll = not fuzzy.collision
    parts = []
    parts.append(f"switches {_num(fuzzy.switches_per_s, '.2f')} vs {_num(crisp.switches_per_s, '.2f')}/s")
    if both_undefined:
        parts.append(
            f"RMS x in view {_num(fuzzy.rms_x_in_view_px, '.1f')} vs "
            f"{_num(crisp.rms_x_in_view_px, '.1f')} px (not both acquire)"
        )
    else:
        parts.append(f"RMS x {fuzzy.rms_x_offset_px:.1f} vs {crisp.rms_x_offset_px:.1f} px")

    def acq(v: float) -> str:
        return "never" if math.isnan(v) else f"{v:.2f} s"

    parts.append(f"acquire {acq(ta)} vs {acq(tb)}")
    parts.append(f"min distance {fuzzy.min_distance_m:.3f} m" + (" (collision)" if fuzzy.collision else ""))
    return ClaimCheck(scenario, fuzzy_name, fewer, lower, not_slower, no_coll, "; ".join(parts))


def simulate_all(
    scenarios: Sequence[Scenario],
    controllers: Sequence[Controller],
    *,
    config: SimConfig | None = None,
    sensor_for: Callable[[Scenario, SimConfig], Sensor | None] | None = None,
    progress: bool = True,
    log_dir: str | Path | None = None,
) -> list[SimRun]:
    """Run every controller through every scenario (scenario-major order), with a tqdm bar on stderr.

    Parameters
    ----------
    scenarios, controllers : sequence
        What to run; each controller's ``name`` labels its runs.
    config : SimConfig, optional
        Simulator settings.
    sensor_for : callable, optional
        ``(scenario, config) -> Sensor or None``: the sensor of each run (None: the
        pinhole model); vision-in-the-loop scenarios need one that renders frames.
    progress : bool
        Show the progress bar.
    log_dir : path, optional
        Write each run's log there as ``SCENARIO--CONTROLLER.jsonl`` (:func:`fuzzytrack.sim.run.save_run`).
    """
    from tqdm import tqdm

    cfg = config if config is not None else SimConfig()
    runs: list[SimRun] = []
    jobs = [(s, c) for s in scenarios for c in controllers]
    folder = Path(log_dir) if log_dir is not None else None
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    with tqdm(total=len(jobs), desc="simulating", unit="run", disable=not progress, leave=False) as bar:
        for sc, ctl in jobs:
            bar.set_postfix_str(f"{sc.name} / {ctl.name}")
            sensor = sensor_for(sc, cfg) if sensor_for is not None else None
            run = simulate(sc, ctl, config=cfg, sensor=sensor)
            runs.append(run)
            if folder is not None:
                save_run(
                    run,
                    folder / f"{sc.name}--{ctl.name}.jsonl",
                    detector=getattr(sensor, "detector_name", None),
                )
            bar.update(1)
    return runs


def summarise_runs(
    runs: Sequence[SimRun], *, fuzzy_names: Sequence[str] = ("fuzzy", "fuzzy-fixed")
) -> Comparison:
    """Metrics of each run and the claim check of each fuzzy controller against crisp per scenario."""
    summaries = [RunSummary(r.scenario, r.controller, metrics_of_run(r), vision=r.vision) for r in runs]
    claims = _claims(summaries, runs[0].dt_s if runs else 1 / 30, fuzzy_names)
    return Comparison(runs=summaries, claims=claims, replays=[], traces=[trace_from_run(r) for r in runs])


def _claims(summaries: Sequence[RunSummary], dt_s: float, fuzzy_names: Sequence[str]) -> list[ClaimCheck]:
    by = {(s.scenario, s.controller): s.metrics for s in summaries}
    scenarios = list(dict.fromkeys(s.scenario for s in summaries))
    out = []
    for sc in scenarios:
        if (sc, "crisp") not in by:
            continue
        for fz in fuzzy_names:
            if (sc, fz) in by:
                out.append(check_claim(sc, by[(sc, "crisp")], by[(sc, fz)], dt_s=dt_s, fuzzy_name=fz))
    return out


def compare_logs(
    paths: Sequence[str | Path],
    *,
    make: Callable[[str], Controller],
    fuzzy_names: Sequence[str] = ("fuzzy", "fuzzy-fixed"),
    replay_with: Sequence[str] = ("crisp", "fuzzy"),
) -> Comparison:
    """Read run logs: simulated ones give closed-loop metrics and claim checks, real ones a replay.

    Parameters
    ----------
    paths : sequence of path
        Run logs (``.jsonl``).
    make : callable
        Controller factory by name (``fuzzytrack.robot.controllers.make_controller``), for replays.
    fuzzy_names : sequence of str
        Controller names compared against ``crisp`` in the claim check.
    replay_with : sequence of str
        Controllers a real log is replayed through.

    Notes
    -----
    A real log adds its trace (for the signal plots) and a replay, never a metrics row:
    the closed-loop metrics need the ground truth it does not have.
    """
    from fuzzytrack.runlog import read_runlog

    summaries: list[RunSummary] = []
    replays: list[LogReplay] = []
    traces: list[Trace] = []
    notes: list[str] = []
    dts: list[float] = []
    replayers: list[Controller] | None = None
    for p in paths:
        log = read_runlog(p)
        trace, metrics = trace_from_log(log)
        traces.append(trace)
        if metrics is not None:
            vision = bool((log.header.scenario or {}).get("vision", False))
            summaries.append(RunSummary(trace.scenario, trace.controller, metrics, str(p), vision))
            dts.append(float(np.median(np.diff(trace.t_s))))
            continue
        if replayers is None:
            try:
                replayers = [make(name) for name in replay_with]
            except ImportError as exc:
                raise ValueError(
                    f"{p}: replaying a real log needs the controllers {', '.join(replay_with)} ({exc})"
                ) from None
        replays.append(replay_log(log, replayers))
        notes.append(
            f"{p}: real log ({log.header.controller}, {len(trace.t_s)} frames): replayed open loop, "
            "no metrics row (no ground truth); `fuzzytrack compare` compares real runs closed loop"
        )
    dt = float(np.median(dts)) if dts else 1 / 30
    claims = _claims([s for s in summaries if s.simulated], dt, fuzzy_names)
    return Comparison(runs=summaries, claims=claims, replays=replays, traces=traces, notes=notes)
