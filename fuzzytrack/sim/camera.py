"""The robot's webcam: a pinhole camera that sees a 6.7 cm tennis ball, as a python-control block.

Geometry (fuzzytrack's documented defaults, :class:`CameraParams`): a 640x480 pinhole
with a 60 degree horizontal field of view (focal length ``f = 320 / tan(30 deg) = 554.3 px``,
square pixels), mounted ``forward_m = 0.10`` m ahead of the axle centre at
``height_m = 0.15`` m, looking forward and tilted ``tilt_deg = 20`` degrees down.

A ball of radius ``R`` whose centre is at ``(X, Y, Z)`` in the camera frame (X right,
Y down, Z along the optical axis) has a conic outline; the image columns ``u`` of its
left and right edges are where the plane through the camera's Y axis, ``x = t z``
with ``t = (u - 320) / f``, touches the sphere: distance ``|X - t Z| / sqrt(1 + t^2) = R``,

    t = (X Z ± R sqrt(X^2 + Z^2 - R^2)) / (Z^2 - R^2),

and the same with ``Y`` for the top and bottom rows.  The box is that extent clipped to
the frame; ``box_size_px`` is its width and ``x_offset_px`` its centre minus 320 (the
detector's centre of gravity of the visible pixels lies there for a round ball).

Measurement errors, all seeded and drawn once for the whole run (so a step can be
evaluated more than once with the same result): Gaussian noise on the centre and on
the box width, random dropouts (no ball found), and ``latency_frames`` frames of delay
between the scene and the controller seeing it (one frame by default: the frame
taken at ``k`` is decided on at ``k + 1``).  Box widths are rounded to whole pixels
like a detector's bounding box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import control as ct
import numpy as np
import numpy.typing as npt

from fuzzytrack.sim.dropout import DropoutModel, IidDropout

__all__ = [
    "CAMERA_INPUTS",
    "CAMERA_OUTPUTS",
    "BallProjection",
    "CameraParams",
    "GeometricSensor",
    "MeasurementErrors",
    "Sensor",
    "ball_in_camera_frame",
    "draw_errors",
    "make_camera",
    "project_ball",
    "project_ball_scalar",
]

CAMERA_INPUTS: tuple[str, ...] = (
    "x_m",
    "y_m",
    "theta_rad",
    "ball_x_m",
    "ball_y_m",
    "ball_visible",
    "lighting",
)
CAMERA_OUTPUTS: tuple[str, ...] = ("found", "x_offset_px", "box_size_px")


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Pinhole camera, mounting and measurement errors (see the module notes for the defaults).

    Parameters
    ----------
    width_px, height_px : int
        Frame size (the paper's 640x480).
    hfov_deg : float
        Horizontal field of view.
    height_m, forward_m, tilt_deg : float
        Lens height above the floor, distance ahead of the axle centre, downward tilt.
    ball_diameter_m : float
        Tennis ball diameter (6.7 cm, ITF rules 6.54..6.86 cm).
    noise_x_px, noise_box_px : float
        Standard deviations of the centre and box-width errors (px).
    dropout_prob : float
        Probability per frame that a visible ball is not detected.
    latency_frames : int
        Frames between capture and decision (>= 0).
    min_visible_px : float
        Narrowest visible sliver, in either direction, that still counts as found.
    """

    width_px: int = 640
    height_px: int = 480
    hfov_deg: float = 60.0
    height_m: float = 0.15
    forward_m: float = 0.10
    tilt_deg: float = 20.0
    ball_diameter_m: float = 0.067
    noise_x_px: float = 2.0
    noise_box_px: float = 2.0
    dropout_prob: float = 0.02
    latency_frames: int = 1
    min_visible_px: float = 4.0

    def __post_init__(self) -> None:
        if self.width_px <= 0 or self.height_px <= 0:
            raise ValueError(
                f"CameraParams: frame size must be positive, got {self.width_px}x{self.height_px}"
            )
        if not 0 < self.hfov_deg < 180:
            raise ValueError(f"CameraParams.hfov_deg must be in (0, 180), got {self.hfov_deg}")
        if not (0 <= self.dropout_prob <= 1):
            raise ValueError(f"CameraParams.dropout_prob must be in [0, 1], got {self.dropout_prob}")
        if self.latency_frames < 0 or self.noise_x_px < 0 or self.noise_box_px < 0:
            raise ValueError("CameraParams: latency_frames and noise levels must be >= 0")
        if not self.ball_diameter_m > 0 or not self.height_m > 0:
            raise ValueError("CameraParams: ball_diameter_m and height_m must be > 0")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels, ``(width / 2) / tan(hfov / 2)``."""
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)


@dataclass(frozen=True, slots=True)
class BallProjection:
    """Noise-free image of the ball for arrays of poses (every field has the input's shape).

    ``found`` is False where no sliver of at least ``min_visible_px`` lies in the frame;
    there ``x_offset_px`` and ``box_size_px`` are 0.  ``cx_px``, ``cy_px`` are the clipped
    box's centre, ``radius_px`` half the unclipped width, ``range_m`` the distance
    from the lens to the ball centre.
    """

    found: npt.NDArray[np.bool_]
    x_offset_px: npt.NDArray[np.float64]
    box_size_px: npt.NDArray[np.float64]
    cx_px: npt.NDArray[np.float64]
    cy_px: npt.NDArray[np.float64]
    radius_px: npt.NDArray[np.float64]
    range_m: npt.NDArray[np.float64]


def _extent(a: npt.NDArray[np.float64], z: npt.NDArray[np.float64], r: float) -> tuple[Any, Any]:
    """Tangent slopes ``t-, t+`` of the planes through the camera axis touching the sphere."""
    den = z * z - r * r
    root = np.sqrt(np.maximum(a * a + z * z - r * r, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = (a * z - r * root) / den
        hi = (a * z + r * root) / den
    return lo, hi


def project_ball(
    params: CameraParams,
    x_m: npt.ArrayLike,
    y_m: npt.ArrayLike,
    theta_rad: npt.ArrayLike,
    ball_x_m: npt.ArrayLike,
    ball_y_m: npt.ArrayLike,
) -> BallProjection:
    """Where the ball appears for robot poses ``(x_m, y_m, theta_rad)`` and ball positions (broadcast).

    Returns
    -------
    BallProjection
        See the module notes for the geometry.
    """
    x, y, th, bx, by = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (x_m, y_m, theta_rad, ball_x_m, ball_y_m))
    )
    r = params.ball_diameter_m / 2.0
    c, s = np.cos(th), np.sin(th)
    dx = bx - (x + params.forward_m * c)
    dy = by - (y + params.forward_m * s)
    fwd = dx * c + dy * s
    left = -dx * s + dy * c
    down = params.height_m - r
    tilt = math.radians(params.tilt_deg)
    cam_x = -left
    cam_z = fwd * math.cos(tilt) + down * math.sin(tilt)
    cam_y = -fwd * math.sin(tilt) + down * math.cos(tilt)
    f = params.focal_px
    w, h = float(params.width_px), float(params.height_px)
    in_front = cam_z > r
    u_lo, u_hi = _extent(cam_x, cam_z, r)
    v_lo, v_hi = _extent(cam_y, cam_z, r)
    u0 = np.clip(np.where(in_front, f * u_lo + w / 2, 0.0), 0.0, w)
    u1 = np.clip(np.where(in_front, f * u_hi + w / 2, 0.0), 0.0, w)
    v0 = np.clip(np.where(in_front, f * v_lo + h / 2, 0.0), 0.0, h)
    v1 = np.clip(np.where(in_front, f * v_hi + h / 2, 0.0), 0.0, h)
    found = in_front & (u1 - u0 >= params.min_visible_px) & (v1 - v0 >= params.min_visible_px)
    width = np.where(found, u1 - u0, 0.0)
    cx = np.where(found, 0.5 * (u0 + u1), 0.0)
    cy = np.where(found, 0.5 * (v0 + v1), 0.0)
    radius = np.where(in_front, 0.5 * f * (u_hi - u_lo), 0.0)
    rng = np.sqrt(cam_x**2 + cam_y**2 + cam_z**2)
    return BallProjection(
        found=found,
        x_offset_px=np.where(found, cx - w / 2, 0.0),
        box_size_px=width,
        cx_px=cx,
        cy_px=cy,
        radius_px=np.where(found, radius, 0.0),
        range_m=rng,
    )


def ball_in_camera_frame(
    params: CameraParams, pose: tuple[float, float, float], ball: tuple[float, float]
) -> tuple[float, float, float]:
    """The ball centre ``(X, Y, Z)`` in the camera frame (m; X right, Y down, Z along the axis).

    One pose in plain floats; :func:`project_ball` does the same for arrays.
    """
    r = params.ball_diameter_m / 2.0
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx = ball[0] - (pose[0] + params.forward_m * c)
    dy = ball[1] - (pose[1] + params.forward_m * s)
    fwd = dx * c + dy * s
    cam_x = dx * s - dy * c
    down = params.height_m - r
    tilt = math.radians(params.tilt_deg)
    cam_z = fwd * math.cos(tilt) + down * math.sin(tilt)
    cam_y = -fwd * math.sin(tilt) + down * math.cos(tilt)
    return cam_x, cam_y, cam_z


def project_ball_scalar(
    params: CameraParams, pose: tuple[float, float, float], ball: tuple[float, float]
) -> tuple[bool, float, float]:
    """:func:`project_ball` for one pose in plain floats: ``(found, x_offset_px, box_size_px)``.

    The closed loop measures one frame at a time; this avoids numpy's per-call overhead
    (the tests check that both agree).
    """
    r = params.ball_diameter_m / 2.0
    cam_x, cam_y, cam_z = ball_in_camera_frame(params, pose, ball)
    if cam_z <= r:
        return (False, 0.0, 0.0)
    f = params.focal_px
    w, h = float(params.width_px), float(params.height_px)
    den = cam_z * cam_z - r * r
    ru = r * math.sqrt(max(cam_x * cam_x + den, 0.0))
    rv = r * math.sqrt(max(cam_y * cam_y + den, 0.0))
    u0 = min(w, max(0.0, f * (cam_x * cam_z - ru) / den + w / 2))
    u1 = min(w, max(0.0, f * (cam_x * cam_z + ru) / den + w / 2))
    v0 = min(h, max(0.0, f * (cam_y * cam_z - rv) / den + h / 2))
    v1 = min(h, max(0.0, f * (cam_y * cam_z + rv) / den + h / 2))
    if u1 - u0 < params.min_visible_px or v1 - v0 < params.min_visible_px:
        return (False, 0.0, 0.0)
    return (True, 0.5 * (u0 + u1) - w / 2, u1 - u0)


class Sensor(Protocol):
    """What turns the scene at frame ``k`` into one measurement ``(found, x_offset_px, box_size_px)``."""

    def measure(
        self,
        k: int,
        pose: tuple[float, float, float],
        ball: tuple[float, float],
        visible: bool,
        lighting: float,
    ) -> tuple[float, float, float]:
        """Measure frame ``k`` (must return the same for the same ``k``)."""
        ...


@dataclass(frozen=True, slots=True)
class MeasurementErrors:
    """The seeded errors of one run, per frame (shape ``(n_frames,)`` each)."""

    noise_x_px: npt.NDArray[np.float64]
    noise_box_px: npt.NDArray[np.float64]
    dropped: npt.NDArray[np.bool_]


def draw_errors(
    params: CameraParams, *, n_frames: int, seed: int, dropout: DropoutModel | None = None
) -> MeasurementErrors:
    """Draw one run's centre noise, box noise and dropout mask, in that order, from one generator.

    ``dropout`` defaults to :class:`fuzzytrack.sim.dropout.IidDropout` at
    ``params.dropout_prob``.  The batched simulator draws with this same function, so a
    run's errors depend on its seed only, never on the batch it runs in.
    """
    rng = np.random.default_rng(seed)

    def gaussian(sigma: float) -> npt.NDArray[np.float64]:
        # No draw at all for sigma 0, so the later streams stay as they were.
        return rng.normal(0.0, sigma, n_frames) if sigma else np.zeros(n_frames)

    nx = gaussian(params.noise_x_px)
    nb = gaussian(params.noise_box_px)
    model = dropout if dropout is not None else IidDropout(params.dropout_prob)
    return MeasurementErrors(nx, nb, model.sample(rng, n_frames))


class GeometricSensor:
    """The pinhole model with seeded noise and dropouts, drawn for ``n_frames`` frames up front.

    Parameters
    ----------
    params : CameraParams
        Camera and error model.
    n_frames : int
        Frames in the run (frame ``k`` uses the ``k``-th draws; beyond it, none).
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    dropout : DropoutModel, optional
        Dropout model (:mod:`fuzzytrack.sim.dropout`); i.i.d. at ``params.dropout_prob`` when omitted.
    """

    def __init__(
        self, params: CameraParams, *, n_frames: int, seed: int, dropout: DropoutModel | None = None
    ) -> None:
        self.params = params
        errors = draw_errors(params, n_frames=n_frames, seed=seed, dropout=dropout)
        self._nx = errors.noise_x_px
        self._nb = errors.noise_box_px
        self._drop = errors.dropped

    def measure(
        self,
        k: int,
        pose: tuple[float, float, float],
        ball: tuple[float, float],
        visible: bool,
        lighting: float,
    ) -> tuple[float, float, float]:
        """Noisy measurement of frame ``k``; ``(0, 0, 0)`` when the ball is hidden, out of view or dropped."""
        if not visible or (0 <= k < len(self._drop) and self._drop[k]):
            return (0.0, 0.0, 0.0)
        found, x_px, box_px = project_ball_scalar(self.params, pose, ball)
        if not found:
            return (0.0, 0.0, 0.0)
        nx = float(self._nx[k]) if 0 <= k < len(self._nx) else 0.0
        nb = float(self._nb[k]) if 0 <= k < len(self._nb) else 0.0
        half = self.params.width_px / 2.0
        x_off = min(half, max(-half, x_px + nx))
        box = float(max(1.0, round(box_px + nb)))
        return (1.0, x_off, box)


def make_camera(params: CameraParams, sensor: Sensor, *, dt: float = 1.0 / 30.0, name: str = "camera") -> Any:
    """The camera as a discrete-time :class:`control.NonlinearIOSystem`.

    Inputs :data:`CAMERA_INPUTS` (the robot pose from the plant, the ball from the
    scenario), outputs :data:`CAMERA_OUTPUTS`.  With ``latency_frames = L >= 1`` the
    state is a shift register of the last ``L`` measurements (3 values each) and the
    output is its oldest entry; with ``L = 0`` the block is static.
    """
    lat = params.latency_frames

    def frame(t: float) -> int:
        return round(t / dt)

    def measure(t: float, u: npt.NDArray[np.float64]) -> tuple[float, float, float]:
        return sensor.measure(
            frame(t),
            (float(u[0]), float(u[1]), float(u[2])),
            (float(u[3]), float(u[4])),
            u[5] > 0.5,
            float(u[6]),
        )

    if lat == 0:

        def out0(t: float, x: Any, u: npt.NDArray[np.float64], _: Any) -> list[float]:
            return list(measure(t, u))

        return ct.nlsys(
            None, out0, dt=dt, inputs=list(CAMERA_INPUTS), outputs=list(CAMERA_OUTPUTS), name=name
        )

    def update(t: float, x: npt.NDArray[np.float64], u: npt.NDArray[np.float64], _: Any) -> Any:
        return np.concatenate((np.asarray(measure(t, u)), x[:-3]))

    def output(t: float, x: npt.NDArray[np.float64], u: Any, _: Any) -> Any:
        return x[-3:]

    states = [f"{s}_d{i + 1}" for i in range(lat) for s in CAMERA_OUTPUTS]
    return ct.nlsys(
        update,
        output,
        dt=dt,
        states=states,
        inputs=list(CAMERA_INPUTS),
        outputs=list(CAMERA_OUTPUTS),
        name=name,
    )
