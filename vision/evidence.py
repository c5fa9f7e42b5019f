"""How much a circle candidate looks like a tennis ball: a logistic model of its measures.

The paper's circle check (Abdullah et al., Section III) passes a cluster when its
circularity clears one threshold.  On real photos no single measure separates balls
from what else is ball-coloured: a ball half in shadow fills its circle badly, a lawn
cut by the frame fills it well, a square label is as "circular" as a ball seen through
fingers.  Every measure of :class:`vision.circle.CircleCandidate` carries some of the
evidence, so they are weighed together, as a logistic regression on the candidates
of labelled photos (a candidate is a ball when its box overlaps a labelled box with
IoU >= 0.5; every candidate in a ball-free crop is not):

.. math::

    \\log \\frac{p}{1 - p} = w_0 + \\sum_k w_k \\frac{\\mathrm{clip}(x_k) - \\mu_k}{\\sigma_k}

with the features :data:`FEATURES` (logarithms of the fractions, so that the weights
multiply evidence as the old ``fill * edge`` product did; squares of the hue and of
the log radius, so that a window of hue and of size can be learnt; see
:func:`feature_vector`).  Each feature is
clipped to the range it had in training: the model is never extrapolated, so a
synthetic disk of perfectly uniform colour scores like the most uniform ball it saw,
not beyond.  The candidate with the highest log-odds is the ball when they are at
least :attr:`BallModel.min_log_odds`, chosen in training as the highest recall that
keeps the false positives on the ball-free crops within a budget.  Clipping also means
that a kind of object the training crops never showed cannot score below the least
they did; the *ball ranges* (:data:`LIMITED`) veto candidates whose colour spread or
texture lies outside the range of every training ball, or that stand out from their
surroundings' chromaticity less than any training ball did (issue 16 item 22).

:func:`vision.training.fit_ball_model` fits the model (``fuzzytrack vision-fit``);
the default, ``vision/data/ball_model.json``, was fitted on the shared tennis photos
and its held-out quality is measured by ``benchmarks/vision_cv.py``.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "FEATURES",
    "BallModel",
    "BallModelError",
    "default_ball_model",
    "feature_vector",
    "fit_logistic",
]

F64 = npt.NDArray[np.float64]

#: The model's inputs, in order (see :func:`feature_vector`).
FEATURES: tuple[str, ...] = (
    "log_fill",
    "log_edge",
    "log_roundness",
    "green_red",
    "green_red_sq",
    "emphasis",
    "log_radius",
    "log_radius_sq",
    "cut_large",
    "washed",
    "log_colour_spread",
    "log_colour_spread_sq",
    "log_texture",
    "log_rim_contrast",
)

#: Features with a *ball range*: a candidate beyond the range every training ball lay in,
#: widened by :data:`LIMIT_MARGIN`, loses :data:`LIMIT_SLOPE` log-odds per unit of the
#: feature (a factor of e in colour spread or texture) outside it, whatever the weighed
#: evidence says.  The weights learn only what the training candidates show; these
#: limits say that a colour flatter than any ball's (a plastic cap, a can's printed
#: label) or a surface finer or coarser than any felt seen (a halftone print) is not a
#: ball, however round and well filled.  They veto; they do not move the detection
#: threshold (:func:`vision.training.fit_ball_model`).  A brightness limit (darker than
#: any ball seen: a dim patch in a dark scene) was tried and left out: it also vetoed
#: the simulator's ball in dim light (``fuzzytrack.sim``, scenario ``lighting_change``),
#: which is darker than the dim patches it was meant for.  What tells such a patch from a
#: ball is not its brightness but its outline: a patch of a dim surface cut out only by the
#: darkness threshold has its surroundings' chromaticity on every side, a ball differs from
#: its surroundings somewhere on its rim, in any light (``log_rim_contrast``, lower limit
#: only: see :data:`LOWER_ONLY`).
LIMITED: tuple[str, ...] = ("log_colour_spread", "log_texture", "log_rim_contrast")

#: Limited features whose ball range limits at its low end only: a ball may stand out from
#: its surroundings more than any training ball did (a saturated red or blue background),
#: never less.
LOWER_ONLY: tuple[str, ...] = ("log_rim_contrast",)

#: Each ball range is widened by this fraction of its width at both ends before it
#: limits (a tolerance for balls a little beyond the training ones: the simulator's
#: rendered ball at 2 m has a colour spread 2 % below the photos' least).
LIMIT_MARGIN = 0.1

#: Features that enter only through their ball range, with no fitted weight: texture as
#: a weighed feature took the colour spread's weight and let a ball-coloured cross on a
#: flat background pass (``tests/vision/test_circle.py``); as a limit it only vetoes.
UNWEIGHTED: tuple[str, ...] = ("log_texture", "log_rim_contrast")

#: Log-odds lost per unit of a :data:`LIMITED` feature beyond the training balls' range:
#: 10 % outside costs about 1.9, a factor of 1.3 about 5 (more than the evidence of a
#: well-filled round disk), so the limit acts as a soft gate.
LIMIT_SLOPE = 20.0

#: Fractions are floored here before their logarithm (a fraction of 0 is no evidence, not -inf).
_FLOOR = 0.02
#: log of the radius (px) up to which a circle cut by the frame edge keeps its evidence.
_LOG_CUT_RADIUS = math.log(65.0)
#: Floor of the colour spread before its logarithm (chromaticity units).
_SPREAD_FLOOR = 1e-3
#: Floor of the texture before its logarithm (a flat 8-bit colour has 0).
_TEXTURE_FLOOR = 1e-3
#: Floor of the rim contrast before its logarithm (chromaticity units).
_CONTRAST_FLOOR = 1e-3


class BallModelError(ValueError):
    """A ball model file that cannot be used: names the file, the field and what was expected."""


def feature_vector(
    *,
    fill: float,
    edge: float,
    roundness: float,
    visible: float,
    green_red: float,
    emphasis: float,
    radius_px: float,
    washed: bool,
    colour_spread: float,
    texture: float,
    rim_contrast: float,
) -> F64:
    """The :data:`FEATURES` of one candidate (see :class:`vision.circle.CircleCandidate`).

    ``cut_large = log(visible) * max(0, log(radius_px / 65))``: a circle cut by the frame
    edge loses evidence only when it is larger than any ball the robot follows -- the
    paper's robot stops at a 130 px box, a 65 px radius.  In the shared photos what the
    frame cuts is mostly lawn, wood or a lid far larger than that; a ball the robot
    turns towards is cut by the edge at the size of a ball and keeps its evidence.
    (``log(visible)`` alone scored 1.7 points of held-out recall better on the photos,
    which centre their balls, but cost balls at the frame edge: a 40 px ball 30 %
    outside the frame was rejected.)  Brightness and the yellow tint of a washed-out
    disk depend on the exposure -- the shared video's ball is dark against white
    cabinets -- and were left out for that reason.

    Parameters
    ----------
    fill, edge, roundness, visible : float, keyword-only
        Fractions 0..1 (logarithm of ``max(x, 0.02)``).
    green_red, emphasis : float, keyword-only
        Chromaticities of the mean colour.
    radius_px : float, keyword-only
        Circle radius in full-resolution pixels (logarithm and its square).
    washed : bool, keyword-only
        The candidate came from the over-exposed (washed-out) search.
    colour_spread : float, keyword-only
        Standard deviation of the chromaticity over the inner disk (logarithm and its
        square: felt has some texture, a flat colour is paint or print, and a disk that
        is mostly background spreads widely).
    texture : float, keyword-only
        Brightness detail over the inner disk relative to its brightness (logarithm:
        felt has a window of fine texture; a flat cap or a solid print has less, a
        halftone print more).  Used only through its ball range (:data:`UNWEIGHTED`).
    rim_contrast : float, keyword-only
        Largest chromaticity distance between the ball and a sector of the ring around
        it (logarithm: a ball differs from its surroundings somewhere, a dim patch cut
        out of a dim surface by the darkness threshold nowhere).  Used only through the
        low end of its ball range (:data:`UNWEIGHTED`, :data:`LOWER_ONLY`).

    Returns
    -------
    ndarray, shape (14,), float64
    """
    lr = math.log(max(radius_px, 1.0))
    ls = math.log(max(colour_spread, _SPREAD_FLOOR))
    lt = math.log(max(texture, _TEXTURE_FLOOR))
    lc = math.log(max(rim_contrast, _CONTRAST_FLOOR))
    return np.array(
        [
            math.log(max(fill, _FLOOR)),
            math.log(max(edge, _FLOOR)),
            math.log(max(roundness, _FLOOR)),
            green_red,
            green_red * green_red,
            emphasis,
            lr,
            lr * lr,
            math.log(max(visible, _FLOOR)) * max(0.0, lr - _LOG_CUT_RADIUS),
            1.0 if washed else 0.0,
            ls,
            ls * ls,
            lt,
            lc,
        ],
        dtype=np.float64,
    )


def fit_logistic(x: F64, y: npt.NDArray[np.bool_], *, l2: float = 1.0, max_iter: int = 100) -> F64:
    """L2-penalised logistic regression by Newton's method (iteratively reweighted least squares).

    Minimises ``sum(log(1 + exp(-s_i z_i . w))) + l2 / 2 * |w[1:]|^2`` with ``z_i = (1, x_i)``
    and ``s_i = +-1``; the intercept is not penalised.  The loss is strictly convex for
    ``l2 > 0``, so Newton's step ``H^-1 g`` converges quadratically from ``w = 0``
    (Hastie, Tibshirani, Friedman, *The Elements of Statistical Learning*, sec. 4.4.1).

    Parameters
    ----------
    x : ndarray, shape (N, K)
        Features (standardise them first so that one ``l2`` suits all).
    y : ndarray, shape (N,), bool
        Labels.
    l2 : float, keyword-only
        Penalty weight (>= 0; 0 may not converge on separable data).
    max_iter : int, keyword-only
        Newton steps at most.

    Returns
    -------
    ndarray, shape (K + 1,)
        ``[intercept, w_1 .. w_K]``.

    Raises
    ------
    ValueError
        On mismatched shapes, no samples of one class, or no convergence.
    """
    if x.ndim != 2 or y.shape != (x.shape[0],):
        raise ValueError(f"fit_logistic: need x (N, K) and y (N,), got {x.shape} and {y.shape}")
    if y.all() or not y.any():
        raise ValueError("fit_logistic: need samples of both classes")
    z = np.hstack([np.ones((len(x), 1)), x])
    t = y.astype(np.float64)
    penalty = np.full(z.shape[1], float(l2))
    penalty[0] = 0.0
    w = np.zeros(z.shape[1])
    for _ in range(max_iter):
        p = 0.5 * (1.0 + np.tanh(0.5 * (z @ w)))  # logistic, without overflow
        grad = z.T @ (p - t) + penalty * w
        hess = (z * (p * (1.0 - p))[:, None]).T @ z + np.diag(penalty)
        step = np.linalg.solve(hess, grad)
        w -= step
        if float(np.abs(step).max()) < 1e-10:
            return w
    raise ValueError(f"fit_logistic: Newton's method did not converge in {max_iter} steps")


@dataclass(frozen=True, slots=True, eq=False)
class BallModel:
    """A fitted logistic model of "this candidate is a tennis ball" (see the module notes).

    Parameters
    ----------
    features : tuple of str
        Must equal :data:`FEATURES`.
    mean, scale : ndarray, shape (K,)
        Standardisation of the features.
    low, high : ndarray, shape (K,)
        Range of each feature in training; inputs are clipped to it.
    weights : ndarray, shape (K + 1,)
        Intercept, then one weight per standardised feature.
    min_log_odds : float
        Least log-odds of a detection.
    ball_low, ball_high : ndarray, shape (K,)
        Range of each :data:`LIMITED` feature over the training balls (``-inf``, ``inf``
        for the others); beyond it, widened by :data:`LIMIT_MARGIN`, a candidate loses
        :data:`LIMIT_SLOPE` log-odds per unit (below it only, for :data:`LOWER_ONLY`).
    provenance : dict
        What it was fitted on and how (labels file and its sha256, counts, penalty,
        false-positive budget, the command).
    """

    features: tuple[str, ...]
    mean: F64
    scale: F64
    low: F64
    high: F64
    weights: F64
    min_log_odds: float
    ball_low: F64
    ball_high: F64
    provenance: Mapping[str, Any]
    _limit_low: F64 = field(init=False, repr=False)
    _limit_high: F64 = field(init=False, repr=False)

    def __post_init__(self) -> None:
        k = len(self.features)
        if self.features != FEATURES:
            raise BallModelError(f"BallModel: features must be {list(FEATURES)}, got {list(self.features)}")
        for name in ("mean", "scale", "low", "high", "ball_low", "ball_high"):
            if getattr(self, name).shape != (k,):
                raise BallModelError(
                    f"BallModel: {name} must have {k} values, got {getattr(self, name).shape}"
                )
        if self.weights.shape != (k + 1,):
            raise BallModelError(f"BallModel: weights must have {k + 1} values, got {self.weights.shape}")
        if not np.all(self.scale > 0):
            raise BallModelError("BallModel: every scale must be positive")
        finite = np.isfinite(self.ball_low) & np.isfinite(self.ball_high)
        margin = np.where(finite, LIMIT_MARGIN * (np.where(finite, self.ball_high - self.ball_low, 0.0)), 0.0)
        lower_only = np.array([f in LOWER_ONLY for f in self.features])
        object.__setattr__(self, "_limit_low", self.ball_low - margin)
        object.__setattr__(self, "_limit_high", np.where(lower_only, np.inf, self.ball_high + margin))

    def log_odds(self, x: F64) -> float:
        """Log-odds that a candidate with features ``x`` (shape (K,)) is a ball."""
        return float(self.log_odds_many(x.reshape(1, -1))[0])

    def log_odds_many(self, x: F64) -> F64:
        """Log-odds of many candidates, ``x`` shape (N, K) -> (N,).

        The weighed evidence of the features clipped to their training range, minus
        :data:`LIMIT_SLOPE` per unit a :data:`LIMITED` feature lies beyond the balls' range.
        """
        z = (np.clip(x, self.low, self.high) - self.mean) / self.scale
        beyond = np.maximum(x - self._limit_high, 0.0) + np.maximum(self._limit_low - x, 0.0)
        out: F64 = self.weights[0] + z @ self.weights[1:] - LIMIT_SLOPE * beyond.sum(axis=1)
        return out

    def with_threshold(self, min_log_odds: float) -> BallModel:
        """The same model with another detection threshold."""
        return BallModel(
            self.features,
            self.mean,
            self.scale,
            self.low,
            self.high,
            self.weights,
            min_log_odds,
            self.ball_low,
            self.ball_high,
            self.provenance,
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (see :meth:`from_dict`)."""
        return {
            "format": "fuzzytrack-ball-model/1",
            "features": list(self.features),
            "mean": self.mean.tolist(),
            "scale": self.scale.tolist(),
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "weights": self.weights.tolist(),
            "min_log_odds": self.min_log_odds,
            "ball_range": {
                name: [float(self.ball_low[k]), float(self.ball_high[k])]
                for k, name in enumerate(self.features)
                if name in LIMITED
            },
            "provenance": dict(self.provenance),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "<dict>") -> BallModel:
        """Read a model written by :meth:`to_dict`; errors name ``source`` and the field."""
        if data.get("format") != "fuzzytrack-ball-model/1":
            raise BallModelError(
                f"{source}: field 'format' must be 'fuzzytrack-ball-model/1', got {data.get('format')!r}"
            )
        k = len(FEATURES)

        def vec(name: str, n: int) -> F64:
            raw = data.get(name)
            if (
                not isinstance(raw, Sequence)
                or len(raw) != n
                or not all(isinstance(v, (int, float)) for v in raw)
            ):
                raise BallModelError(f"{source}: field {name!r} must be a list of {n} numbers")
            arr = np.array(raw, dtype=np.float64)
            if not np.all(np.isfinite(arr)):
                raise BallModelError(f"{source}: field {name!r} holds a non-finite number")
            return arr

        feats = data.get("features")
        if not isinstance(feats, list) or tuple(feats) != FEATURES:
            raise BallModelError(f"{source}: field 'features' must be {list(FEATURES)}, got {feats!r}")
        thr = data.get("min_log_odds")
        if not isinstance(thr, (int, float)) or not math.isfinite(thr):
            raise BallModelError(f"{source}: field 'min_log_odds' must be a finite number, got {thr!r}")
        ball_low, ball_high = np.full(k, -np.inf), np.full(k, np.inf)
        ranges = data.get("ball_range")
        if not isinstance(ranges, Mapping) or set(ranges) != set(LIMITED):
            raise BallModelError(
                f"{source}: field 'ball_range' must map {list(LIMITED)} to [low, high], got {ranges!r}"
            )
        for name in LIMITED:
            pair = ranges[name]
            if (
                not isinstance(pair, Sequence)
                or len(pair) != 2
                or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in pair)
                or pair[0] > pair[1]
            ):
                raise BallModelError(f"{source}: field 'ball_range.{name}' must be [low, high], got {pair!r}")
            ball_low[FEATURES.index(name)], ball_high[FEATURES.index(name)] = pair
        prov = data.get("provenance", {})
        if not isinstance(prov, Mapping):
            raise BallModelError(f"{source}: field 'provenance' must be an object")
        try:
            return cls(
                FEATURES,
                vec("mean", k),
                vec("scale", k),
                vec("low", k),
                vec("high", k),
                vec("weights", k + 1),
                float(thr),
                ball_low,
                ball_high,
                dict(prov),
            )
        except BallModelError as exc:
            raise BallModelError(f"{source}: {exc}") from None

    def save(self, path: str | Path) -> None:
        """Write the model as JSON (a banner in ``provenance`` says how it was made)."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> BallModel:
        """Read a model file; a missing, unreadable or malformed file is a :class:`BallModelError`."""
        p = Path(path)
        try:
            data = json.loads(p.read_text(encoding="utf-8"))
        except OSError as exc:
            raise BallModelError(f"{p}: cannot read the ball model: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise BallModelError(f"{p} line {exc.lineno}: not JSON: {exc.msg}") from None
        if not isinstance(data, dict):
            raise BallModelError(f"{p}: expected a JSON object")
        return cls.from_dict(data, source=str(p))


@functools.cache
def default_ball_model() -> BallModel:
    """The model shipped in ``vision/data/ball_model.json`` (fitted on the shared tennis photos)."""
    text = resources.files("vision").joinpath("data/ball_model.json").read_text(encoding="utf-8")
    return BallModel.from_dict(json.loads(text), source="vision/data/ball_model.json")
