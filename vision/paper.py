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
   (:attr:`CircleCandidate.score`).  A candidate whose colour spread or texture lies
   outside the range of every training ball (a flat-coloured cap, a halftone print), or
   whose surroundings have its own chromaticity on every side (a dim patch cut out of a
   dim surface by the darkness threshold), is vetoed (:data:`vision.evidence.LIMITED`).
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

The stages live one concept per module -- parameters (:mod:`vision.params`), colour
stages 1-4 (:mod:`vision.colour`), clusters and the circle check 5-6
(:mod:`vision.circle`, on the geometry of :mod:`vision.circlefit`), centre of gravity
and box 7 (:mod:`vision.box`) -- and take and return plain arrays, so that each stage
can be shown on its own (:meth:`PaperDetector.stages`) and reused by the fast tracker
on a region of interest.  :func:`run_stages` runs them in order; :class:`PaperDetector`
runs them on the whole frame and keeps no state between frames.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vision._cv import cv2
from vision.box import grown_box
from vision.circle import CircleCandidate, circle_check, point_clusters, washed_out_candidates
from vision.colour import (
    colour_planes,
    drop_dark_and_unsaturated,
    emphasis_masks,
    green_emphasis,
    hysteresis,
    mean_filter,
    overexposed,
)
from vision.detection import BBox, Detection
from vision.detector import check_frame
from vision.params import PaperParams

__all__ = ["PaperDetector", "PaperStages", "candidate_detection", "run_stages"]


@dataclass(frozen=True, slots=True)
class PaperStages:
    """Every stage's output for one image (or region of interest).

    Parameters
    ----------
    emphasis : ndarray, shape (H, W), float32, or None
        Normalised green emphasis ``E`` (stage 1); None unless asked for.
    keep : ndarray, shape (H, W), uint8, or None
        255 where a pixel is neither dark nor white/unsaturated (stage 2); None unless asked for.
    unknown : ndarray, shape (H, W), uint8, or None
        255 on over-exposed pixels, whose colour is lost (the circle check looks at them
        around each cluster); None unless asked for.
    hysteresis : ndarray, shape (H, W), uint8
        The hysteresis mask (stage 3).
    mean : ndarray, shape (H, W), uint8
        The mask after the mean filter (stage 4).
    clusters : list of ndarray, shape (N, 1, 2), int32
        Outline of each point cluster (stage 5); :meth:`labels` draws them as an image.
    candidates : list of CircleCandidate
        Circle check of every plausible cluster, best first (stage 6).
    chosen : CircleCandidate or None
        The best candidate that passed, whose centre of gravity and box make the detection (stage 7).
    washed : ndarray, shape (H, W), uint8, or None
        The mean-filtered clipped-green pixels whose clusters are checked for a ball
        washed out by sunlight (:func:`vision.circle.washed_out_candidates`); their
        candidates are among ``candidates``.
    """

    emphasis: npt.NDArray[np.float32] | None
    keep: npt.NDArray[np.uint8] | None
    unknown: npt.NDArray[np.uint8] | None
    hysteresis: npt.NDArray[np.uint8]
    mean: npt.NDArray[np.uint8]
    clusters: list[npt.NDArray[np.int32]]
    candidates: list[CircleCandidate]
    chosen: CircleCandidate | None
    washed: npt.NDArray[np.uint8] | None = None

    def emphasis_u8(self) -> npt.NDArray[np.uint8]:
        """``E`` shown as an 8-bit image (``255 * E``, clipped), the paper's green-only picture."""
        if self.emphasis is None:
            raise ValueError("PaperStages: the emphasis image was not kept (run_stages(keep_images=True))")
        out: npt.NDArray[np.uint8] = np.clip(self.emphasis * 255.0, 0, 255).astype(np.uint8)
        return out

    def labels(self) -> npt.NDArray[np.int32]:
        """Cluster image: 0 background, ``i + 1`` inside (hole-filled) cluster ``i``."""
        out = np.zeros(self.mean.shape, dtype=np.int32)
        for i, c in enumerate(self.clusters):
            cv2.drawContours(out, [c], -1, i + 1, thickness=cv2.FILLED)
        return out


def run_stages(
    image: npt.NDArray[np.uint8],
    params: PaperParams,
    *,
    offset: tuple[int, int] = (0, 0),
    frame_size: tuple[int, int] | None = None,
    keep_images: bool = False,
    quick: bool = False,
) -> PaperStages:
    """Run stages 1-6 of the pipeline on ``image`` (a frame or a region of it).

    The circle check looks at the clusters of the colour mask and at those of the
    over-exposed pixels (a ball washed out by sunlight); the best passed candidate of
    either is chosen.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR pixels.
    params : PaperParams
        Thresholds and sizes.
    offset : tuple of int, keyword-only
        ``(x, y)`` of ``image``'s corner in the frame, so candidates come in frame pixels.
    frame_size : tuple of int, keyword-only
        ``(width, height)`` of the frame, for the frame-edge handling of the circle fit.
    keep_images : bool, keyword-only
        Also compute the whole-frame images of stages 1 and 2 for display: ``E``, the
        stage-2 mask and the over-exposed pixels (the detection folds stages 1 and 2
        into look-up tables, see :func:`vision.colour.emphasis_masks`).
    quick : bool, keyword-only
        The circle check's quick mode (see :func:`vision.circle.circle_check`).

    Returns
    -------
    PaperStages
        All intermediate images and the chosen candidate.
    """
    planes = colour_planes(image)
    seeds, grow = emphasis_masks(
        planes,
        high=params.emphasis_high,
        low=params.emphasis_low,
        min_value=params.min_value,
        min_saturation=params.min_saturation,
    )
    hyst = hysteresis(seeds, grow)
    mean = mean_filter(hyst, kernel=params.mean_kernel)
    clusters = point_clusters(mean)
    candidates = circle_check(
        clusters, image, mean, params=params, offset=offset, frame_size=frame_size, quick=quick
    )
    washed, pale = washed_out_candidates(
        image, params=params, offset=offset, frame_size=frame_size, quick=quick, green=planes.g
    )
    if pale:
        candidates = sorted(candidates + pale, key=lambda c: (c.passed, c.score), reverse=True)
    chosen = candidates[0] if candidates and candidates[0].passed else None
    if chosen is not None and params.grow_emphasis > 0.0:
        # Stage 7's box, grown over the ball's shaded side.
        chosen = dataclasses.replace(chosen, bbox=grown_box(image, chosen, params=params, offset=offset))
        candidates = [chosen, *candidates[1:]]
    if not keep_images:
        return PaperStages(None, None, None, hyst, mean, clusters, candidates, chosen, washed)
    keep = drop_dark_and_unsaturated(planes, min_value=params.min_value, min_saturation=params.min_saturation)
    return PaperStages(
        green_emphasis(image), keep, overexposed(image), hyst, mean, clusters, candidates, chosen, washed
    )


def candidate_detection(cand: CircleCandidate | None, frame_width: int, frame_height: int) -> Detection:
    """The :class:`Detection` for a chosen candidate (its centre of gravity and box), or a miss."""
    if cand is None:
        return Detection.missing(frame_width, frame_height)
    return Detection.from_bbox(
        BBox(*cand.bbox),
        cx_px=float(cand.cx_px),
        cy_px=float(cand.cy_px),
        radius_px=float(cand.radius_px),
        frame_width=frame_width,
        frame_height=frame_height,
    )


class PaperDetector:
    """The paper's pipeline on the whole frame, stateless.

    Parameters
    ----------
    params : PaperParams, keyword-only
        Thresholds and sizes; the defaults were chosen on the shared tennis photos
        (see the module notes and README, ``fuzzytrack vision-eval``).
    **overrides
        Individual :class:`PaperParams` fields, e.g. ``PaperDetector(min_log_odds=0.0)``.
    """

    name = "paper"

    def __init__(self, *, params: PaperParams | None = None, **overrides: float) -> None:
        base = params if params is not None else PaperParams()
        if overrides:
            unknown = set(overrides) - set(PaperParams.__dataclass_fields__)
            if unknown:
                raise ValueError(f"PaperDetector: unknown parameter(s) {sorted(unknown)}")
            fields = {f: getattr(base, f) for f in PaperParams.__dataclass_fields__}
            fields.update(overrides)
            base = PaperParams(**fields)
        self.params = base

    def stages(self, image: npt.NDArray[np.uint8]) -> PaperStages:
        """Every stage's output for one frame (for inspection and the notebooks)."""
        frame = check_frame(image)
        h, w = frame.shape[:2]
        return run_stages(frame, self.params, frame_size=(w, h), keep_images=True)

    def detect(self, image: npt.NDArray[np.uint8]) -> Detection:
        """Find the ball in one ``(H, W, 3)`` uint8 BGR frame."""
        frame = check_frame(image)
        h, w = frame.shape[:2]
        st = run_stages(frame, self.params, frame_size=(w, h))
        return candidate_detection(st.chosen, w, h)

    def reset(self) -> None:
        """Nothing to forget: the paper's detector looks at each frame on its own."""

    def __repr__(self) -> str:
        return f"PaperDetector({self.params})"
