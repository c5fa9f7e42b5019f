"""Open-loop replay of a run log: every logged detection through each chosen controller.

A replay answers one question only: *given the same detections, how do the controllers'
wheel commands differ?*  It compares them as wheel-rate vectors ``(left_rate,
right_rate)``, not as letters:

* the per-frame difference ``|r_a - r_b|`` (Euclidean, fractions of the maximum step
  rate): its distribution (median, 90th and 99th percentile, maximum) and its mean with a
  block-bootstrap CI;
* turn direction agreement: the turn rate ``(left_rate - right_rate) / 2`` read as left,
  straight or right with a dead zone (``|turn| <= dead_zone`` is straight), and the share
  of frames where both controllers turn the same way, with its CI;
* smoothness: rate total variation per second of each controller's replayed rates
  (:mod:`fuzzytrack.analysis.realruns`'s definition), with its CI.

What a replay cannot show: the frames were produced by the logged controller's motion.
Had another controller driven, the robot would have moved differently and the camera would
have seen other frames, so a replay says nothing about how well a replayed controller
would have tracked (centring, distance, losses, re-acquisition time).  For that, run each
controller on the robot and compare the runs (:func:`fuzzytrack.analysis.realruns.compare_real_logs`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller
from fuzzytrack.analysis.bootstrap import Interval, block_length, ratio_interval
from fuzzytrack.analysis.realruns import LogSettings, Series, log_series, metric_series
from fuzzytrack.runlog import RunLog

__all__ = [
    "CANNOT_SHOW",
    "DIRECTIONS",
    "ControllerReplay",
    "LogReplay",
    "PairReplay",
    "replay_log",
    "turn_direction",
]

#: Turn directions, in the order of :attr:`PairReplay.directions`' rows and columns.
DIRECTIONS: tuple[str, ...] = ("left", "straight", "right")

#: What a replay cannot show, in words (the report prints it).
CANNOT_SHOW = (
    "A replay feeds the detections of one logged run to each controller open loop. Those frames "
    "were produced by the logged controller's motion: had another controller driven, the robot "
    "would have moved differently and the camera would have seen other frames. So a replay shows "
    "how the controllers' commands differ on the same inputs, and nothing about how well a "
    "replayed controller would have tracked the ball (centring, distance, losses, re-acquisition). "
    "For that, run each controller on the robot and compare the runs."
)


def turn_direction(
    left_rate: npt.ArrayLike, right_rate: npt.ArrayLike, *, dead_zone: float
) -> npt.NDArray[np.int64]:
    """-1 (left), 0 (straight), +1 (right) per frame from the turn rate ``(left - right) / 2``.

    A left wheel faster than the right one turns the robot clockwise seen from above: right.
    ``|turn| <= dead_zone`` is straight.
    """
    turn = (np.asarray(left_rate, dtype=float) - np.asarray(right_rate, dtype=float)) / 2
    return np.where(turn > dead_zone, 1, np.where(turn < -dead_zone, -1, 0)).astype(np.int64)


@dataclass(frozen=True)
class ControllerReplay:
    """One controller's replayed rates on a log, shape ``(n,)`` each, and their smoothness."""

    name: str
    left_rate: npt.NDArray[np.float64] = field(repr=False)
    right_rate: npt.NDArray[np.float64] = field(repr=False)
    rate_tv_per_s: Interval


@dataclass(frozen=True)
class PairReplay:
    """Two replayed controllers compared frame by frame.

    ``directions[i, j]`` counts frames where ``a`` turns ``DIRECTIONS[i]`` and ``b``
    turns ``DIRECTIONS[j]``.
    """

    a: str
    b: str
    mean_rate_diff: Interval
    rate_diff_quantiles: dict[str, float]
    turn_agreement: Interval
    directions: npt.NDArray[np.int64]
    rate_diff: npt.NDArray[np.float64] = field(repr=False)


@dataclass(frozen=True)
class LogReplay:
    """Replay of one log through each chosen controller."""

    log: str
    logged_controller: str
    n_frames: int
    dead_zone: float
    controllers: list[ControllerReplay]
    pairs: list[PairReplay]
    logged_rate_tv_per_s: Interval
    series: Series = field(repr=False)


def replay_log(
    log: RunLog,
    controllers: Sequence[Controller],
    *,
    dead_zone: float | None = None,
    settings: LogSettings | None = None,
) -> LogReplay:
    """Replay the detections of ``log`` through each controller, open loop.

    Parameters
    ----------
    log : RunLog
        Any run log (real or simulated); its frames' detections are the inputs.
    controllers : sequence of Controller
        Two or more controllers (``fuzzytrack.robot.controllers.make_controller``).
    dead_zone : float, optional
        Turn rate (fraction of the maximum step rate) read as straight; default the
        simulator metrics' rate dead band (0.05).
    settings : LogSettings, optional
        Bootstrap settings.
    """
    cfg = settings if settings is not None else LogSettings()
    dz = cfg.bands.rate_deadband if dead_zone is None else float(dead_zone)
    where = log.path if log.path is not None else "run log"
    if len(log.records) < 2:
        raise ValueError(f"{where}: run log has {len(log.records)} frame(s); need at least 2 to replay")
    if len(controllers) < 2:
        raise ValueError("a replay compares two or more controllers")
    s, _, _ = log_series(log)
    block = block_length(s.t_s, seconds=cfg.block_s)
    half = log.header.frame_width / 2.0
    x = np.clip(np.nan_to_num(s.x_offset_px), -half, half)
    box = np.maximum(np.nan_to_num(s.box_size_px), 0.0)

    def tv(left: npt.NDArray[np.float64], right: npt.NDArray[np.float64]) -> Interval:
        parts, _, _ = metric_series(
            Series(s.t_s, s.found, s.x_offset_px, s.box_size_px, left, right, None, None), cfg
        )
        num, den, _ = parts["rate_tv_per_s"]
        return ratio_interval(num, den, block=block, reps=cfg.reps, seed=cfg.seed)

    reps: list[ControllerReplay] = []
    for c in controllers:
        d = c.decide_array(x, box, s.found)
        left = np.asarray(d.left_rate, dtype=float)
        right = np.asarray(d.right_rate, dtype=float)
        reps.append(ControllerReplay(str(c.name), left, right, tv(left, right)))
    pairs: list[PairReplay] = []
    one = np.ones(s.t_s.size)
    for ra, rb in combinations(reps, 2):
        diff = np.hypot(ra.left_rate - rb.left_rate, ra.right_rate - rb.right_rate)
        da = turn_direction(ra.left_rate, ra.right_rate, dead_zone=dz)
        db = turn_direction(rb.left_rate, rb.right_rate, dead_zone=dz)
        table = np.zeros((3, 3), dtype=np.int64)
        np.add.at(table, (da + 1, db + 1), 1)
        q = np.percentile(diff, [50, 90, 99, 100])
        pairs.append(
            PairReplay(
                a=ra.name,
                b=rb.name,
                mean_rate_diff=ratio_interval(diff, one, block=block, reps=cfg.reps, seed=cfg.seed),
                rate_diff_quantiles={"median": q[0], "p90": q[1], "p99": q[2], "max": q[3]},
                turn_agreement=ratio_interval(
                    (da == db).astype(float), one, block=block, reps=cfg.reps, seed=cfg.seed
                ),
                directions=table,
                rate_diff=diff,
            )
        )
    return LogReplay(
        log=str(where),
        logged_controller=log.header.controller,
        n_frames=len(log.records),
        dead_zone=dz,
        controllers=reps,
        pairs=pairs,
        logged_rate_tv_per_s=tv(s.left_rate, s.right_rate),
        series=s,
    )
