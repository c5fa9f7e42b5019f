"""The paper pipeline's parameters, named after its RoboRealm modules (:class:`PaperParams`).

One value object shared by every stage (:mod:`vision.colour`, :mod:`vision.circle`,
:mod:`vision.box`) and by both detectors; the pipeline and the reasons behind the
defaults are described in :mod:`vision.paper`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from vision.evidence import BallModel, default_ball_model

__all__ = ["PaperParams"]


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
