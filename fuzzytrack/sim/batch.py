"""Many closed-loop runs stepped together as arrays (runs x state): the simulator for sweeps.

:func:`simulate_batch` runs ``R`` scenarios of equal length through one controller at
once.  Per frame it does, for all runs together, exactly what the python-control
interconnection of :mod:`fuzzytrack.sim.run` does for one run (the reference model):

1. measure frame ``k`` from the pose at ``k`` and the ball at ``t_k`` (the pinhole model
   of :func:`fuzzytrack.sim.camera.project_ball_scalar`, written with the same arithmetic
   on arrays, plus the run's seeded noise and dropouts from
   :func:`fuzzytrack.sim.camera.draw_errors`);
2. the controller sees the measurement of frame ``k - latency_frames`` (nothing before
   the first) and decides through its ``decide_array``: one call for all runs;
3. the drive advances every pose by one frame (the plant's ramp and unicycle arcs of
   :mod:`fuzzytrack.sim.plant`, in the same order of operations).

With the geometric sensor every step is a handful of numpy operations on arrays of
length ``R`` (fully vectorised; the only Python loop is over frames).  A run with
rendered vision takes a :class:`fuzzytrack.sim.camera.Sensor` per run instead; the
frames are then rendered and detected one run at a time, and the controller still
decides for the batch at once.

Because the arithmetic is the same, the batched trajectories equal the reference's to
rounding (``tests/fuzzytrack/sim/test_batch.py`` checks 1e-9 m on the named scenarios).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from fuzzy.controller import Controller
from fuzzytrack.sim.camera import CameraParams, Sensor, draw_errors
from fuzzytrack.sim.plant import DriveParams
from fuzzytrack.sim.run import SimConfig, SimRun, frame_count
from fuzzytrack.sim.scenarios import Scenario

__all__ = ["BatchRun", "frame_count", "project_rows", "simulate_batch", "step_drive"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class BatchRun:
    """``R`` runs of ``n`` frames each; per-frame arrays have shape ``(R, n)``.

    Field meanings are those of :class:`fuzzytrack.sim.SimRun`; ``in_view`` is True where
    the noise-free pinhole image of the ball lies in the frame (occlusion ignored: the
    ball is *in view* when the robot faces it, even behind an obstacle), and
    ``true_found`` additionally requires the ball to be unoccluded.
    """

    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    controller: str
    dt_s: float
    t_s: Array
    x_m: Array
    y_m: Array
    theta_rad: Array
    left_sps: Array
    right_sps: Array
    ball_x_m: Array
    ball_y_m: Array
    ball_visible: npt.NDArray[np.bool_]
    lighting: Array
    found: npt.NDArray[np.bool_]
    x_offset_px: Array
    box_size_px: Array
    left_rate: Array
    right_rate: Array
    command: npt.NDArray[np.str_]
    in_view: npt.NDArray[np.bool_]
    true_found: npt.NDArray[np.bool_]
    true_x_offset_px: Array
    true_box_size_px: Array
    config: SimConfig

    @property
    def n_runs(self) -> int:
        """Number of runs ``R``."""
        return int(self.x_m.shape[0])

    def select(self, rows: Sequence[int], n_frames: int) -> BatchRun:
        """The runs ``rows``, cut to their first ``n_frames`` frames.

        The loop is causal, so this is exactly the batch a run of ``n_frames`` frames
        would have given.
        """
        idx = np.asarray(rows, dtype=int)
        if not 1 <= n_frames <= self.t_s.shape[0]:
            raise ValueError(f"BatchRun.select: n_frames must be in 1..{self.t_s.shape[0]}, got {n_frames}")
        per_frame = {
            f.name: getattr(self, f.name)[idx, :n_frames]
            for f in fields(self)
            if isinstance(getattr(self, f.name), np.ndarray) and getattr(self, f.name).ndim == 2
        }
        return replace(
            self,
            scenarios=tuple(self.scenarios[i] for i in idx),
            seeds=tuple(self.seeds[i] for i in idx),
            t_s=self.t_s[:n_frames],
            **per_frame,
        )

    def run(self, row: int, *, vision: bool = False) -> SimRun:
        """Run ``row`` as a :class:`fuzzytrack.sim.SimRun` (for run logs, plots and the analysis)."""
        return SimRun(
            scenario=self.scenarios[row],
            controller=self.controller,
            seed=self.seeds[row],
            dt_s=self.dt_s,
            t_s=self.t_s.copy(),
            **{
                name: getattr(self, name)[row].copy()
                for name in (
                    "x_m",
                    "y_m",
                    "theta_rad",
                    "left_sps",
                    "right_sps",
                    "ball_x_m",
                    "ball_y_m",
                    "ball_visible",
                    "lighting",
                    "found",
                    "x_offset_px",
                    "box_size_px",
                    "left_rate",
                    "right_rate",
                    "command",
                    "true_found",
                    "true_x_offset_px",
                    "true_box_size_px",
                )
            },
            vision=vision,
            config=self.config,
        )

    @property
    def ball_distance_m(self) -> Array:
        """Axle-centre-to-ball distance, shape ``(R, n)``."""
        return np.asarray(np.hypot(self.ball_x_m - self.x_m, self.ball_y_m - self.y_m))


def project_rows(
    params: CameraParams, x: Array, y: Array, th: Array, bx: Array, by: Array
) -> tuple[npt.NDArray[np.bool_], Array, Array]:
    """``(found, x_offset_px, box_size_px)`` for arrays of poses and balls.

    The arithmetic of :func:`fuzzytrack.sim.camera.project_ball_scalar`, operation for
    operation, so that both give the same floats.
    """
    r = params.ball_diameter_m / 2.0
    c, s = np.cos(th), np.sin(th)
    dx = bx - (x + params.forward_m * c)
    dy = by - (y + params.forward_m * s)
    fwd = dx * c + dy * s
    cam_x = dx * s - dy * c
    down = params.height_m - r
    tilt = math.radians(params.tilt_deg)
    cam_z = fwd * math.cos(tilt) + down * math.sin(tilt)
    cam_y = -fwd * math.sin(tilt) + down * math.cos(tilt)
    in_front = cam_z > r
    f = params.focal_px
    w, h = float(params.width_px), float(params.height_px)
    den = cam_z * cam_z - r * r
    den = np.where(in_front, den, 1.0)
    ru = r * np.sqrt(np.maximum(cam_x * cam_x + den, 0.0))
    rv = r * np.sqrt(np.maximum(cam_y * cam_y + den, 0.0))
    u0 = np.minimum(w, np.maximum(0.0, f * (cam_x * cam_z - ru) / den + w / 2))
    u1 = np.minimum(w, np.maximum(0.0, f * (cam_x * cam_z + ru) / den + w / 2))
    v0 = np.minimum(h, np.maximum(0.0, f * (cam_y * cam_z - rv) / den + h / 2))
    v1 = np.minimum(h, np.maximum(0.0, f * (cam_y * cam_z + rv) / den + h / 2))
    found = in_front & (u1 - u0 >= params.min_visible_px) & (v1 - v0 >= params.min_visible_px)
    x_off = np.where(found, 0.5 * (u0 + u1) - w / 2, 0.0)
    box = np.where(found, u1 - u0, 0.0)
    return found, x_off, box


def _sinc_half(a: Array) -> Array:
    h = 0.5 * a
    small = np.abs(h) < 1e-6
    safe = np.where(small, 1.0, h)
    return np.where(small, 1.0 - h * h / 6.0, np.sin(safe) / safe)


def step_drive(params: DriveParams, dt: float, state: Array, left_rate: Array, right_rate: Array) -> Array:
    """Advance poses and wheel rates ``state`` (shape ``(5, R)``) by one frame; returns the new state.

    The arithmetic of :func:`fuzzytrack.sim.plant.make_plant`'s update, on arrays: the
    wheel ramps are stepped sub-step by sub-step (each depends on the last), the speeds,
    turns and arc lengths of all sub-steps are then computed at once on ``(substeps, R)``
    arrays, and the heading and position are summed in the reference's order.
    """
    out = state.copy()
    x, y, th, wl, wr = out
    lr = np.minimum(1.0, np.maximum(-1.0, left_rate))
    rr = np.minimum(1.0, np.maximum(-1.0, right_rate))
    if params.rate_codes:
        q = params.rate_codes
        lr, rr = np.round(lr * q) / q, np.round(rr * q) / q
    target_l = lr * params.max_step_rate_sps
    target_r = rr * params.max_step_rate_sps
    n = params.substeps
    h = dt / n
    accel = params.accel_sps2
    dmax = accel * h
    mps = params.metres_per_step
    base = params.wheel_base_m
    R = state.shape[1]
    w0 = np.empty((2, n, R))  # wheel rate at the start of each sub-step (left, right)
    dw = np.empty((2, n, R))  # its change over the sub-step
    for j in range(n):
        w0[0, j], w0[1, j] = wl, wr
        dw[0, j] = np.maximum(-dmax, np.minimum(dmax, target_l - wl))
        dw[1, j] = np.maximum(-dmax, np.minimum(dmax, target_r - wr))
        wl += dw[0, j]
        wr += dw[1, j]
    # Mean rate over the sub-step of a linear ramp by d lasting |d| / accel, then held.
    vel = (w0 + dw - 0.5 * dw * (np.abs(dw) / accel) / h) * mps
    vl, vr = vel[0], vel[1]
    dth = (vr - vl) / base * h
    arc = (0.5 * (vl + vr)) * h * _sinc_half(dth)
    th_at = np.empty((n, R))  # heading at the start of each sub-step
    for j in range(n):
        th_at[j] = th
        th += dth[j]
    mid = th_at + 0.5 * dth
    ax, ay = arc * np.cos(mid), arc * np.sin(mid)
    for j in range(n):
        x += ax[j]
        y += ay[j]
    return out


def simulate_batch(
    scenarios: Sequence[Scenario],
    controller: Controller,
    *,
    config: SimConfig | None = None,
    sensors: Sequence[Sensor | None] | None = None,
    n_frames: int | None = None,
) -> BatchRun:
    """Run ``controller`` through every scenario at once.

    Parameters
    ----------
    scenarios : sequence of Scenario
        ``R`` scenarios with the same number of frames (equal ``duration_s``); each
        scenario's ``seed`` seeds its measurement errors as in :func:`fuzzytrack.sim.simulate`.
    controller : fuzzy.Controller
        Decides for all runs per frame through ``decide_array``.
    config : SimConfig, optional
        Drive, camera, dropouts, frame period.
    sensors : sequence of Sensor or None, optional
        Per run, a sensor to use instead of the geometric model (rendered vision), or None.
    n_frames : int, optional
        Simulate every run for this many frames whatever its duration (runs of
        different lengths in one batch; cut each with :meth:`BatchRun.select`).  The
        measurement errors are drawn for each run's own length, so a run's first frames
        do not depend on this.

    Returns
    -------
    BatchRun
    """
    cfg = config if config is not None else SimConfig()
    if not scenarios:
        raise ValueError("simulate_batch: no scenarios")
    own = [frame_count(s.duration_s, cfg.dt_s) for s in scenarios]
    if n_frames is None:
        if len(set(own)) != 1:
            raise ValueError(
                f"simulate_batch: scenarios have different numbers of frames {sorted(set(own))}; "
                "pass n_frames"
            )
        n = own[0]
    else:
        if n_frames < 1:
            raise ValueError(f"simulate_batch: n_frames must be >= 1, got {n_frames}")
        n = n_frames
    R = len(scenarios)
    if sensors is not None and len(sensors) != R:
        raise ValueError(f"simulate_batch: {len(sensors)} sensors for {R} scenarios")
    cam = cfg.camera
    t = np.arange(n, dtype=np.float64) * cfg.dt_s
    # Frame-major (n, R) inside the loop so that each frame's row is contiguous.
    bx = np.empty((n, R))
    by = np.empty((n, R))
    vis = np.empty((n, R), dtype=bool)
    light = np.empty((n, R))
    nx = np.zeros((n, R))
    nb = np.zeros((n, R))
    drop = np.zeros((n, R), dtype=bool)
    state = np.zeros((5, R))
    # A scenario given several times (one per controller of a stacked batch) is sampled
    # once: its signals and seeded errors are the same for every copy.
    first: dict[int, int] = {}
    for i, sc in enumerate(scenarios):
        j = first.setdefault(id(sc), i) if sensors is None else i
        if j != i:
            bx[:, i], by[:, i], vis[:, i], light[:, i] = bx[:, j], by[:, j], vis[:, j], light[:, j]
            state[:3, i] = state[:3, j]
            nx[:, i], nb[:, i], drop[:, i] = nx[:, j], nb[:, j], drop[:, j]
            continue
        bx[:, i], by[:, i] = sc.ball_xy(t)
        vis[:, i] = sc.ball_visible(t)
        light[:, i] = sc.lighting_level(t)
        state[:3, i] = sc.robot_pose
        if sensors is None or sensors[i] is None:
            m = min(n, own[i])
            err = draw_errors(cam, n_frames=own[i], seed=sc.seed, dropout=cfg.dropout)
            nx[:m, i], nb[:m, i], drop[:m, i] = err.noise_x_px[:m], err.noise_box_px[:m], err.dropped[:m]
    rendered: list[tuple[int, Sensor]] = [(i, s) for i, s in enumerate(sensors or ()) if s is not None]
    half = cam.width_px / 2.0
    lat = cam.latency_frames
    poses = np.empty((n, 5, R))
    m_found = np.zeros((n, R), dtype=bool)
    m_x = np.zeros((n, R))
    m_box = np.zeros((n, R))
    left = np.empty((n, R))
    right = np.empty((n, R))
    letters = np.empty((n, R), dtype="<U1")
    in_view = np.empty((n, R), dtype=bool)
    tx = np.empty((n, R))
    tb = np.empty((n, R))
    zeros_f = np.zeros(R)
    zeros_b = np.zeros(R, dtype=bool)
    for k in range(n):
        poses[k] = state
        ok, xo, bo = project_rows(cam, state[0], state[1], state[2], bx[k], by[k])
        in_view[k], tx[k], tb[k] = ok, xo, bo
        got = ok & vis[k] & ~drop[k]
        m_found[k] = got
        m_x[k] = np.where(got, np.minimum(half, np.maximum(-half, xo + nx[k])), 0.0)
        m_box[k] = np.where(got, np.maximum(1.0, np.round(bo + nb[k])), 0.0)
        for i, sensor in rendered:
            f, xv, bv = sensor.measure(
                k,
                (float(state[0, i]), float(state[1, i]), float(state[2, i])),
                (float(bx[k, i]), float(by[k, i])),
                bool(vis[k, i]),
                float(light[k, i]),
            )
            m_found[k, i], m_x[k, i], m_box[k, i] = f > 0.5, xv, bv
        if k >= lat:
            sf, sx, sb = m_found[k - lat], m_x[k - lat], m_box[k - lat]
            # What the reference's controller block does to its inputs.
            sx = np.where(sf, np.minimum(half, np.maximum(-half, sx)), 0.0)
            sb = np.where(sf, np.maximum(0.0, sb), 0.0)
        else:
            sf, sx, sb = zeros_b, zeros_f, zeros_f
        d = controller.decide_array(sx, sb, sf)
        left[k] = d.left_rate
        right[k] = d.right_rate
        letters[k] = d.command
        if k + 1 < n:
            state = step_drive(cfg.drive, cfg.dt_s, state, left[k], right[k])
    seen_found = np.zeros((n, R), dtype=bool)
    seen_x = np.zeros((n, R))
    seen_box = np.zeros((n, R))
    if lat < n:
        seen_found[lat:] = m_found[: n - lat]
        seen_x[lat:] = m_x[: n - lat]
        seen_box[lat:] = m_box[: n - lat]

    def runs_major(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
        return np.ascontiguousarray(a.T)

    vis_r = runs_major(vis)
    in_view_r = runs_major(in_view)
    return BatchRun(
        scenarios=tuple(s.name for s in scenarios),
        seeds=tuple(s.seed for s in scenarios),
        controller=str(controller.name),
        dt_s=cfg.dt_s,
        t_s=t,
        x_m=runs_major(poses[:, 0]),
        y_m=runs_major(poses[:, 1]),
        theta_rad=runs_major(poses[:, 2]),
        left_sps=runs_major(poses[:, 3]),
        right_sps=runs_major(poses[:, 4]),
        ball_x_m=runs_major(bx),
        ball_y_m=runs_major(by),
        ball_visible=vis_r,
        lighting=runs_major(light),
        found=runs_major(seen_found),
        x_offset_px=runs_major(seen_x),
        box_size_px=runs_major(seen_box),
        left_rate=runs_major(left),
        right_rate=runs_major(right),
        command=runs_major(letters),
        in_view=in_view_r,
        true_found=in_view_r & vis_r,
        true_x_offset_px=np.where(vis_r, runs_major(tx), 0.0),
        true_box_size_px=np.where(vis_r, runs_major(tb), 0.0),
        config=cfg,
    )
