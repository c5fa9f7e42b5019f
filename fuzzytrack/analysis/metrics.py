"""Task metrics: how well a run did the job, in world terms, the same for every controller.

The task is to face the ball and hold it at the paper's stop distance.  Nothing here
uses either controller's own thresholds (the crisp rule's 70 px window or its 130..230 px
stop band) or its command letters, and every metric is defined for every run; where a
value does not exist (a run that never succeeds) it is reported as censored, never as a
number that favours one side.  :class:`TaskSettings` holds every number.

Target zone
    The ball's bearing from the camera lens, relative to the robot's heading, within
    ``±bearing_tol_deg`` (7.5 degrees), and the axle-centre-to-ball distance within
    ``±distance_tol_m`` (0.10 m) of the stop distance.  The stop distance is where a ball
    straight ahead makes the paper's 136 px box in the camera model
    (:func:`stop_distance_m`: 0.366 m with the default camera).
``success``, ``time_to_success_s``, ``censored``
    Success is being inside the zone continuously for ``dwell_s`` (1 s): frames ``k0..k``
    all inside with ``t_k - t_k0 >= dwell_s``.  ``time_to_success_s`` is ``t_k`` of the
    first such ``k`` (when the dwell is complete); a run without success is *censored*
    at its duration: ``time_to_success_s`` is NaN, ``censored`` True, and summaries give
    "success in k of n" and a Kaplan-Meier median instead of a mean of the successes.
``fraction_in_zone``
    Share of all frames inside the zone.
``rms_bearing_deg``
    RMS over every frame of the window ``t >= window_start_s`` of the bearing error:
    ``|bearing|`` while the ball is in the camera's field of view, and the stated
    penalty ``lost_penalty_deg`` (30 degrees, half the field of view: the error of a ball
    at the frame's edge) while it is not.  No frame is skipped.
``rms_distance_m``
    RMS over the same frames of the distance's deviation from the stop distance.
``rate_tv_per_s``
    Total variation of the commanded rates, ``sum |Δleft_rate| + |Δright_rate|``, per second.
``wheel_jerk_rms_mps3``
    RMS over both wheels of the third difference of the actual rim speed over ``dt^3``
    (m/s^3): how hard the drive's acceleration changes.
``letter_switches_per_s``
    Changes of the command letter per second; only for controllers that send letters
    (NaN otherwise: an extra, never compared between a letter and a rate controller).
``approach_min_distance_m``, ``approach_contact``
    Safety while the robot drives toward the ball (closing speed, the forward speed
    times the cosine of the bearing from the axle centre, above ``closing_mps``): the
    smallest distance (NaN when it never approaches) and whether the ball touched the
    footprint (distance below ``contact_m``, body radius + ball radius).
``ball_contact``
    A touch while the robot was *not* driving toward the ball: the ball ran into it.
    Kept apart from ``approach_contact``; it is the scenario's doing, not a crash.
``lost_fraction``
    Share of frames in which the controller had no detection.

Link metrics (:class:`LinkMetrics`, firmware loops only: the wire and the chip's watchdog;
a loop without firmware has neither, so its values are empty, never 0)

``watchdog_stops``
    Stops of the motors by the chip's link watchdog (no valid frame for 500 ms),
    including one still open at the run's end.
``watchdog_stopped_s``
    Time the watchdog held the motors stopped (s), from each stop to the frame that
    re-armed it (or the run's end).
``bytes_dropped``, ``bytes_corrupted``, ``bytes_cut``
    Host bytes the simulated wire dropped or corrupted, bytes lost to a link cut (both ways).
``chip_rx_dropped``, ``chip_frame_errors``
    The chip's own link error counters at the end of the run (bytes it discarded,
    frames it abandoned unfinished), from its replies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from fuzzytrack.sim.batch import BatchRun, project_rows
from fuzzytrack.sim.camera import CameraParams
from fuzzytrack.sim.run import SimConfig, SimRun

if TYPE_CHECKING:
    from fuzzytrack.sim.firmware_loop import FirmwareLoopRun

__all__ = [
    "CENSORED_METRICS",
    "LINK_METRICS",
    "LOWER_IS_BETTER",
    "TASK_METRICS",
    "LinkMetrics",
    "TaskMetrics",
    "TaskSettings",
    "link_metrics",
    "stop_distance_m",
    "task_metrics",
    "task_metrics_of_batch",
    "task_metrics_of_run",
]

Array = npt.NDArray[np.float64]

#: The paper's target box size (px) at the stop distance.
PAPER_STOP_BOX_PX = 136.0


def stop_distance_m(camera: CameraParams, *, box_px: float = PAPER_STOP_BOX_PX) -> float:
    """Axle-centre distance at which a ball straight ahead has a ``box_px`` wide box (bisection).

    Beyond the distance of the widest (unclipped) box the width shrinks monotonically,
    so 60 halvings between that distance (found on a 1 cm scan) and 20 m pin it to rounding.
    """
    z1 = np.zeros(1)

    def width(d: float) -> float:
        ok, _, box = project_rows(camera, z1, z1, z1, np.array([d]), z1)
        return float(box[0]) if ok[0] else 0.0

    scan = np.arange(camera.forward_m, 5.0, 0.01)
    ok, _, boxes = project_rows(camera, scan * 0, scan * 0, scan * 0, scan, scan * 0)
    lo, hi = float(scan[int(np.argmax(np.where(ok, boxes, 0.0)))]), 20.0
    if not width(lo) >= box_px >= width(hi):
        raise ValueError(f"stop_distance_m: no distance gives a {box_px} px box with this camera")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if width(mid) > box_px:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True, slots=True)
class TaskSettings:
    """Every number of the task metrics (see the module notes).

    Build with :meth:`for_config` so that the stop distance, lens offset, contact
    distance and wheel scale come from the simulator's camera and drive.
    """

    stop_distance_m: float
    lens_forward_m: float
    contact_m: float
    metres_per_step: float
    bearing_tol_deg: float = 7.5
    distance_tol_m: float = 0.10
    dwell_s: float = 1.0
    window_start_s: float = 0.0
    lost_penalty_deg: float = 30.0
    closing_mps: float = 0.02

    @classmethod
    def for_config(cls, config: SimConfig | None = None, **overrides: Any) -> TaskSettings:
        """Settings for a simulator configuration (defaults when None)."""
        cfg = config if config is not None else SimConfig()
        base: dict[str, Any] = {
            "stop_distance_m": stop_distance_m(cfg.camera),
            "lens_forward_m": cfg.camera.forward_m,
            "contact_m": cfg.drive.body_radius_m + cfg.camera.ball_diameter_m / 2,
            "metres_per_step": cfg.drive.metres_per_step,
            "lost_penalty_deg": cfg.camera.hfov_deg / 2,
        }
        base.update(overrides)
        return cls(**base)


@dataclass(frozen=True)
class TaskMetrics:
    """The task metrics of ``R`` runs: each field has shape ``(R,)`` (see the module notes)."""

    success: npt.NDArray[np.bool_]
    time_to_success_s: Array
    censored: npt.NDArray[np.bool_]
    fraction_in_zone: Array
    rms_bearing_deg: Array
    rms_distance_m: Array
    rate_tv_per_s: Array
    wheel_jerk_rms_mps3: Array
    letter_switches_per_s: Array
    approach_min_distance_m: Array
    approach_contact: npt.NDArray[np.bool_]
    ball_contact: npt.NDArray[np.bool_]
    lost_fraction: Array
    duration_s: Array

    def rows(self) -> list[dict[str, Any]]:
        """One dict per run, metric name to a plain Python value."""
        cols = {f.name: getattr(self, f.name) for f in fields(self)}
        n = len(self.success)
        out = []
        for i in range(n):
            row: dict[str, Any] = {}
            for k, v in cols.items():
                x = v[i]
                row[k] = bool(x) if v.dtype == bool else float(x)
            out.append(row)
        return out


#: Metric names in table order.
TASK_METRICS: tuple[str, ...] = tuple(f.name for f in fields(TaskMetrics))


@dataclass(frozen=True, slots=True)
class LinkMetrics:
    """The link metrics of one firmware-loop run (see the module notes)."""

    watchdog_stops: int
    watchdog_stopped_s: float
    bytes_dropped: int
    bytes_corrupted: int
    bytes_cut: int
    chip_rx_dropped: int
    chip_frame_errors: int

    def row(self) -> dict[str, Any]:
        """Metric name to value."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: Link metric names in table order (empty for a loop without firmware).
LINK_METRICS: tuple[str, ...] = tuple(f.name for f in fields(LinkMetrics))


def link_metrics(run: FirmwareLoopRun) -> LinkMetrics:
    """Link metrics of a firmware-loop run (:func:`fuzzytrack.sim.firmware_loop.simulate_firmware`)."""
    return LinkMetrics(
        watchdog_stops=run.watchdog_stops,
        watchdog_stopped_s=run.watchdog_stopped_s,
        bytes_dropped=run.bytes_dropped,
        bytes_corrupted=run.bytes_corrupted,
        bytes_cut=run.bytes_cut,
        chip_rx_dropped=run.chip_rx_dropped,
        chip_frame_errors=run.chip_frame_errors,
    )


#: Metrics whose missing values are censored observations (see ``censored``).
CENSORED_METRICS: tuple[str, ...] = ("time_to_success_s",)
#: For each compared metric: True when lower is better (False: higher is better).
LOWER_IS_BETTER: dict[str, bool] = {
    "success": False,
    "time_to_success_s": True,
    "fraction_in_zone": False,
    "rms_bearing_deg": True,
    "rms_distance_m": True,
    "rate_tv_per_s": True,
    "wheel_jerk_rms_mps3": True,
    "letter_switches_per_s": True,
    "approach_min_distance_m": False,
    "approach_contact": True,
    "ball_contact": True,
    "lost_fraction": True,
}


def _wrap(a: Array) -> Array:
    return np.asarray((a + np.pi) % (2 * np.pi) - np.pi)


def task_metrics(
    t_s: npt.ArrayLike,
    *,
    x_m: npt.ArrayLike,
    y_m: npt.ArrayLike,
    theta_rad: npt.ArrayLike,
    left_sps: npt.ArrayLike,
    right_sps: npt.ArrayLike,
    ball_x_m: npt.ArrayLike,
    ball_y_m: npt.ArrayLike,
    in_view: npt.ArrayLike,
    seen_found: npt.ArrayLike,
    left_rate: npt.ArrayLike,
    right_rate: npt.ArrayLike,
    command: npt.ArrayLike | None,
    settings: TaskSettings,
) -> TaskMetrics:
    """Task metrics of ``R`` runs of ``n`` frames.

    Parameters
    ----------
    t_s : array, shape (n,)
        Frame times, evenly spaced.
    x_m, y_m, theta_rad, left_sps, right_sps : array, shape (R, n) or (n,)
        Robot pose and actual wheel step rates.
    ball_x_m, ball_y_m : array, shape (R, n) or (n,)
        Ball centre.
    in_view : array of bool, shape (R, n) or (n,)
        The ball lies in the camera's field of view (noise-free geometry).
    seen_found : array of bool, shape (R, n) or (n,)
        The controller had a detection.
    left_rate, right_rate : array, shape (R, n) or (n,)
        Commanded rates.
    command : array of str, shape (R, n) or (n,), optional
        Command letters (``""`` for none).
    settings : TaskSettings

    Returns
    -------
    TaskMetrics
        Fields of shape ``(R,)`` (``(1,)`` for 1-D input).
    """
    st = settings
    t = np.asarray(t_s, dtype=float)
    n = t.shape[0]
    if n < 4:
        raise ValueError(f"task_metrics: need at least 4 frames, got {n}")

    def arr(name: str, v: npt.ArrayLike, dtype: Any = float) -> Any:
        a = np.atleast_2d(np.asarray(v, dtype=dtype))
        if a.shape[-1] != n:
            raise ValueError(f"task_metrics: {name} has {a.shape[-1]} frames, expected {n} like t_s")
        return a

    x, y, th = arr("x_m", x_m), arr("y_m", y_m), arr("theta_rad", theta_rad)
    wl, wr = arr("left_sps", left_sps), arr("right_sps", right_sps)
    bx, by = arr("ball_x_m", ball_x_m), arr("ball_y_m", ball_y_m)
    view, seen = arr("in_view", in_view, bool), arr("seen_found", seen_found, bool)
    lr, rr = arr("left_rate", left_rate), arr("right_rate", right_rate)
    dt = float(t[1] - t[0])
    duration = float(t[-1] - t[0])
    c, s = np.cos(th), np.sin(th)
    lens_x, lens_y = x + st.lens_forward_m * c, y + st.lens_forward_m * s
    bearing = _wrap(np.arctan2(by - lens_y, bx - lens_x) - th)
    dist = np.hypot(bx - x, by - y)
    dist_err = dist - st.stop_distance_m
    zone = (np.abs(bearing) <= math.radians(st.bearing_tol_deg)) & (np.abs(dist_err) <= st.distance_tol_m)
    # Consecutive in-zone frames ending at each frame, then the time held.
    idx = np.arange(n)
    last_out = np.maximum.accumulate(np.where(zone, -1, idx), axis=1)
    held_s = (idx - last_out - 1) * dt
    done = zone & (held_s >= st.dwell_s - 1e-9)
    success = done.any(axis=1)
    first = np.argmax(done, axis=1)
    time_to_success = np.where(success, t[first] - t[0], np.nan)
    window = t - t[0] >= st.window_start_s - 1e-9
    err_deg = np.where(view, np.degrees(np.abs(bearing)), st.lost_penalty_deg)
    rms_bearing = np.sqrt(np.mean(err_deg[:, window] ** 2, axis=1))
    rms_dist = np.sqrt(np.mean(dist_err[:, window] ** 2, axis=1))
    tv = (np.abs(np.diff(lr, axis=1)).sum(axis=1) + np.abs(np.diff(rr, axis=1)).sum(axis=1)) / duration
    mps = st.metres_per_step
    jerk = np.concatenate([np.diff(wl * mps, 3, axis=1), np.diff(wr * mps, 3, axis=1)], axis=1) / dt**3
    jerk_rms = np.sqrt(np.mean(jerk**2, axis=1))
    if command is not None:
        letters = np.atleast_2d(np.asarray(command, dtype=str))
        has = (letters != "").all(axis=1)
        changes = np.count_nonzero(letters[:, 1:] != letters[:, :-1], axis=1) / duration
        letter_sw = np.where(has, changes, np.nan)
    else:
        letter_sw = np.full(x.shape[0], np.nan)
    forward = 0.5 * (wl + wr) * mps
    axle_bearing = _wrap(np.arctan2(by - y, bx - x) - th)
    approaching = forward * np.cos(axle_bearing) > st.closing_mps
    touching = dist < st.contact_m
    any_approach = approaching.any(axis=1)
    approach_min = np.where(any_approach, np.min(np.where(approaching, dist, np.inf), axis=1), np.nan)
    return TaskMetrics(
        success=success,
        time_to_success_s=time_to_success,
        censored=~success,
        fraction_in_zone=zone.mean(axis=1),
        rms_bearing_deg=rms_bearing,
        rms_distance_m=rms_dist,
        rate_tv_per_s=tv,
        wheel_jerk_rms_mps3=jerk_rms,
        letter_switches_per_s=letter_sw,
        approach_min_distance_m=approach_min,
        approach_contact=(touching & approaching).any(axis=1),
        ball_contact=(touching & ~approaching).any(axis=1),
        lost_fraction=1.0 - seen.mean(axis=1),
        duration_s=np.full(x.shape[0], duration),
    )


def task_metrics_of_batch(batch: BatchRun, *, settings: TaskSettings | None = None) -> TaskMetrics:
    """Task metrics of every run of a :class:`fuzzytrack.sim.batch.BatchRun`."""
    st = settings if settings is not None else TaskSettings.for_config(batch.config)
    return task_metrics(
        batch.t_s,
        x_m=batch.x_m,
        y_m=batch.y_m,
        theta_rad=batch.theta_rad,
        left_sps=batch.left_sps,
        right_sps=batch.right_sps,
        ball_x_m=batch.ball_x_m,
        ball_y_m=batch.ball_y_m,
        in_view=batch.in_view,
        seen_found=batch.found,
        left_rate=batch.left_rate,
        right_rate=batch.right_rate,
        command=batch.command,
        settings=st,
    )


def task_metrics_of_run(run: SimRun, *, settings: TaskSettings | None = None) -> TaskMetrics:
    """Task metrics of one reference :class:`fuzzytrack.sim.SimRun` (fields of shape ``(1,)``)."""
    st = settings if settings is not None else TaskSettings.for_config(run.config)
    view, _, _ = project_rows(run.config.camera, run.x_m, run.y_m, run.theta_rad, run.ball_x_m, run.ball_y_m)
    return task_metrics(
        run.t_s,
        x_m=run.x_m,
        y_m=run.y_m,
        theta_rad=run.theta_rad,
        left_sps=run.left_sps,
        right_sps=run.right_sps,
        ball_x_m=run.ball_x_m,
        ball_y_m=run.ball_y_m,
        in_view=view,
        seen_found=run.found,
        left_rate=run.left_rate,
        right_rate=run.right_rate,
        command=run.command,
        settings=st,
    )
