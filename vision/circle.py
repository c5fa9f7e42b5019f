"""Stages 5-6 of the paper pipeline: point clusters, their circles and the circle check.

Each cluster of the colour mask (:func:`point_clusters`) gets its best circle, the
measures of that circle (:class:`CircleCandidate`) and the ball model's log-odds
(:func:`circle_check`); a ball washed out to white by sunlight is looked for among the
clusters of over-exposed pixels (:func:`washed_out_candidates`).  See
:mod:`vision.paper` for the whole pipeline.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from vision._cv import U8, cv2
from vision.circlefit import (
    disk_pixels,
    inscribed_circle,
    rim_points,
    rim_roundness,
    squared_distance_grid,
    trimmed_fit,
)
from vision.colour import CLIP_LEVEL, mean_filter, overexposed
from vision.evidence import feature_vector
from vision.params import PaperParams

__all__ = ["CircleCandidate", "circle_check", "point_clusters", "washed_out_candidates"]


@dataclass(frozen=True, slots=True)
class CircleCandidate:
    """One cluster and the circle found in it (frame pixel coordinates).

    Parameters
    ----------
    index : int
        The cluster's position in the :func:`point_clusters` list.
    area_px : int
        Pixels of the ball: the ball-coloured pixels (this hole-filled cluster and any
        other in the mask) inside its circle grown by 10 %, with the over-exposed pixels there.
    cx_px, cy_px : float
        Centre of gravity of those pixels (eq. 2).
    bbox : tuple of int
        ``(x, y, w, h)`` of those pixels.
    circle_x_px, circle_y_px, radius_px : float
        The fitted circle.
    fill : float
        Fraction of the disk (inside the frame, over-exposed pixels left out) covered by
        ball colour: this cluster, or another one when a seam splits the ball.
    edge : float
        Fraction of a ring just outside the circle (1.15 to 1.35 radii, inside the frame,
        over-exposed pixels left out) that is *not* ball colour: 1 for a ball that stands
        clear of its surroundings.
    visible : float
        Fraction of the disk inside the frame.
    green_red : float
        ``(G - R) / (R + G + B)`` of the ball's mean colour: about 0 for a yellow-green
        tennis ball, negative for yellow, orange and skin, large for leaf or pure green.
    emphasis : float
        ``E`` of the ball's mean colour.
    roundness : float
        Fraction of the cluster's rim (its outline on the convex hull, off the frame
        border) within ``max(1.5 px, 10 %)`` of the circle: 1 for a round outline, about
        0.6 for a ball half hidden behind a straight edge, less for a square.
    colour_spread : float
        Standard deviation of the chromaticity ``((G - R), (G - B)) / (R + G + B + 1)``
        over every pixel within 0.8 radii of the centre, ``sqrt(var_1 + var_2)``: small
        for a ball's uniform felt, large where the disk holds bits of other things.
    rim_contrast : float
        How far the chromaticity of the surroundings lies from the ball's, where it lies
        farthest: the ring of :attr:`edge` (1.15 to 1.35 radii, sampled about once a
        pixel on the circles at 1.2 and 1.3 radii) in eight sectors, each sector's mean
        colour taken as chromaticity ``((G - R), (G - B)) / (R + G + B)``, dark pixels
        included, over-exposed ones left out; the largest distance from the
        chromaticity of the ball's mean colour.  A ball is an object: on some side at least
        its outline is a change of surface, hence of chromaticity, whatever the light
        (scaling the light scales all three channels and leaves chromaticity alone).  A dim
        patch of a dim surface, cut out of it only because its surroundings fall below
        :attr:`PaperParams.min_value`, has the surroundings' own colour on every side
        (about 0.02; the shared photos' balls 0.05..0.77, the simulator's ball in 30 %
        light 0.38).  1 when no sector is in the image (nothing to compare with).
    texture : float
        Mean absolute 4-neighbour Laplacian of the brightness ``S = R + G + B`` over the
        same disk, over ``mean(S) + 3`` (the Laplacian of ``(R + G + B) / 3`` over its
        mean plus one): fine detail relative to the light.  Felt in a lit photo sits in
        a window (0.012..0.15, 5th..95th percentile over the shared photos' balls); a
        flat cap, paint or a solid print is below it, a halftone print, grass or foliage
        above it.
    washed : bool
        Found by the washed-out search (:func:`washed_out_candidates`).
    log_odds : float
        The ball model's log-odds of all the measures (:mod:`vision.evidence`).
    passed : bool
        True when the radius is in range, at least half the disk is in the frame and
        ``log_odds`` reaches the threshold (:attr:`PaperParams.log_odds_threshold`).
    """

    index: int
    area_px: int
    cx_px: float
    cy_px: float
    bbox: tuple[int, int, int, int]
    circle_x_px: float
    circle_y_px: float
    radius_px: float
    fill: float
    edge: float
    visible: float
    green_red: float
    emphasis: float
    roundness: float
    colour_spread: float = 0.0
    texture: float = 0.0
    rim_contrast: float = 0.0
    washed: bool = False
    log_odds: float = -math.inf
    passed: bool = field(default=False)

    @property
    def circularity(self) -> float:
        """``fill * edge``: a solid disk with a clear rim is 1."""
        return self.fill * self.edge

    def features(self, pixel_scale: float = 1.0) -> npt.NDArray[np.float64]:
        """The ball model's inputs (:func:`vision.evidence.feature_vector`); radius times ``pixel_scale``."""
        return feature_vector(
            fill=self.fill,
            edge=self.edge,
            roundness=self.roundness,
            visible=self.visible,
            green_red=self.green_red,
            emphasis=self.emphasis,
            radius_px=self.radius_px * pixel_scale,
            washed=self.washed,
            colour_spread=self.colour_spread,
            texture=self.texture,
            rim_contrast=self.rim_contrast,
        )

    @property
    def score(self) -> float:
        """How much evidence there is for a ball: its :attr:`log_odds`.

        The passed candidate with the highest score is the ball.
        """
        return self.log_odds


def point_clusters(mask: U8) -> list[npt.NDArray[np.int32]]:
    """The clusters of a binary mask: the outer outline of each 8-connected region.

    A region's holes (the ball's seam, printed letters) belong to it: the circle check
    works on the filled outline.

    Returns
    -------
    list of ndarray, shape (N, 1, 2), int32
        One outline per cluster, ``x, y`` pixel coordinates.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return list(contours)


def _circle_measures(
    filled: U8, mask: U8, unknown: U8, cx: float, cy: float, r: float
) -> tuple[float, float, float]:
    """``fill``, ``edge`` and ``visible`` of a circle over a cluster's window (see CircleCandidate).

    Over-exposed pixels (``unknown``) carry no colour: they count neither for nor against.
    """
    d2 = squared_distance_grid(filled.shape, cx, cy)
    disk = disk_pixels(d2, r)
    disk_px = cv2.countNonZero(disk)
    if disk_px == 0:
        return 0.0, 0.0, 0.0
    covered = cv2.countNonZero(cv2.bitwise_and(disk, filled))
    blind = cv2.countNonZero(cv2.bitwise_and(disk, cv2.bitwise_and(unknown, cv2.bitwise_not(filled))))
    fill = covered / max(1, disk_px - blind)
    ring = cv2.subtract(disk_pixels(d2, 1.35 * r), disk_pixels(d2, 1.15 * r))
    ring_known = cv2.countNonZero(cv2.bitwise_and(ring, cv2.bitwise_not(unknown)))
    coloured = cv2.countNonZero(cv2.bitwise_and(ring, mask))
    # A ring that is mostly outside the frame or over-exposed says nothing against the ball.
    edge = 1.0 - coloured / ring_known if ring_known >= 0.25 * max(1, cv2.countNonZero(ring)) else 1.0
    # The window is cut only by the frame edge, so the disk pixels present are those in the frame.
    visible = min(1.0, disk_px / (math.pi * r * r))
    return fill, max(0.0, edge), visible


#: Least ``fill`` of a cluster worth measuring: what sets the smallest cluster area looked at.
_LEAST_COVER = 0.3

#: BGR weights of ``G - R``, ``G - B`` and ``R + G + B`` (the chromaticity numerators and the sum).
_CHROMA = np.array([[0.0, 1.0, -1.0], [-1.0, 1.0, 0.0], [1.0, 1.0, 1.0]], dtype=np.float32)


#: Colour spread and texture of a disk with no pixel in the image: values no ball has.
_NO_DISK = (0.5, 1.0)


def _disk_detail(image: U8, cx: float, cy: float, r: float) -> tuple[float, float]:
    """Colour spread and texture over the disk of ``0.8 r`` (see :class:`CircleCandidate`).

    ``image`` coordinates; the disk is clipped to the image.  The window reaches one
    pixel past the disk so that every disk pixel's Laplacian sees its four neighbours.
    """
    h, w = image.shape[:2]
    ri = 0.8 * r
    x0, y0 = max(0, math.floor(cx - ri) - 1), max(0, math.floor(cy - ri) - 1)
    x1, y1 = min(w, math.ceil(cx + ri) + 2), min(h, math.ceil(cy + ri) + 2)
    if x1 <= x0 or y1 <= y0:
        return _NO_DISK
    disk = disk_pixels(squared_distance_grid((y1 - y0, x1 - x0), cx - x0, cy - y0), ri)
    if cv2.countNonZero(disk) == 0:
        return _NO_DISK
    planes = cv2.transform(image[y0:y1, x0:x1].astype(np.float32), _CHROMA)
    total = planes[:, :, 2]
    chroma = planes[:, :, :2] / (planes[:, :, 2:3] + 1.0)
    _, std = cv2.meanStdDev(chroma, mask=disk)
    spread = math.sqrt(float(std[0, 0]) ** 2 + float(std[1, 0]) ** 2)
    # ksize=1: the 4-neighbour kernel [[0, 1, 0], [1, -4, 1], [0, 1, 0]].
    lap = cv2.Laplacian(total, cv2.CV_32F, ksize=1)
    detail = cv2.mean(cv2.absdiff(lap, 0.0), mask=disk)[0]
    texture = detail / (cv2.mean(total, mask=disk)[0] + 3.0)
    return spread, float(texture)


#: Rim contrast of a circle whose ring has no sector in the image: no evidence against it.
_NO_RING = 1.0
#: Ring sectors of :func:`_rim_contrast` and the least fraction of a sector's samples that
#: must be in the image and not over-exposed for its colour to count.
_RIM_SECTORS = 8
_RIM_LEAST_SEEN = 0.25
#: The ring of :attr:`CircleCandidate.edge` (1.15 to 1.35 radii) is sampled on the circles
#: through the middles of its two halves, about one sample per pixel of arc.
_RIM_RADII = (1.2, 1.3)


@functools.lru_cache(maxsize=512)
def _rim_samples(
    per_sector: int,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.intp]]:
    """Offsets (x, y) per unit radius of the ring samples, ``per_sector`` per sector and circle,
    and each sample's sector (read-only: shared by every call)."""
    m = per_sector * _RIM_SECTORS
    theta = (np.arange(m) + 0.5) * (2.0 * math.pi / m)
    radii = np.array(_RIM_RADII)[:, None]
    out = (
        (radii * np.cos(theta)).ravel(),
        (radii * np.sin(theta)).ravel(),
        np.tile(np.arange(m, dtype=np.intp) // per_sector, len(_RIM_RADII)),
    )
    for a in out:
        a.flags.writeable = False
    return out


def _rim_contrast(image: U8, cx: float, cy: float, r: float, ball_bgr: tuple[float, float, float]) -> float:
    """Largest chromaticity distance between the ball's mean colour and a ring sector's (see
    :class:`CircleCandidate`); ``image`` coordinates, the ring clipped to the image."""
    h, w = image.shape[:2]
    per_sector = max(2, math.ceil(2.0 * math.pi * _RIM_RADII[-1] * r / _RIM_SECTORS))
    ox, oy, sector = _rim_samples(per_sector)
    xs = np.rint(cx + r * ox).astype(np.intp)
    ys = np.rint(cy + r * oy).astype(np.intp)
    ro = _RIM_RADII[-1] * r
    px = None
    if cx - ro >= 0.5 and cy - ro >= 0.5 and cx + ro < w - 0.5 and cy + ro < h - 0.5:
        px = image[ys, xs]  # every sample in the image: the common case, without masks
        if int(px.max()) >= CLIP_LEVEL:
            px = None
    if px is not None:
        # Samples come sector by sector on each circle: (circles, sectors, per sector, BGR).
        sums = px.reshape(len(_RIM_RADII), _RIM_SECTORS, per_sector, 3).sum(axis=(0, 2), dtype=np.float64)
        b, g, rr = sums[:, 0], sums[:, 1], sums[:, 2]
        n = np.full(_RIM_SECTORS, float(len(_RIM_RADII) * per_sector))
    else:
        keep = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
        xs, ys, idx = xs[keep], ys[keep], sector[keep]
        chans = [image[ys, xs, k] for k in range(3)]
        seen = np.maximum(np.maximum(chans[0], chans[1]), chans[2]) < CLIP_LEVEL
        idx = idx[seen]
        counts = np.bincount(idx, minlength=_RIM_SECTORS)
        ok = counts >= _RIM_LEAST_SEEN * len(_RIM_RADII) * per_sector
        if not ok.any():
            return _NO_RING
        b, g, rr = (np.bincount(idx, weights=c[seen], minlength=_RIM_SECTORS)[ok] for c in chans)
        n = counts[ok]
    total = b + g + rr + n  # + 1 per pixel, as for the ball's mean colour
    bb, bg, br = ball_bgr
    ball_total = bb + bg + br + 1.0
    d_gr = (g - rr) / total - (bg - br) / ball_total
    d_gb = (g - b) / total - (bg - bb) / ball_total
    return float(np.sqrt(d_gr * d_gr + d_gb * d_gb).max())


def circle_check(
    clusters: list[npt.NDArray[np.int32]],
    image: U8,
    mask: U8,
    *,
    params: PaperParams,
    offset: tuple[int, int] = (0, 0),
    frame_size: tuple[int, int] | None = None,
    quick: bool = False,
    washed: bool = False,
) -> list[CircleCandidate]:
    """Find the circle in every cluster that could hold a ball, and check it.

    For each cluster: fill its holes (the ball's white seam), take its largest
    inscribed circle (distance transform) and two least-squares circles through its rim
    (the outline points on its convex hull, all of them and those near the inscribed
    circle; points on the frame border are left out so that a ball cut by the edge
    fits its own circle).  The circle with the best ``fill * edge`` stands for the
    cluster (see :class:`CircleCandidate`).

    Parameters
    ----------
    clusters : list of ndarray
        Outlines from :func:`point_clusters` (coordinates in ``image``).
    image : ndarray, shape (H, W, 3), uint8
        The BGR pixels the mask was made from (for each ball's mean colour).
    mask : ndarray, shape (H, W), uint8
        The binary image the clusters came from (for the ring outside each circle).
    params : PaperParams, keyword-only
        Radius range, circularity and colour limits.
    offset : tuple of int, keyword-only
        ``(x, y)`` of ``image``'s top-left corner in the frame (a region of interest).
    frame_size : tuple of int, keyword-only
        ``(width, height)`` of the whole frame; defaults to ``image``'s size.
    quick : bool, keyword-only
        Try only the rim circle (the inscribed circle only when the rim gives none): for
        the fast tracker, which looks again where a ball was already confirmed.
    washed : bool, keyword-only
        The clusters are over-exposed pixels (:func:`washed_out_candidates`).

    Returns
    -------
    list of CircleCandidate
        Every examined cluster, passed ones first, then by score.
    """
    height, width = mask.shape
    fw, fh = frame_size if frame_size is not None else (width, height)
    ox, oy = offset
    min_r, max_r = params.min_radius_px, params.max_radius_px
    # A disk of radius r with at least half of it in the frame keeps >= pi r^2 / 2 pixels.
    min_area = 0.5 * math.pi * min_r**2 * _LEAST_COVER
    model = params.ball_model
    threshold = params.log_odds_threshold
    out: list[CircleCandidate] = []

    def check(k: int, contour: npt.NDArray[np.int32]) -> CircleCandidate | None:
        x, y, w, h = cv2.boundingRect(contour)
        if w * h < min_area or cv2.contourArea(contour) < 0.5 * min_area:
            return None
        # Window around the cluster, wide enough for the ring outside its circle.
        margin = int(0.4 * max(w, h)) + 3
        wx0, wy0 = max(0, x - margin), max(0, y - margin)
        wx1, wy1 = min(width, x + w + margin), min(height, y + h + margin)
        local = contour - np.array([wx0, wy0], dtype=np.int32)
        filled = np.zeros((wy1 - wy0, wx1 - wx0), dtype=np.uint8)
        cv2.drawContours(filled, [local], -1, 255, thickness=cv2.FILLED)
        # Frame coordinates of the window's corner, and which of its sides lie on the frame edge.
        fx0, fy0 = wx0 + ox, wy0 + oy
        big = max(w, h)
        pad = (
            big if fy0 == 0 else 0,
            big if fy0 + (wy1 - wy0) >= fh else 0,
            big if fx0 == 0 else 0,
            big if fx0 + (wx1 - wx0) >= fw else 0,
        )
        rim = rim_points(local, fx0, fy0, fw, fh)
        whole = trimmed_fit(rim, rounds=1 if quick else 2) if len(rim) >= 8 else None
        if whole is not None and whole[2] > 2.0 * max_r:
            whole = None
        if quick and whole is not None:
            circles = [whole]
        else:
            circles = [inscribed_circle(filled, pad)]
            cx0, cy0, r0 = circles[0]
            if r0 < 0.5 * min_r:
                return None
            if whole is not None:
                circles.append(whole)
            if len(rim) >= 8:
                # The rim near the inscribed circle: the ball when it touches something of its colour.
                d = np.hypot(rim[:, 0] - cx0, rim[:, 1] - cy0)
                near = rim[(d > 0.8 * r0) & (d < 1.5 * r0 + 2.0)]
                part = trimmed_fit(near) if len(near) >= 8 else None
                if part is not None and part[2] <= 2.0 * max_r:
                    circles.append(part)
        win_mask = mask[wy0:wy1, wx0:wx1]
        win_unknown = overexposed(image[wy0:wy1, wx0:wx1])
        # What covers a circle is every ball-coloured pixel in it, not only this cluster's:
        # a seam that reaches the rim can split one ball into two clusters.
        colour = cv2.bitwise_or(filled, win_mask)
        best: tuple[float, float, float, float, float, float, float] | None = None
        for cx, cy, r in circles:
            fill, edge, visible = _circle_measures(colour, win_mask, win_unknown, cx, cy, r)
            round_ = rim_roundness(rim, cx, cy, r)
            if best is None or fill * edge * round_ > best[3] * best[4] * best[6]:
                best = (cx, cy, r, fill, edge, visible, round_)
        assert best is not None
        cx, cy, r, fill, edge, visible, roundness = best
        # The ball: the ball-coloured pixels inside its circle (grown by 10 % for the fuzzy
        # rim), with the over-exposed pixels there, which belong to it but carry no colour.
        near_circle = disk_pixels(squared_distance_grid(filled.shape, cx, cy), 1.1 * r)
        ball = cv2.bitwise_and(cv2.bitwise_or(colour, win_unknown), near_circle)
        m = cv2.moments(ball, binaryImage=True)
        if m["m00"] <= 0:
            return None
        bx, by, bw, bh = cv2.boundingRect(ball)
        # Mean colour of the ball's coloured pixels: its chromaticity.
        bgr = cv2.mean(image[wy0:wy1, wx0:wx1], mask=cv2.bitwise_and(ball, win_mask))[:3]
        total = bgr[0] + bgr[1] + bgr[2] + 1.0
        green_red = (bgr[1] - bgr[2]) / total
        emphasis = max(0.0, (2.0 * bgr[1] - bgr[2] - bgr[0]) / total)
        spread = texture = contrast = 0.0
        log_odds = -math.inf
        if min_r <= r <= max_r and visible >= 0.5:
            # Inside the circle check's gates: the disk's own colour spread and texture, then
            # the ball model weighs every measure (outside them a candidate is never passed).
            spread, texture = _disk_detail(image, cx + wx0, cy + wy0, r)
            contrast = _rim_contrast(image, cx + wx0, cy + wy0, r, (bgr[0], bgr[1], bgr[2]))
            log_odds = model.log_odds(
                feature_vector(
                    fill=fill,
                    edge=edge,
                    roundness=roundness,
                    visible=visible,
                    green_red=green_red,
                    emphasis=emphasis,
                    radius_px=r * params.pixel_scale,
                    washed=washed,
                    colour_spread=spread,
                    texture=texture,
                    rim_contrast=contrast,
                )
            )
        return CircleCandidate(
            index=k,
            area_px=int(m["m00"]),
            cx_px=fx0 + m["m10"] / m["m00"],
            cy_px=fy0 + m["m01"] / m["m00"],
            bbox=(fx0 + bx, fy0 + by, bw, bh),
            circle_x_px=fx0 + cx,
            circle_y_px=fy0 + cy,
            radius_px=r,
            fill=fill,
            edge=edge,
            visible=visible,
            green_red=green_red,
            emphasis=emphasis,
            roundness=roundness,
            colour_spread=spread,
            texture=texture,
            rim_contrast=contrast,
            washed=washed,
            log_odds=log_odds,
            passed=log_odds >= threshold,
        )

    for k, contour in enumerate(clusters):
        cand = check(k, contour)
        if cand is not None:
            out.append(cand)
    out.sort(key=lambda c: (c.passed, c.score), reverse=True)
    return out


def washed_out_candidates(
    image: U8,
    *,
    params: PaperParams,
    offset: tuple[int, int] = (0, 0),
    frame_size: tuple[int, int] | None = None,
    quick: bool = False,
    green: U8 | None = None,
) -> tuple[U8, list[CircleCandidate]]:
    """Stage 5-6 for a ball washed out by sunlight: clusters of pixels with clipped green.

    On sunlit grass the ball is often clipped to near white: stage 2 drops it as
    unsaturated and the grass around it is greener than it ever was, so the colour
    mask shows a hole where the ball is.  Its shape is still a disk of pixels whose
    green -- a yellow-green ball's strongest channel -- is clipped (``>= CLIP_LEVEL``);
    those clusters (after the same mean filter) go through the same circle check,
    marked ``washed`` for the ball model, which weighs them like any other candidate
    (a white object's mean colour has no green excess).  A frame with fewer clipped
    pixels than the least ball needs costs one comparison and one count.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR pixels (a frame or a region of one).
    params : PaperParams, keyword-only
        As for :func:`circle_check`; ``washed_search=False`` returns no candidates.
    offset, frame_size, quick : keyword-only
        As for :func:`circle_check`.
    green : ndarray, shape (H, W), uint8, keyword-only
        The green plane of ``image`` when already split (:class:`Planes`).

    Returns
    -------
    mask : ndarray, shape (H, W), uint8
        The mean-filtered clipped-green pixels (all 0 when there are too few).
    candidates : list of CircleCandidate
        Their circle check, passed ones first, then by score.
    """
    g = green if green is not None else cv2.extractChannel(image, 1)
    clipped = cv2.compare(g, CLIP_LEVEL, cv2.CMP_GE)
    # Half a least-radius disk: what the circle check needs before it looks at a cluster.
    least = 0.5 * math.pi * params.min_radius_px**2 * _LEAST_COVER
    if not params.washed_search or cv2.countNonZero(clipped) < least:
        return np.zeros_like(clipped), []
    hot = mean_filter(clipped, kernel=params.mean_kernel)
    cands = circle_check(
        point_clusters(hot),
        image,
        hot,
        params=params,
        offset=offset,
        frame_size=frame_size,
        quick=quick,
        washed=True,
    )
    return hot, cands
