"""Vision in the loop: render the robot's camera view and run the real ball detector on it.

The scene: a wooden-looking tiled floor (0.30 m tiles with grain and joints), a ring
of walls 3 m from the robot's start with a band of skirting, doors and posters (no
green), and the tennis ball as a Lambert-shaded sphere of the scenario's ball colour
lit from above-left, with a soft contact shadow.  The light level scales the whole
frame; sensor noise (Gaussian, σ = 3 grey levels) is added after the scaling so that a
dim frame has a worse signal-to-noise ratio, as a webcam's does.  Drawing 921,600
normal numbers per frame would cost more than the rest of the frame together, so the
noise comes from a seeded bank of :data:`NOISE_FRAMES` independent noise images, one
chosen per frame by a seeded random sequence.

The floor and wall look-ups are fixed per pixel in the robot's frame (the camera is
rigid on the robot), so each frame costs one rotation and translation of precomputed
coordinate maps and :func:`cv2.remap` into fixed textures.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from fuzzytrack.sim.camera import CameraParams, ball_in_camera_frame
from fuzzytrack.sim.scenarios import Scenario

__all__ = ["SceneRenderer", "VisionSensor", "default_detector", "vision_sensor_for"]

#: Independent sensor-noise images per renderer (see the module notes).
NOISE_FRAMES = 8
#: Tennis ball colour (BGR), a yellow-green felt.
BALL_BGR = (40.0, 225.0, 175.0)
_TEX_M = 0.01  # floor texture resolution: 1 cm per texel
_TEX_N = 512  # floor texture side (texels), tiled
_WALL_RADIUS_M = 3.0


def _floor_texture(rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    n = _TEX_N
    y, x = np.mgrid[0:n, 0:n].astype(np.float32)
    tile = 30  # 0.30 m tiles
    base = np.array([70, 105, 140], np.float32)  # BGR brown
    tid = (x // tile).astype(int) * 7 + (y // tile).astype(int) * 13
    tone = 0.85 + 0.3 * ((tid * 37) % 11) / 10.0
    grain = 0.08 * np.sin(x * 0.9 + 3 * np.sin(y * 0.05 + tid))
    img = base[None, None, :] * (tone + grain)[..., None]
    joint = ((x % tile) < 1) | ((y % tile) < 1)
    img[joint] *= 0.5
    # Grain in brightness only: per-channel noise would make some texels green enough
    # for the detector, which a brown floor is not.
    img *= (1.0 + rng.normal(0, 0.06, img.shape[:2]).astype(np.float32))[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)


def _wall_texture(rng: np.random.Generator, height: int) -> npt.NDArray[np.uint8]:
    width = 2048  # around the full circle
    img = np.empty((height, width, 3), np.float32)
    img[:] = np.array([200, 210, 215], np.float32)  # off-white
    cols = np.arange(width)
    for _ in range(9):  # doors and posters in red, blue, brown, grey
        c0 = int(rng.integers(0, width - 120))
        w = int(rng.integers(60, 160))
        colour = np.array(
            [[60, 60, 170], [150, 90, 40], [60, 80, 110], [120, 120, 120]][int(rng.integers(0, 4))],
            np.float32,
        )
        top = int(rng.integers(0, height // 2))
        img[top:, c0 : c0 + w] = colour
    img[int(height * 0.9) :, :] = np.array([90, 90, 95], np.float32)  # skirting
    img *= (0.9 + 0.1 * np.sin(cols / 40.0))[None, :, None]
    img += rng.normal(0, 4, img.shape[:2]).astype(np.float32)[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)


class SceneRenderer:
    """Renders the camera view for a robot pose and a ball position.

    Parameters
    ----------
    params : CameraParams
        Camera geometry (the same as the pinhole model's).
    seed : int
        Seed of the textures and of the per-frame sensor noise.
    noise_sigma : float
        Sensor noise standard deviation (grey levels).
    """

    def __init__(self, params: CameraParams, *, seed: int = 0, noise_sigma: float = 3.0) -> None:
        self.params = params
        self.seed = seed
        self.noise_sigma = noise_sigma
        rng = np.random.default_rng(seed)
        w, h = params.width_px, params.height_px
        f = params.focal_px
        u, v = np.meshgrid(
            np.arange(w, dtype=np.float64) + 0.5 - w / 2, np.arange(h, dtype=np.float64) + 0.5 - h / 2
        )
        # Ray of each pixel in the camera frame (X right, Y down, Z optical axis), then in the
        # robot's level frame (forward, left, up) by undoing the downward tilt.
        tilt = math.radians(params.tilt_deg)
        dz, dy = np.ones_like(u), v / f
        fwd = dz * math.cos(tilt) - dy * math.sin(tilt)
        down = dz * math.sin(tilt) + dy * math.cos(tilt)
        left = -u / f
        self._floor = down > 1e-6
        s = np.where(self._floor, params.height_m / np.where(self._floor, down, 1.0), 0.0)
        self._floor_fwd = (fwd * s + params.forward_m).astype(np.float32)  # from the axle centre
        self._floor_left = (left * s).astype(np.float32)
        self._azimuth = np.arctan2(left, fwd).astype(np.float32)
        self._elev = np.arctan2(-down, np.hypot(fwd, left)).astype(np.float32)
        self._floor_tex = _floor_texture(rng)
        self._wall_h = 256
        self._wall_tex = _wall_texture(rng, self._wall_h)
        self._wall_top = math.atan2(1.2, _WALL_RADIUS_M)  # a 1.35 m high wall seen from 0.15 m
        self._noise = np.empty((NOISE_FRAMES, h, w, 3), np.float32)
        cv2.setRNGSeed(seed)  # OpenCV's generator is several times faster than numpy's here
        for frame in self._noise:
            cv2.randn(frame, 0.0, noise_sigma)  # type: ignore[call-overload, unused-ignore]
        self._noise_order = np.random.default_rng([seed, 2]).integers(0, NOISE_FRAMES, 1 << 16)
        # Per-pixel constants of the look-ups (texel units), and where the floor is nearer than the walls.
        self._floor_fwd_t = self._floor_fwd / np.float32(_TEX_M)
        self._floor_left_t = self._floor_left / np.float32(_TEX_M)
        self._az_t = (self._azimuth / (2 * math.pi) * self._wall_tex.shape[1]).astype(np.float32)
        el = (self._wall_top - self._elev) / (2 * self._wall_top) * self._wall_h
        self._el_t = np.clip(el, 0, self._wall_h - 1).astype(np.float32)
        use_floor = self._floor & (np.hypot(self._floor_fwd, self._floor_left) < _WALL_RADIUS_M)
        self._use_floor3 = np.repeat(use_floor[..., None], 3, axis=2)

    def render(
        self,
        pose: tuple[float, float, float],
        ball: tuple[float, float] | None,
        *,
        lighting: float = 1.0,
        frame_index: int = 0,
    ) -> npt.NDArray[np.uint8]:
        """One ``(480, 640, 3)`` uint8 BGR frame; ``ball=None`` leaves the ball out (occluded)."""
        x, y, th = pose
        c, s = math.cos(th), math.sin(th)
        # BORDER_WRAP tiles the textures, so the maps need no modulo.
        mx = (x / _TEX_M) + c * self._floor_fwd_t - s * self._floor_left_t
        my = (y / _TEX_M) + s * self._floor_fwd_t + c * self._floor_left_t
        floor = cv2.remap(self._floor_tex, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_WRAP)
        az = self._az_t + np.float32(th / (2 * math.pi) * self._wall_tex.shape[1])
        wall = cv2.remap(self._wall_tex, az, self._el_t, cv2.INTER_NEAREST, borderMode=cv2.BORDER_WRAP)
        np.copyto(wall, floor, where=self._use_floor3)
        img = wall.astype(np.float32)
        if ball is not None:
            self._draw_ball(img, pose, ball)
        noise = self._noise[self._noise_order[frame_index % len(self._noise_order)]]
        cv2.scaleAdd(img, float(lighting), noise, dst=img)
        out = cv2.convertScaleAbs(img)  # rounds and saturates to 0..255
        return np.asarray(out, dtype=np.uint8)

    def _draw_ball(
        self, img: npt.NDArray[np.float32], pose: tuple[float, float, float], ball: tuple[float, float]
    ) -> None:
        p = self.params
        # The outline's extents by the tangent-plane geometry of fuzzytrack.sim.camera, unclipped.
        r_m = p.ball_diameter_m / 2
        cam_x, cam_y, cam_z = ball_in_camera_frame(p, pose, ball)
        if cam_z <= r_m * 1.05:
            return
        f = p.focal_px
        den = cam_z * cam_z - r_m * r_m
        su = r_m * math.sqrt(cam_x**2 + den)
        sv = r_m * math.sqrt(cam_y**2 + den)
        u0 = f * (cam_x * cam_z - su) / den
        u1 = f * (cam_x * cam_z + su) / den
        v0 = f * (cam_y * cam_z - sv) / den
        v1 = f * (cam_y * cam_z + sv) / den
        cu, cv = 0.5 * (u0 + u1) + p.width_px / 2, 0.5 * (v0 + v1) + p.height_px / 2
        ru, rv = 0.5 * (u1 - u0), 0.5 * (v1 - v0)
        h, w = img.shape[:2]
        x0, x1 = max(0, int(cu - ru) - 1), min(w, int(cu + ru) + 2)
        y0, y1 = max(0, int(cv - rv) - 1), min(h, int(cv + rv * 1.6) + 2)
        if x0 >= x1 or y0 >= y1:
            return
        yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        nx = (xx + 0.5 - cu) / ru
        ny = (yy + 0.5 - cv) / rv
        rr = nx * nx + ny * ny
        # Contact shadow: a darker ellipse under the ball.
        sh = ((nx / 1.2) ** 2 + ((ny - 0.95) / 0.35) ** 2) < 1.0
        patch = img[y0:y1, x0:x1]
        patch[sh & (rr > 1.0)] *= 0.55
        inside = rr <= 1.0
        nz = np.sqrt(np.clip(1.0 - rr, 0.0, 1.0))
        light = np.array([-0.4, -0.6, 0.69])  # from upper left, toward the camera
        light /= np.linalg.norm(light)
        shade = 0.35 + 0.75 * np.clip(nx * light[0] + ny * light[1] + nz * light[2], 0.0, 1.0)
        colour = np.array(BALL_BGR, np.float32)
        patch[inside] = colour[None, :] * shade[inside][:, None]


def default_detector() -> Any:
    """``vision.FastDetector`` when this installation has it, else ``vision.PaperDetector``."""
    import vision

    for attr in ("FastDetector", "PaperDetector"):
        cls = getattr(vision, attr, None)
        if cls is not None:
            return cls()
    from vision.paper import PaperDetector

    return PaperDetector()


class VisionSensor:
    """A :class:`fuzzytrack.sim.camera.Sensor` that renders each frame and runs a real detector on it.

    Parameters
    ----------
    params : CameraParams
        Camera geometry (its noise and dropout fields are not used: the detector's
        errors are the measurement errors here).
    seed : int
        Seed of the scene textures and the sensor noise.
    detector : object, optional
        Anything with ``detect(image) -> vision.Detection`` (:func:`default_detector`).
    shake_deg : float
        Standard deviation of a seeded per-frame yaw error of the camera (0.15 degrees,
        about 1.5 px at the frame centre: a webcam on a moving robot vibrates).  The
        detector is insensitive to the seeded texture and sensor noise alone (the same
        detections for every seed), so without it the seed would not change the run.
    """

    def __init__(
        self, params: CameraParams, *, seed: int, detector: Any = None, shake_deg: float = 0.15
    ) -> None:
        self.renderer = SceneRenderer(params, seed=seed)
        self._shake = np.radians(shake_deg) * np.random.default_rng([seed, 5]).standard_normal(1 << 16)
        self.detector = detector if detector is not None else default_detector()
        self.detector_name = (
            f"vision-in-the-loop:{getattr(self.detector, 'name', type(self.detector).__name__)}"
        )
        if hasattr(self.detector, "reset"):
            self.detector.reset()
        self._memo: dict[int, tuple[float, float, float]] = {}

    def measure(
        self,
        k: int,
        pose: tuple[float, float, float],
        ball: tuple[float, float],
        visible: bool,
        lighting: float,
    ) -> tuple[float, float, float]:
        """Render frame ``k`` and detect; ``(found, x_offset_px, box_size_px)``."""
        hit = self._memo.get(k)
        if hit is not None:
            return hit
        shaken = (pose[0], pose[1], pose[2] + float(self._shake[k % len(self._shake)]))
        frame = self.renderer.render(shaken, ball if visible else None, lighting=lighting, frame_index=k)
        det = self.detector.detect(frame)
        if det.found and det.x_offset_px is not None and det.box_size_px is not None:
            out = (1.0, float(det.x_offset_px), float(det.box_size_px))
        else:
            out = (0.0, 0.0, 0.0)
        self._memo = {k: out}
        return out


def vision_sensor_for(scenario: Scenario, config: Any) -> VisionSensor | None:
    """The sensor of each run for :func:`fuzzytrack.analysis.compare.simulate_all`.

    Vision scenarios render; others get None.
    """
    if not scenario.vision:
        return None
    return VisionSensor(config.camera, seed=scenario.seed)
