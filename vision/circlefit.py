"""Circle geometry on the pixel grid: least-squares and inscribed circles, rims, disks.

The circle check (:mod:`vision.circle`) fits each cluster's circle with these; the box
growth (:mod:`vision.box`) uses the same disks.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from vision._cv import F32, U8, cv2

__all__ = [
    "NOTCH_DEPTH_PX",
    "ROUND_TOL",
    "disk_pixels",
    "fit_circle",
    "inscribed_circle",
    "rim_points",
    "rim_roundness",
    "squared_distance_grid",
    "trimmed_fit",
]


def fit_circle(points: npt.NDArray[np.float64]) -> tuple[float, float, float] | None:
    """Least-squares circle through 2-D points (Kasa's algebraic fit), or None if degenerate.

    Minimises ``sum((x^2 + y^2) + D x + E y + F)^2``.  In coordinates centred on the
    points' mean, ``(u, v)``, the centre ``(u_c, v_c)`` solves
    ``[[Suu, Suv], [Suv, Svv]] (u_c, v_c) = (S(u^3 + u v^2), S(v^3 + v u^2)) / 2`` and
    ``r^2 = u_c^2 + v_c^2 + (Suu + Svv) / n`` (Kasa 1976; the centred form as in
    Chernov, *Circular and Linear Regression*, 2010, sec. 5.1).

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        ``x, y`` pixel coordinates, ``N >= 3``.

    Returns
    -------
    tuple of float or None
        ``(cx, cy, r)``.
    """
    if len(points) < 3:
        return None
    n = len(points)
    mx, my = (float(c) for c in points.sum(axis=0) / n)
    u, v = points[:, 0] - mx, points[:, 1] - my  # centred: the normal equations lose their constant term
    suu, svv, suv = float(u @ u), float(v @ v), float(u @ v)
    uu, vv = u * u, v * v
    bu = 0.5 * float(u @ (uu + vv))
    bv = 0.5 * float(v @ (uu + vv))
    det = suu * svv - suv * suv
    if not math.isfinite(det) or abs(det) <= 1e-12 * max(1.0, suu * svv):
        return None  # collinear points
    uc = (bu * svv - bv * suv) / det
    vc = (bv * suu - bu * suv) / det
    r2 = uc * uc + vc * vc + (suu + svv) / n
    if not math.isfinite(r2) or r2 <= 0.0:
        return None
    return mx + uc, my + vc, math.sqrt(r2)


def squared_distance_grid(shape: tuple[int, int], cx: float, cy: float) -> F32:
    """Squared distance of every pixel of a ``shape`` window from ``(cx, cy)``."""
    ys = (np.arange(shape[0], dtype=np.float32) - np.float32(cy)) ** 2
    xs = (np.arange(shape[1], dtype=np.float32) - np.float32(cx)) ** 2
    out: F32 = ys[:, None] + xs[None, :]
    return out


def disk_pixels(d2: F32, r: float) -> U8:
    """255 on the pixels whose centre lies within ``r`` of the point ``d2`` measures from."""
    return cv2.compare(d2, float(r * r), cv2.CMP_LE)


def inscribed_circle(filled: U8, pad: tuple[int, int, int, int]) -> tuple[float, float, float]:
    """Largest circle inside a filled cluster: the maximum of its distance transform.

    ``pad`` = (top, bottom, left, right) pixels to add beyond the sides that lie on the
    frame edge; they are set to cluster so that the frame edge is not taken as the
    cluster's boundary (a ball cut by the edge keeps its radius).  The maximum is looked
    for inside the frame only.
    """
    top, bottom, left, right = pad
    src = cv2.copyMakeBorder(filled, top, bottom, left, right, cv2.BORDER_CONSTANT, value=255)
    src = cv2.copyMakeBorder(src, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0)
    dist = cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_5)
    h, w = filled.shape
    inner = dist[top + 1 : top + 1 + h, left + 1 : left + 1 + w]
    inner = np.where(filled > 0, inner, 0.0).astype(np.float32)
    _, rmax, _, loc = cv2.minMaxLoc(inner)
    return float(loc[0]), float(loc[1]), float(rmax)


#: Concavities of a cluster's outline shallower than this (pixels) still count as rim.
NOTCH_DEPTH_PX = 1.5


def rim_points(
    contour: npt.NDArray[np.int32], fx0: int, fy0: int, fw: int, fh: int
) -> npt.NDArray[np.float64]:
    """Outline points of a cluster that lie on its convex hull, minus those on the frame border.

    A ball is convex: its rim is where the outline meets the hull.  Concave notches --
    the white seam, printed letters, an over-exposed highlight, fingers in front of it --
    are the outline's convexity defects; the points inside a defect deeper than
    ``NOTCH_DEPTH_PX`` are left out of the circle fit.
    """
    pts_i = contour.reshape(-1, 2)
    n = len(pts_i)
    keep = np.ones(n, dtype=bool)
    if n >= 4:
        hull = cv2.convexHull(contour, returnPoints=False, clockwise=False)
        if hull is not None and len(hull) >= 3:
            hull = np.sort(hull.reshape(-1))
            try:
                defects = cv2.convexityDefects(contour, hull.reshape(-1, 1))
            except cv2.error:  # self-intersecting outline (a one-pixel-wide spur): keep all points
                defects = None
            if defects is not None:
                d = defects.reshape(-1, 4)
                for start, end in d[d[:, 3] > NOTCH_DEPTH_PX * 256.0][:, :2]:
                    if start < end:
                        keep[start + 1 : end] = False
                    else:  # the defect wraps past the contour's first point
                        keep[start + 1 :] = False
                        keep[:end] = False
    pts = pts_i[keep].astype(np.float64)
    gx, gy = pts[:, 0] + fx0, pts[:, 1] + fy0
    inside = (gx > 0) & (gx < fw - 1) & (gy > 0) & (gy < fh - 1)
    out: npt.NDArray[np.float64] = pts[inside]
    return out


def trimmed_fit(pts: npt.NDArray[np.float64], rounds: int = 2) -> tuple[float, float, float] | None:
    """Least-squares circle, refitted ``rounds`` times to the points within 15 % of the radius."""
    fit = fit_circle(pts)
    for _ in range(rounds):
        if fit is None:
            return None
        d = np.abs(np.hypot(pts[:, 0] - fit[0], pts[:, 1] - fit[1]) - fit[2])
        near = d < max(1.5, 0.15 * fit[2])
        if near.sum() < 8 or near.all():
            break
        pts = pts[near]
        fit = fit_circle(pts)
    return fit


#: Rim points within this fraction of the radius (at least 1.5 px) of a circle lie on it.
ROUND_TOL = 0.10


def rim_roundness(rim: npt.NDArray[np.float64], cx: float, cy: float, r: float) -> float:
    """Fraction of rim points within ``max(1.5, 0.1 r)`` pixels of the circle (1 when there is no rim)."""
    if len(rim) == 0:
        return 1.0
    d = np.abs(np.hypot(rim[:, 0] - cx, rim[:, 1] - cy) - r)
    return float(np.count_nonzero(d <= max(1.5, ROUND_TOL * r))) / len(rim)
