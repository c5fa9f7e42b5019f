"""Stage 7 of the paper pipeline: the ball's centre of gravity and its box.

:func:`centre_of_gravity` is the paper's eq. (2); :func:`grown_box` grows the chosen
ball's box over its shaded side (no counterpart in the paper).  See :mod:`vision.paper`.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import numpy.typing as npt

from vision._cv import U8, cv2
from vision.circle import CircleCandidate
from vision.circlefit import disk_pixels, squared_distance_grid
from vision.params import PaperParams

__all__ = ["BoxXYWH", "centre_of_gravity", "grown_box"]

#: A box ``(x, y, w, h)`` in frame pixels.
BoxXYWH = tuple[int, int, int, int]


def centre_of_gravity(mask: U8) -> tuple[float, float] | None:
    """Centre of gravity ``(X, Y) = (sum(x_n) / n, sum(y_n) / n)`` of a mask's pixels (paper eq. 2).

    Parameters
    ----------
    mask : ndarray, shape (H, W), uint8
        Non-zero on the object's pixels.

    Returns
    -------
    tuple of float or None
        ``(X, Y)`` in pixels, None for an empty mask.
    """
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return None
    return float(xs.mean()), float(ys.mean())


#: A ball whose colour covers at least this fraction of its circle (``fill``) has no
#: shaded side: :func:`grown_box` leaves its box as it is.
_SPANNED = 0.9

#: 3x3 structuring element of the opening in :func:`grown_box`.
_SQUARE3 = np.ones((3, 3), np.uint8)


@functools.lru_cache(maxsize=16)
def _grow_tests(t: float, lo: float, hi: float, min_value: int) -> npt.NDArray[np.float32]:
    """The tests of :func:`grown_box` as rows of an affine map of ``(B, G, R, 1)``, each ``>= 0``."""
    out = np.array(
        [
            [-1.0 - t, 2.0 - t, -1.0 - t, -t],  # 2G - R - B >= t (R + G + B + 1)
            [-lo, 1.0 - lo, -1.0 - lo, -lo],  # G - R >= lo (R + G + B + 1)
            [hi, hi - 1.0, hi + 1.0, hi],  # G - R <= hi (R + G + B + 1)
            [0.0, 1.0, 0.0, -0.5 * min_value],  # G >= min_value / 2
        ],
        dtype=np.float32,
    )
    out.flags.writeable = False
    return out


def grown_box(
    image: U8, cand: CircleCandidate, *, params: PaperParams, offset: tuple[int, int] = (0, 0)
) -> BoxXYWH:
    """The chosen ball's box grown over its shaded side (``(x, y, w, h)``, frame pixels).

    The lit side of a ball makes the hysteresis mask; its shaded side keeps the felt's
    hue but falls below ``emphasis_low``, so the box of the coloured pixels stops where
    the shadow starts.  The box is grown over the pixels that have the ball's hue
    (``min_green_red <= (G - R) / (R + G + B) <= max_green_red``), ``E >= grow_emphasis``
    and ``G >= min_value / 2``, lie within ``grow_radii`` radii of the circle's centre
    and are 8-connected (after a 3x3 opening) to pixels inside the box.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR pixels the candidate was found in (a frame or a region of one).
    cand : CircleCandidate
        The chosen candidate (frame coordinates).
    params : PaperParams, keyword-only
        ``grow_emphasis`` (0: the box is returned as it is), ``grow_radii`` and the hue window.
    offset : tuple of int, keyword-only
        ``(x, y)`` of ``image``'s corner in the frame.
    """
    bx, by, bw, bh = cand.bbox
    if params.grow_emphasis <= 0.0 or cand.fill >= _SPANNED:
        return cand.bbox  # no growth asked for, or the colour covers the circle: no shaded side
    ox, oy = offset
    h, w = image.shape[:2]
    cx, cy, span = cand.circle_x_px - ox, cand.circle_y_px - oy, params.grow_radii * cand.radius_px
    x0, y0 = max(0, math.floor(cx - span)), max(0, math.floor(cy - span))
    x1, y1 = min(w, math.ceil(cx + span) + 1), min(h, math.ceil(cy + span) + 1)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return cand.bbox
    tests = _grow_tests(params.grow_emphasis, params.min_green_red, params.max_green_red, params.min_value)
    lin = cv2.transform(image[y0:y1, x0:x1].astype(np.float32), tests)
    mask = cv2.inRange(lin, (0.0, 0.0, 0.0, 0.0), (1e9, 1e9, 1e9, 1e9))
    mask = cv2.bitwise_and(mask, disk_pixels(squared_distance_grid(mask.shape, cx - x0, cy - y0), span))
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _SQUARE3)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8, ltype=cv2.CV_32S)
    lx0, ly0 = max(0, bx - ox - x0), max(0, by - oy - y0)
    inside = labels[ly0 : max(ly0, by - oy - y0 + bh), lx0 : max(lx0, bx - ox - x0 + bw)]
    ids = np.flatnonzero(np.bincount(inside.ravel(), minlength=n)[1:]) + 1
    if len(ids) == 0:
        return cand.bbox
    sx, sy, sw, sh = (stats[ids, k] for k in range(4))
    gx0, gy0 = min(bx, int(sx.min()) + x0 + ox), min(by, int(sy.min()) + y0 + oy)
    gx1, gy1 = max(bx + bw, int((sx + sw).max()) + x0 + ox), max(by + bh, int((sy + sh).max()) + y0 + oy)
    return (gx0, gy0, gx1 - gx0, gy1 - gy0)
