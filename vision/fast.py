"""A fast ball tracker with the paper detector's output and quality.

Two ideas make it fast:

* **Track**: after a detection, the next frame is searched only in a square region
  around where the ball should be (its last centre plus its last frame-to-frame
  motion), ``roi_radii`` radii (at least ``roi_min_px`` pixels) plus the last motion
  from that centre, at full resolution.
  A ball whose radius stays above ``1.5 * min_radius_px`` when shrunk is tracked in
  the window shrunk by ``downscale`` (area averaging): a quarter of the pixels.
* **Search coarse, confirm fine**: when there is no track (first frame, ball lost), the
  whole frame is searched at ``1 / downscale`` of its size (``cv2.resize`` with area
  averaging keeps colours), and the best few candidates are confirmed at full
  resolution in a region around each (once more in a region twice as wide when the
  full-resolution ball reaches the first region's side).

Both searches run the same stage functions as :class:`vision.PaperDetector`, so the
detection (centre of gravity, box, radius) is the paper pipeline's at full resolution.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from vision._cv import cv2
from vision.circle import CircleCandidate
from vision.detection import Detection
from vision.detector import check_frame
from vision.paper import candidate_detection, run_stages
from vision.params import PaperParams

__all__ = ["FastDetector"]


class FastDetector:
    """Region-of-interest tracking plus a downscaled full-frame search; stateful.

    Parameters
    ----------
    params : PaperParams, keyword-only
        The pipeline's thresholds and sizes (full-resolution pixels).
    downscale : int, keyword-only
        Shrink factor of the full-frame search (1 searches at full size).
    roi_radii : float, keyword-only
        Half-side of the tracking window in ball radii (plus the last motion in pixels).
    roi_min_px : int, keyword-only
        Least half-side of the tracking window in pixels (before the motion is added).
    confirm : int, keyword-only
        How many coarse candidates to confirm at full resolution.
    """

    name = "fast"

    def __init__(
        self,
        *,
        params: PaperParams | None = None,
        downscale: int = 2,
        roi_radii: float = 2.0,
        roi_min_px: int = 32,
        confirm: int = 3,
    ) -> None:
        if downscale < 1:
            raise ValueError(f"FastDetector: downscale must be >= 1, got {downscale}")
        if roi_radii < 1.5 or roi_min_px < 8 or confirm < 1:
            raise ValueError(
                f"FastDetector: need roi_radii >= 1.5, roi_min_px >= 8, confirm >= 1; "
                f"got {roi_radii}, {roi_min_px}, {confirm}"
            )
        self.params = params if params is not None else PaperParams()
        self.downscale = downscale
        self.roi_radii = roi_radii
        self.roi_min_px = roi_min_px
        self.confirm = confirm
        self._coarse = self.params.scaled(1.0 / downscale)
        self._track: tuple[float, float, float] | None = None
        self._velocity = (0.0, 0.0)
        self._frame_size: tuple[int, int] | None = None
        # Whether the last window's ball reached the window's side (see _in_window).
        self._touched = False

    def reset(self) -> None:
        """Forget the track: the next frame is searched whole."""
        self._track = None
        self._velocity = (0.0, 0.0)
        self._frame_size = None

    @property
    def tracking(self) -> bool:
        """True when the next frame will first be searched around the last ball."""
        return self._track is not None

    def _in_window(
        self,
        frame: npt.NDArray[np.uint8],
        cx: float,
        cy: float,
        half: float,
        *,
        quick: bool,
        shrink: int = 1,
    ) -> CircleCandidate | None:
        h, w = frame.shape[:2]
        f = shrink
        self._touched = False
        # Window corners on multiples of the shrink factor, so that pixel (i, j) of the
        # shrunk window covers full-resolution pixels f*i .. f*i + f - 1.
        x0, y0 = max(0, math.floor(cx - half)) // f * f, max(0, math.floor(cy - half)) // f * f
        x1, y1 = min(w, math.ceil(cx + half) + 1), min(h, math.ceil(cy + half) + 1)
        x1, y1 = x0 + (x1 - x0) // f * f, y0 + (y1 - y0) // f * f
        if x1 - x0 < 3 * f or y1 - y0 < 3 * f:
            return None
        roi = frame[y0:y1, x0:x1]
        if f == 1:
            st = run_stages(roi, self.params, offset=(x0, y0), frame_size=(w, h), quick=quick)
            chosen = st.chosen
        else:
            small = cv2.resize(roi, ((x1 - x0) // f, (y1 - y0) // f), interpolation=cv2.INTER_AREA)
            fsize = (w // f, h // f)
            st = run_stages(small, self._coarse, offset=(x0 // f, y0 // f), frame_size=fsize, quick=quick)
            chosen = None if st.chosen is None else _enlarge(st.chosen, f)
        if chosen is None:
            return None
        # A ball reaching the window's side (not the frame's) may be cut by the window:
        # the full-frame result could differ, so let the caller look wider.
        bx, by, bw, bh = chosen.bbox
        touches = (
            (bx <= x0 and x0 > 0)
            or (by <= y0 and y0 > 0)
            or (bx + bw >= x1 and x1 < w)
            or (by + bh >= y1 and y1 < h)
        )
        self._touched = touches
        return None if touches else chosen

    def _window_half(self, r: float) -> float:
        return max(float(self.roi_min_px), self.roi_radii * r)

    def detect(self, image: npt.NDArray[np.uint8]) -> Detection:
        """Find the ball in one ``(H, W, 3)`` uint8 BGR frame, using and updating the track."""
        frame = check_frame(image)
        h, w = frame.shape[:2]
        if self._frame_size != (w, h):
            self._track = None
            self._frame_size = (w, h)
        found: CircleCandidate | None = None
        if self._track is not None:
            cx, cy, r = self._track
            vx, vy = self._velocity
            # Constant-velocity prediction; the window grows with the speed, so a ball that
            # moves faster than predicted still lands inside it.
            half = self._window_half(r) + math.hypot(vx, vy)
            # A ball large enough to stay above the least radius when shrunk is tracked
            # at 1 / downscale of the resolution: a quarter of the pixels to look at.
            shrink = self.downscale if r / self.downscale >= 1.5 * self.params.min_radius_px else 1
            found = self._in_window(frame, cx + vx, cy + vy, half, quick=True, shrink=shrink)
        if found is None:
            found = self._search(frame)
            self._velocity = (0.0, 0.0)
        elif self._track is not None:
            self._velocity = (found.cx_px - self._track[0], found.cy_px - self._track[1])
        self._track = None if found is None else (found.cx_px, found.cy_px, found.radius_px)
        return candidate_detection(found, w, h)

    def _search(self, frame: npt.NDArray[np.uint8]) -> CircleCandidate | None:
        h, w = frame.shape[:2]
        f = self.downscale
        if f == 1 or min(h, w) < 16 * f:
            return run_stages(frame, self.params, frame_size=(w, h)).chosen
        small = cv2.resize(frame, (w // f, h // f), interpolation=cv2.INTER_AREA)
        sx, sy = w / (w // f), h / (h // f)
        st = run_stages(small, self._coarse)
        # The best few coarse clusters, passed or not (shrinking blurs a small ball's rim
        # and can cost it the circle check), are checked again at full resolution; the
        # best-scoring confirmation is the ball, as in the paper's detector.
        best: CircleCandidate | None = None
        for cand in st.candidates[: self.confirm]:
            cx, cy = (cand.circle_x_px + 0.5) * sx - 0.5, (cand.circle_y_px + 0.5) * sy - 0.5
            r = cand.radius_px * sx
            half = max(float(self.roi_min_px), 1.6 * r + 8)
            got = self._in_window(frame, cx, cy, half, quick=False)
            if got is None and self._touched:
                # The full-resolution ball (its grown box, or a cluster it joins) is larger
                # than the coarse one and was cut by the window: look once in one twice as wide.
                got = self._in_window(frame, cx, cy, 2.0 * half, quick=False)
            if got is not None and (best is None or got.score > best.score):
                best = got
        return best

    def __repr__(self) -> str:
        return (
            f"FastDetector(downscale={self.downscale}, roi_radii={self.roi_radii}, "
            f"roi_min_px={self.roi_min_px}, confirm={self.confirm}, params={self.params})"
        )


def _enlarge(c: CircleCandidate, f: int) -> CircleCandidate:
    """A candidate found in an image shrunk by ``f``, in full-resolution pixels.

    A shrunk pixel index ``i`` covers full-resolution pixels ``f i .. f i + f - 1``,
    whose centre is ``f i + (f - 1) / 2``; lengths scale by ``f``.
    """
    off = (f - 1) / 2.0
    bx, by, bw, bh = c.bbox
    return dataclasses.replace(
        c,
        area_px=c.area_px * f * f,
        cx_px=c.cx_px * f + off,
        cy_px=c.cy_px * f + off,
        bbox=(bx * f, by * f, bw * f, bh * f),
        circle_x_px=c.circle_x_px * f + off,
        circle_y_px=c.circle_y_px * f + off,
        radius_px=c.radius_px * f,
    )
