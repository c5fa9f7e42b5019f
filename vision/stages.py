"""The stages of the paper's colour-and-shape ball pipeline, one function each.

Abdullah et al. (Section III, Figures 10-16) build the detector from RoboRealm
modules in this order:

1. **RGB filter, green** (eq. 1): ``G' = (G - R) + (G - B)`` with ``R = B = 0``; we
   normalise it by the pixel's intensity, ``E = G' / (R + G + B)``, so that the value
   is a chromaticity (a property of the surface colour) and does not scale with the
   lighting; negative values (not green) are 0.
2. **Thresholding** of dark and of white or unsaturated pixels, "that do not contain
   a sufficient green colour": a pixel whose green value (the channel the filter keeps)
   is below ``min_value`` carries too little light for its colour to be trusted; one
   whose red and blue come within ``min_saturation`` of its green,
   ``(R + B) / 2 > (1 - min_saturation) G``, is white or grey.  Stages 1 and 2 become
   one exact look-up-table test per hysteresis level (:func:`emphasis_masks`), so the
   detector never divides; :func:`green_emphasis` and :func:`drop_dark_and_unsaturated`
   give the stage images for display.
3. **Hysteresis**: pixels with ``E >= emphasis_high`` seed the object, connected
   pixels with ``E >= emphasis_low`` grow it (RoboRealm's hysteresis threshold).
4. **Mean filter** of ``mean_kernel`` pixels on the mask, then back to binary at half
   height: a majority vote that removes specks and closes gaps between neighbours.
5. **Point clustering**: the 8-connected regions of the mask, each with its holes
   (the ball's seam, printed letters) filled.
6. **Circle check**: each cluster's circle is the best of its largest inscribed circle
   and least-squares fits to its rim (the outline without its concave notches and
   without the frame border, so that a seam, fingers or the frame edge do not pull the
   fit).  The paper passes a circle on one circularity threshold with the radius in
   10..210 px; here the radius must lie in ``min_radius_px..max_radius_px`` and at
   least half the disk in the frame, and then every measure of the candidate -- fill
   of the disk, a clear ring outside it, a round rim, the hue of its mean colour, its
   size, how much a large circle is cut by the frame, the colour spread inside -- is
   weighed by the ball model (:mod:`vision.evidence`, a logistic regression fitted on
   labelled photos) into the log-odds that it is a ball.  Over-exposed pixels (a
   highlight) count neither for nor against.  The candidate with the highest log-odds
   is the ball when they reach :attr:`PaperParams.log_odds_threshold`
   (:attr:`CircleCandidate.score`).
7. **Centre of gravity** ``X = sum(x_n) / n``, ``Y = sum(y_n) / n`` (eq. 2) and the
   bounding box of the ball-coloured pixels inside the chosen cluster's circle.

Settings that differ from the paper, and why: the radius range starts at 7 px, not
10 px (5 % of the shared photos' balls are smaller than 10 px and the robot's crisp
rule still acts on boxes from 10 px); it ends at the paper's 210 px.  The single
circularity threshold became the ball model: on the shared photos no one measure
separates balls from what else is ball-coloured (a ball half in shadow fills its
circle badly, a lawn cut by the frame fills it well), and hand-set gates for each
case -- tried first: an occluded-ball rule, a hue window, a roundness floor, a tint
test for washed-out balls -- scored 84.3 % held-out recall with 9.6 % false positives,
the model 87.6 % with 6.3 % (``benchmarks/vision_cv.py``).  Two additions have no
counterpart in the paper: a ball washed out to white by sunlight is looked for among
the clusters of over-exposed pixels (:func:`washed_out_candidates`), and the chosen
ball's box is grown over its shaded side (:func:`grown_box`).

Every function takes and returns plain arrays so that each stage can be shown on its
own (``PaperDetector.stages``) and reused by the fast tracker on a region of interest.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from vision._cv import cv2
from vision.evidence import BallModel, default_ball_model, feature_vector

__all__ = [
    "CLIP_LEVEL",
    "CircleCandidate",
    "PaperParams",
    "Planes",
    "centre_of_gravity",
    "circle_check",
    "colour_planes",
    "drop_dark_and_unsaturated",
    "emphasis_masks",
    "fit_circle",
    "green_emphasis",
    "grown_box",
    "hysteresis",
    "mean_filter",
    "overexposed",
    "point_clusters",
    "washed_out_candidates",
]

U8 = npt.NDArray[np.uint8]
F32 = npt.NDArray[np.float32]
BoxXYWH = tuple[int, int, int, int]


@dataclass(frozen=True, slots=True, kw_only=True)
class PaperParams:
    """Parameters of the paper's pipeline, named after its RoboRealm modules.

    Parameters
    ----------
    emphasis_high : float
        Hysteresis seed level of ``E = G' / (R + G + B)``.  A grey pixel has ``E = 0``,
        pure green ``E = 2``; a lit tennis ball sits around 0.2..0.4.
    emphasis_low : float
        Hysteresis growth level of ``E`` (below ``emphasis_high``).
    min_value : int
        Minimum pixel value: pixels whose green is below it are dark and dropped (0..255).
    min_saturation : float
        Pixels with ``1 - (R + B) / (2 G)`` below it are white or grey and dropped (0..1).
    mean_kernel : int
        Side of the mean filter's square window in pixels (odd).
    min_radius_px, max_radius_px : float
        The circle check's radius range; the paper uses 10..210 px, the defaults are
        7..210 px (see the module notes).
    min_green_red, max_green_red : float
        Range of ``(G - R) / (R + G + B)`` of a tennis ball's felt, between yellow
        (negative) and leaf green (large): the hue of the shaded side that
        :func:`grown_box` grows the box over.  (The ball model weighs the hue of each
        candidate itself.)
    washed_search : bool
        Also look for a ball washed out to white by sunlight among the clusters of
        over-exposed pixels (:func:`washed_out_candidates`); the paper has no such search.
    model : BallModel or None
        The logistic model that weighs a candidate's measures into the log-odds that it
        is a ball (:mod:`vision.evidence`); None is the shipped
        :func:`vision.evidence.default_ball_model`.
    min_log_odds : float or None
        Least log-odds of a detection; None takes the model's own threshold.
    pixel_scale : float
        Full-resolution pixels per pixel of the image the stages run on (2 for an image
        shrunk by 2): the model measures radii in full-resolution pixels.
    grow_emphasis, grow_radii : float
        The chosen ball's box is grown over the pixels of its hue window with
        ``E >= grow_emphasis`` within ``grow_radii`` radii of its circle that connect
        to it (:func:`grown_box`): its shaded side.  ``grow_emphasis = 0`` turns it off.
    """

    emphasis_high: float = 0.20
    emphasis_low: float = 0.10
    min_value: int = 40
    min_saturation: float = 0.10
    mean_kernel: int = 5
    min_radius_px: float = 7.0
    max_radius_px: float = 210.0
    min_green_red: float = -0.06
    max_green_red: float = 0.15
    washed_search: bool = True
    grow_emphasis: float = 0.08
    grow_radii: float = 1.5
    model: BallModel | None = field(default=None, compare=False)
    min_log_odds: float | None = None
    pixel_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 < self.emphasis_low <= self.emphasis_high <= 2.0:
            raise ValueError(
                f"PaperParams: need 0 < emphasis_low <= emphasis_high <= 2, "
                f"got {self.emphasis_low}, {self.emphasis_high}"
            )
        if not 0 <= self.min_value <= 255:
            raise ValueError(f"PaperParams: min_value must be in 0..255, got {self.min_value}")
        if not 0.0 <= self.min_saturation < 1.0:
            raise ValueError(f"PaperParams: min_saturation must be in [0, 1), got {self.min_saturation}")
        if self.mean_kernel < 1 or self.mean_kernel % 2 == 0:
            raise ValueError(
                f"PaperParams: mean_kernel must be a positive odd number, got {self.mean_kernel}"
            )
        if not 0.0 < self.min_radius_px < self.max_radius_px:
            raise ValueError(
                "PaperParams: need 0 < min_radius_px < max_radius_px, "
                f"got {self.min_radius_px}, {self.max_radius_px}"
            )
        if not -1.0 <= self.min_green_red < self.max_green_red <= 1.0:
            raise ValueError(
                "PaperParams: need -1 <= min_green_red < max_green_red <= 1, "
                f"got {self.min_green_red}, {self.max_green_red}"
            )
        if self.grow_radii < 1.0:
            raise ValueError(f"PaperParams: grow_radii must be at least 1, got {self.grow_radii}")
        if self.min_log_odds is not None and not math.isfinite(self.min_log_odds):
            raise ValueError(f"PaperParams: min_log_odds must be finite, got {self.min_log_odds}")
        if not self.pixel_scale > 0.0:
            raise ValueError(f"PaperParams: pixel_scale must be positive, got {self.pixel_scale}")
        if not 0.0 <= self.grow_emphasis <= 1.0:
            raise ValueError(f"PaperParams: grow_emphasis must be in [0, 1], got {self.grow_emphasis}")

    @property
    def ball_model(self) -> BallModel:
        """The model in use: :attr:`model` or the shipped default."""
        return self.model if self.model is not None else default_ball_model()

    @property
    def log_odds_threshold(self) -> float:
        """The least log-odds of a detection in use: :attr:`min_log_odds` or the model's."""
        return self.min_log_odds if self.min_log_odds is not None else self.ball_model.min_log_odds

    def scaled(self, factor: float) -> PaperParams:
        """The same parameters for an image resized by ``factor`` (lengths scale, colours do not)."""
        k = max(1, round(self.mean_kernel * factor))
        return dataclasses.replace(
            self,
            mean_kernel=k if k % 2 == 1 else k + 1,
            min_radius_px=self.min_radius_px * factor,
            max_radius_px=self.max_radius_px * factor,
            pixel_scale=self.pixel_scale / factor,
        )


_GPRIME = np.array([[-1.0, 2.0, -1.0]], dtype=np.float32)  # BGR weights of G' = 2G - R - B
_SUM = np.array([[1.0, 1.0, 1.0]], dtype=np.float32)


def green_emphasis(image: U8) -> F32:
    """Normalised green emphasis ``E = max(0, (G - R) + (G - B)) / (R + G + B)``.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR frame.

    Returns
    -------
    ndarray, shape (H, W), float32
        ``E`` in 0..2: 0 for grey, white, black and colours with no green excess,
        2 for pure green.
    """
    f = image.astype(np.float32)
    gprime = cv2.transform(f, _GPRIME)
    total = cv2.transform(f, _SUM)
    e = cv2.divide(gprime, total + 1.0)  # +1: a black pixel gives 0, not 0/0
    return np.maximum(e, 0.0, out=e)


@dataclass(frozen=True, slots=True)
class Planes:
    """The colour planes of one BGR frame, split once and shared by the colour stages.

    Parameters
    ----------
    g : ndarray, shape (H, W), uint8
        Green.
    rb : ndarray, shape (H, W), int16
        ``R + B``.
    """

    g: U8
    rb: npt.NDArray[np.int16]


def colour_planes(image: U8) -> Planes:
    """Split a BGR frame into the planes the colour stages use.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR frame.
    """
    b, g, r = cv2.split(image)
    return Planes(g=g, rb=cv2.add(r, b, dtype=cv2.CV_16S))


@functools.lru_cache(maxsize=64)
def _rb_bound(*, level: float | None, min_value: int, min_saturation: float) -> npt.NDArray[np.int16]:
    """Table over ``G`` of the largest ``R + B`` a kept pixel may have (-1: none).

    Every condition on a pixel is an upper bound on the integer ``R + B`` given ``G``:

    * ``E >= t``  <=>  ``2G - R - B >= t (R + G + B + 1)``  <=>
      ``R + B <= ((2 - t) G - t) / (1 + t)``;
    * not white or unsaturated: ``(R + B) / 2 <= (1 - min_saturation) G``;
    * not dark: ``G >= min_value`` (else no ``R + B`` will do).

    The table holds the floor of the smallest bound, so ``R + B <= table[G]`` decides
    all of them exactly.
    """
    g = np.arange(256, dtype=np.float64)
    bound = np.floor(2.0 * (1.0 - min_saturation) * g + 1e-9)
    if level is not None:
        bound = np.minimum(bound, np.floor(((2.0 - level) * g - level) / (1.0 + level) + 1e-9))
    bound[g < min_value] = -1
    table = np.clip(bound, -1, 32767).astype(np.int16).reshape(1, 256)
    table.flags.writeable = False  # shared by every call with the same settings
    return table


def drop_dark_and_unsaturated(planes: Planes, *, min_value: int, min_saturation: float) -> U8:
    """Mask of the pixels that keep their colour: bright enough and saturated enough.

    The paper's "minimum pixel value" applies to the green channel the filter keeps
    (RoboRealm's RGB filter zeroes the others): a pixel with ``G < min_value`` is dark.
    A pixel is white or unsaturated when red and blue come close to green,
    ``(R + B) / 2 > (1 - min_saturation) G``.

    Parameters
    ----------
    planes : Planes
        From :func:`colour_planes`.
    min_value : int, keyword-only
        Least green value of a kept pixel (0..255).
    min_saturation : float, keyword-only
        Least ``1 - (R + B) / (2 G)`` of a kept pixel (0..1).

    Returns
    -------
    ndarray, shape (H, W), uint8
        255 where the pixel is kept, 0 where dropped.
    """
    table = _rb_bound(level=None, min_value=min_value, min_saturation=min_saturation)
    return cv2.compare(cv2.LUT(planes.g, table), planes.rb, cv2.CMP_GE)


def emphasis_masks(
    planes: Planes, *, high: float, low: float, min_value: int, min_saturation: float
) -> tuple[U8, U8]:
    """Masks of the kept pixels (:func:`drop_dark_and_unsaturated`) with ``E >= high`` and ``E >= low``.

    Stages 1 and 2 in one look-up table per level (see ``_rb_bound``): the result equals
    thresholding :func:`green_emphasis` and intersecting with the stage-2 mask, without
    dividing or even computing ``E``.

    Parameters
    ----------
    planes : Planes
        From :func:`colour_planes`.
    high, low : float, keyword-only
        The hysteresis levels.
    min_value, min_saturation : keyword-only
        As in :func:`drop_dark_and_unsaturated`.

    Returns
    -------
    seeds, grow : ndarray, shape (H, W), uint8
        255 on kept pixels with ``E >= high`` and with ``E >= low``.
    """
    out = []
    for t in (high, low):
        table = _rb_bound(level=t, min_value=min_value, min_saturation=min_saturation)
        out.append(cv2.compare(cv2.LUT(planes.g, table), planes.rb, cv2.CMP_GE))
    return out[0], out[1]


#: An 8-bit sensor channel at or above this value is clipped: the pixel's colour is unknown.
CLIP_LEVEL = 250


def overexposed(image: U8) -> U8:
    """Mask of over-exposed pixels, whose brightest channel is clipped (>= ``CLIP_LEVEL``).

    A tennis ball's specular highlight is such a patch: white in the picture, though the
    surface is yellow-green.  The circle check treats these pixels as unknown.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR pixels (a frame or a window of one).

    Returns
    -------
    ndarray, shape (H, W), uint8
        255 where over-exposed.
    """
    # Each channel to 0/255 at the clip level; the grey conversion's weights are all
    # positive, so a pixel is non-zero exactly when one of its channels is clipped.
    _, hot = cv2.threshold(image, CLIP_LEVEL - 1, 255, cv2.THRESH_BINARY)
    return cv2.compare(cv2.cvtColor(hot, cv2.COLOR_BGR2GRAY), 0, cv2.CMP_GT)


def hysteresis(seeds: U8, grow: U8) -> U8:
    """Hysteresis threshold: 8-connected regions of the growth mask that hold a seed.

    Parameters
    ----------
    seeds : ndarray, shape (H, W), uint8
        255 where ``E >= emphasis_high`` (:func:`emphasis_masks`).
    grow : ndarray, shape (H, W), uint8
        255 where ``E >= emphasis_low``; not modified.

    Returns
    -------
    ndarray, shape (H, W), uint8
        255 on the kept object pixels.
    """
    region = grow.copy()
    seeds = cv2.bitwise_and(seeds, region)
    contours, _ = cv2.findContours(seeds, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    # Flood each seed's region with 128 (a region already flooded from another seed is
    # skipped); what is 128 afterwards is the hysteresis result.
    for c in contours:
        x, y = (int(v) for v in c[0, 0])
        if region[y, x] == 255:
            cv2.floodFill(region, None, (x, y), 128, 0, 0, 8)
    return cv2.compare(region, 128, cv2.CMP_EQ)


def mean_filter(mask: U8, *, kernel: int) -> U8:
    """Mean filter over ``kernel`` x ``kernel`` pixels, back to binary at half height (majority vote).

    Parameters
    ----------
    mask : ndarray, shape (H, W), uint8
        Binary mask (0 or 255).
    kernel : int, keyword-only
        Odd window side in pixels; 1 leaves the mask as it is.

    Returns
    -------
    ndarray, shape (H, W), uint8
        0 or 255.
    """
    if kernel <= 1:
        return mask.copy()
    smooth = cv2.blur(mask, (kernel, kernel), borderType=cv2.BORDER_REPLICATE)
    return cv2.compare(smooth, 127, cv2.CMP_GT)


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


def _dist2(shape: tuple[int, int], cx: float, cy: float) -> F32:
    """Squared distance of every pixel of a ``shape`` window from ``(cx, cy)``."""
    ys = (np.arange(shape[0], dtype=np.float32) - np.float32(cy)) ** 2
    xs = (np.arange(shape[1], dtype=np.float32) - np.float32(cx)) ** 2
    out: F32 = ys[:, None] + xs[None, :]
    return out


def _disk(d2: F32, r: float) -> U8:
    """255 on the pixels whose centre lies within ``r`` of the point ``d2`` measures from."""
    return cv2.compare(d2, float(r * r), cv2.CMP_LE)


def _inscribed_circle(filled: U8, pad: tuple[int, int, int, int]) -> tuple[float, float, float]:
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
_NOTCH_DEPTH_PX = 1.5


def _rim_points(
    contour: npt.NDArray[np.int32], fx0: int, fy0: int, fw: int, fh: int
) -> npt.NDArray[np.float64]:
    """Outline points of a cluster that lie on its convex hull, minus those on the frame border.

    A ball is convex: its rim is where the outline meets the hull.  Concave notches --
    the white seam, printed letters, an over-exposed highlight, fingers in front of it --
    are the outline's convexity defects; the points inside a defect deeper than
    ``_NOTCH_DEPTH_PX`` are left out of the circle fit.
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
                for start, end in d[d[:, 3] > _NOTCH_DEPTH_PX * 256.0][:, :2]:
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


def _trimmed_fit(pts: npt.NDArray[np.float64], rounds: int = 2) -> tuple[float, float, float] | None:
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


def _roundness(rim: npt.NDArray[np.float64], cx: float, cy: float, r: float) -> float:
    """Fraction of rim points within ``max(1.5, 0.1 r)`` pixels of the circle (1 when there is no rim)."""
    if len(rim) == 0:
        return 1.0
    d = np.abs(np.hypot(rim[:, 0] - cx, rim[:, 1] - cy) - r)
    return float(np.count_nonzero(d <= max(1.5, ROUND_TOL * r))) / len(rim)


def _circle_measures(
    filled: U8, mask: U8, unknown: U8, cx: float, cy: float, r: float
) -> tuple[float, float, float]:
    """``fill``, ``edge`` and ``visible`` of a circle over a cluster's window (see CircleCandidate).

    Over-exposed pixels (``unknown``) carry no colour: they count neither for nor against.
    """
    d2 = _dist2(filled.shape, cx, cy)
    disk = _disk(d2, r)
    disk_px = cv2.countNonZero(disk)
    if disk_px == 0:
        return 0.0, 0.0, 0.0
    covered = cv2.countNonZero(cv2.bitwise_and(disk, filled))
    blind = cv2.countNonZero(cv2.bitwise_and(disk, cv2.bitwise_and(unknown, cv2.bitwise_not(filled))))
    fill = covered / max(1, disk_px - blind)
    ring = cv2.subtract(_disk(d2, 1.35 * r), _disk(d2, 1.15 * r))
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


def _colour_spread(image: U8, cx: float, cy: float, r: float) -> float:
    """Colour spread over the disk of ``0.8 r`` (see :class:`CircleCandidate`), ``image`` coordinates.

    The disk is clipped to the image; one with no pixel in it gives 0.5 (a spread no
    ball has).
    """
    h, w = image.shape[:2]
    ri = 0.8 * r
    x0, y0 = max(0, math.floor(cx - ri)), max(0, math.floor(cy - ri))
    x1, y1 = min(w, math.ceil(cx + ri) + 1), min(h, math.ceil(cy + ri) + 1)
    if x1 <= x0 or y1 <= y0:
        return 0.5
    disk = _disk(_dist2((y1 - y0, x1 - x0), cx - x0, cy - y0), ri)
    if cv2.countNonZero(disk) == 0:
        return 0.5
    planes = cv2.transform(image[y0:y1, x0:x1].astype(np.float32), _CHROMA)
    chroma = planes[:, :, :2] / (planes[:, :, 2:3] + 1.0)
    _, std = cv2.meanStdDev(chroma, mask=disk)
    return math.sqrt(float(std[0, 0]) ** 2 + float(std[1, 0]) ** 2)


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
        rim = _rim_points(local, fx0, fy0, fw, fh)
        whole = _trimmed_fit(rim, rounds=1 if quick else 2) if len(rim) >= 8 else None
        if whole is not None and whole[2] > 2.0 * max_r:
            whole = None
        if quick and whole is not None:
            circles = [whole]
        else:
            circles = [_inscribed_circle(filled, pad)]
            cx0, cy0, r0 = circles[0]
            if r0 < 0.5 * min_r:
                return None
            if whole is not None:
                circles.append(whole)
            if len(rim) >= 8:
                # The rim near the inscribed circle: the ball when it touches something of its colour.
                d = np.hypot(rim[:, 0] - cx0, rim[:, 1] - cy0)
                near = rim[(d > 0.8 * r0) & (d < 1.5 * r0 + 2.0)]
                part = _trimmed_fit(near) if len(near) >= 8 else None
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
            round_ = _roundness(rim, cx, cy, r)
            if best is None or fill * edge * round_ > best[3] * best[4] * best[6]:
                best = (cx, cy, r, fill, edge, visible, round_)
        assert best is not None
        cx, cy, r, fill, edge, visible, roundness = best
        # The ball: the ball-coloured pixels inside its circle (grown by 10 % for the fuzzy
        # rim), with the over-exposed pixels there, which belong to it but carry no colour.
        near_circle = _disk(_dist2(filled.shape, cx, cy), 1.1 * r)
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
        spread = 0.0
        log_odds = -math.inf
        if min_r <= r <= max_r and visible >= 0.5:
            # Inside the circle check's gates: the disk's own colour spread, then the ball
            # model weighs every measure (outside them a candidate is never passed).
            spread = _colour_spread(image, cx + wx0, cy + wy0, r)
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
    mask = cv2.bitwise_and(mask, _disk(_dist2(mask.shape, cx - x0, cy - y0), span))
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
