"""The paper's ball detector: colour emphasis, thresholds, hysteresis, mean filter, clusters, circle check.

See :mod:`vision.stages` for each step and its reference in Abdullah et al.
:class:`PaperDetector` runs them on the whole frame and keeps no state between
frames; :meth:`PaperDetector.stages` returns every intermediate image.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vision._cv import cv2
from vision.detection import BBox, Detection
from vision.detector import check_frame
from vision.stages import (
    CircleCandidate,
    PaperParams,
    circle_check,
    colour_planes,
    drop_dark_and_unsaturated,
    emphasis_masks,
    green_emphasis,
    grown_box,
    hysteresis,
    mean_filter,
    overexposed,
    point_clusters,
    washed_out_candidates,
)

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
        washed out by sunlight (:func:`vision.stages.washed_out_candidates`); their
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
        into look-up tables, see :func:`vision.stages.emphasis_masks`).
    quick : bool, keyword-only
        The circle check's quick mode (see :func:`vision.stages.circle_check`).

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
        (see :mod:`vision.stages` and README, ``fuzzytrack vision-eval``).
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
