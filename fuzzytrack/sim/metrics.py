"""Per-run metrics of a ball-following run (simulated or logged).

Definitions (:class:`MetricSettings` holds the numbers):

``time_to_acquire_s``
    Time from the first frame to the first frame where the ball is found with
    ``|x_offset_px| <= 70`` and ``130 <= box_size_px <= 230`` (the crisp rule's forward
    band and stop band); NaN when that never happens.
``rms_x_offset_px``, ``rms_box_error_px``
    Root mean square of ``x_offset_px`` and of ``box_size_px - 136`` (the paper's stop
    size) over the frames from acquisition on where the ball is found; NaN when never
    acquired.
``rms_x_in_view_px``
    RMS of ``x_offset_px`` over every frame with the ball in view from its first
    detection on: defined even when the ball never stops in the acquisition window
    (a ball that keeps moving).
``switches_per_s`` (chatter)
    One definition for every controller, letters or continuous rates: each frame's
    command falls in a *motion class*, the pair (sign of the turn rate
    ``(right_rate - left_rate) / 2``, sign of the drive rate ``(left_rate + right_rate) / 2``),
    where a rate within ``±0.05`` of the maximum counts as 0.  A switch is a frame whose
    class differs from the previous frame's.  The paper's letters map to distinct
    classes (F, S, B, L, R and P; P and R share "turn right, no drive").
    ``letter_switches_per_s`` additionally counts changes of the command letter
    (NaN for a controller without letters).
``turn_reversals_per_s``
    Reversals of the turning direction: the sign of the turn rate outside the ``±0.05``
    dead band, holding the last direction through frames inside it, so that L-F-L is no
    reversal and L-R or L-F-R is one.  Unlike ``switches_per_s`` it does not count a
    small steady turn that wanders across the dead band's edge.
``rate_tv_per_s`` (smoothness)
    Total variation of the commanded wheel rates, ``sum |Δleft_rate| + |Δright_rate|``,
    per second of run (rates are fractions of the maximum step rate).
``min_distance_m``, ``collision``
    Smallest distance between the robot's axle centre and the ball centre; a collision
    is a distance below ``body_radius_m + ball radius`` (0.13 + 0.0335 m): the ball
    touches the robot's footprint circle.  NaN / False without true positions (real logs).
``lost_s``
    Time during which the controller had no ball detection.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "METRIC_NAMES",
    "MetricSettings",
    "RunMetrics",
    "compute_metrics",
    "metrics_of_run",
    "motion_class",
]


@dataclass(frozen=True, slots=True)
class MetricSettings:
    """Thresholds of the metric definitions (see the module notes)."""

    centre_band_px: float = 70.0
    stop_min_px: float = 130.0
    stop_max_px: float = 230.0
    target_box_px: float = 136.0
    rate_deadband: float = 0.05
    collision_distance_m: float = 0.13 + 0.067 / 2


@dataclass(frozen=True, slots=True)
class RunMetrics:
    """The metrics of one run (see the module notes)."""

    time_to_acquire_s: float
    rms_x_offset_px: float
    rms_box_error_px: float
    rms_x_in_view_px: float
    switches_per_s: float
    letter_switches_per_s: float
    turn_reversals_per_s: float
    rate_tv_per_s: float
    min_distance_m: float
    collision: bool
    lost_s: float
    duration_s: float

    def as_dict(self) -> dict[str, Any]:
        """Field name to value."""
        return asdict(self)


#: Metric field names in table order.
METRIC_NAMES: tuple[str, ...] = tuple(RunMetrics.__dataclass_fields__)


def motion_class(
    left_rate: npt.ArrayLike, right_rate: npt.ArrayLike, *, deadband: float = 0.05
) -> npt.NDArray[np.int64]:
    """Motion class per frame, ``3 * (sign(turn) + 1) + (sign(drive) + 1)`` in 0..8, shape of the inputs."""
    left = np.asarray(left_rate, dtype=float)
    right = np.asarray(right_rate, dtype=float)
    turn = 0.5 * (right - left)
    drive = 0.5 * (left + right)

    def sgn(v: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
        return np.where(v > deadband, 1, np.where(v < -deadband, -1, 0))

    return np.asarray(3 * (sgn(turn) + 1) + (sgn(drive) + 1), dtype=np.int64)


def compute_metrics(
    t_s: npt.ArrayLike,
    x_offset_px: npt.ArrayLike,
    box_size_px: npt.ArrayLike,
    found: npt.ArrayLike,
    left_rate: npt.ArrayLike,
    right_rate: npt.ArrayLike,
    *,
    command: npt.ArrayLike | None = None,
    seen_found: npt.ArrayLike | None = None,
    ball_distance_m: npt.ArrayLike | None = None,
    settings: MetricSettings | None = None,
) -> RunMetrics:
    """Metrics of one run from per-frame arrays, all of shape ``(n,)``.

    Parameters
    ----------
    t_s : array, shape (n,)
        Frame times (s), increasing.
    x_offset_px, box_size_px, found : array, shape (n,)
        The ball's image, used for acquisition and the RMS errors (in simulation the
        noise-free image; from a real log, the detections).
    left_rate, right_rate : array, shape (n,)
        Commanded wheel rates.
    command : array of str, shape (n,), optional
        Command letters (``""`` where none), for ``letter_switches_per_s``.
    seen_found : array of bool, shape (n,), optional
        What the controller saw, for ``lost_s`` (``found`` when omitted).
    ball_distance_m : array, shape (n,), optional
        Axle-centre-to-ball distance, for ``min_distance_m`` and ``collision``.
    settings : MetricSettings, optional
        Thresholds.
    """
    st = settings if settings is not None else MetricSettings()
    t = np.asarray(t_s, dtype=float)
    n = t.shape[0]
    arrays = {
        "x_offset_px": np.asarray(x_offset_px, dtype=float),
        "box_size_px": np.asarray(box_size_px, dtype=float),
        "found": np.asarray(found, dtype=bool),
        "left_rate": np.asarray(left_rate, dtype=float),
        "right_rate": np.asarray(right_rate, dtype=float),
    }
    for name, arr in arrays.items():
        if arr.shape != (n,):
            raise ValueError(f"compute_metrics: {name} has shape {arr.shape}, expected ({n},) like t_s")
    if n < 2:
        raise ValueError(f"compute_metrics: need at least 2 frames, got {n}")
    x, box, ok = arrays["x_offset_px"], arrays["box_size_px"], arrays["found"]
    left, right = arrays["left_rate"], arrays["right_rate"]
    duration = float(t[-1] - t[0])
    dt = duration / (n - 1)
    acquired = ok & (np.abs(x) <= st.centre_band_px) & (box >= st.stop_min_px) & (box <= st.stop_max_px)
    if acquired.any():
        k = int(np.argmax(acquired))
        t_acq = float(t[k] - t[0])
        after = ok.copy()
        after[:k] = False
        rms_x = float(np.sqrt(np.mean(x[after] ** 2)))
        rms_box = float(np.sqrt(np.mean((box[after] - st.target_box_px) ** 2)))
    else:
        t_acq = rms_x = rms_box = math.nan
    if ok.any():
        seen_from = ok.copy()
        seen_from[: int(np.argmax(ok))] = False
        rms_view = float(np.sqrt(np.mean(x[seen_from] ** 2)))
    else:
        rms_view = math.nan
    cls = motion_class(left, right, deadband=st.rate_deadband)
    switches = float(np.count_nonzero(np.diff(cls))) / duration
    if command is not None:
        letters = np.asarray(command, dtype=str)
        if letters.shape != (n,):
            raise ValueError(f"compute_metrics: command has shape {letters.shape}, expected ({n},)")
        has = letters != ""
        letter_sw = float(np.count_nonzero(letters[1:] != letters[:-1])) / duration if has.all() else math.nan
    else:
        letter_sw = math.nan
    turn = 0.5 * (right - left)
    direction = np.where(turn > st.rate_deadband, 1, np.where(turn < -st.rate_deadband, -1, 0))
    held = direction[direction != 0]
    reversals = float(np.count_nonzero(np.diff(held))) / duration
    tv = float(np.sum(np.abs(np.diff(left))) + np.sum(np.abs(np.diff(right)))) / duration
    seen = np.asarray(seen_found, dtype=bool) if seen_found is not None else ok
    lost = float(np.count_nonzero(~seen)) * dt
    if ball_distance_m is not None:
        dist = np.asarray(ball_distance_m, dtype=float)
        min_d = float(np.min(dist))
        collision = bool(min_d < st.collision_distance_m)
    else:
        min_d, collision = math.nan, False
    return RunMetrics(
        time_to_acquire_s=t_acq,
        rms_x_offset_px=rms_x,
        rms_box_error_px=rms_box,
        rms_x_in_view_px=rms_view,
        switches_per_s=switches,
        letter_switches_per_s=letter_sw,
        turn_reversals_per_s=reversals,
        rate_tv_per_s=tv,
        min_distance_m=min_d,
        collision=collision,
        lost_s=lost,
        duration_s=duration,
    )


def metrics_of_run(run: Any, *, settings: MetricSettings | None = None) -> RunMetrics:
    """Metrics of a :class:`fuzzytrack.sim.SimRun`.

    Acquisition and the RMS errors use the noise-free image, lost time what the controller saw.
    """
    st = (
        settings
        if settings is not None
        else MetricSettings(
            collision_distance_m=run.config.drive.body_radius_m + run.config.camera.ball_diameter_m / 2
        )
    )
    return compute_metrics(
        run.t_s,
        run.true_x_offset_px,
        run.true_box_size_px,
        run.true_found,
        run.left_rate,
        run.right_rate,
        command=run.command,
        seen_found=run.found,
        ball_distance_m=run.ball_distance_m,
        settings=st,
    )
