"""Defuzzifiers and the explicit sampling of the output universe.

Integral defuzzifiers (``centroid``, ``bisector``, ``mom``, ``som``, ``lom``) work on
the aggregated output set sampled at a fixed set of points, and the points differ
between engines, so fuzzytrack makes them explicit per output (:class:`Defuzzifier`):

* ``sampling="endpoints"`` (MATLAB, ``.fis``): ``resolution`` points from ``min`` to
  ``max`` inclusive, ``numpy.linspace(min, max, resolution)``; MATLAB uses 101.
* ``sampling="midpoints"`` (fuzzylite, ``.fll``/``.fcl``): ``resolution`` midpoints
  ``min + (i + 0.5) (max - min) / resolution`` for ``i = 0 .. resolution - 1``.
* ``sampling="left"`` (jFuzzyLogic's ``DefuzzifierContinuous``, ``.fcl`` files in its
  dialect): ``resolution`` points ``min + i (max - min) / resolution`` for
  ``i = 0 .. resolution - 1`` (``min`` included, ``max`` not); jFuzzyLogic uses 1,000.

``resolution`` is at most :data:`MAX_RESOLUTION` (a rule file asking for more is refused:
the sampled path holds ``resolution`` samples per evaluated point).

The discrete centroid is ``sum(y mu(y)) / sum(mu(y))`` in both.  The other methods also
follow their source: with ``endpoints`` (MATLAB's ``defuzz``) the bisector is the first
sample where the running sum reaches half the total, ``mom`` the mean of all samples at
the maximum, ``som``/``lom`` the maximum sample of smallest/largest *absolute* value;
with ``midpoints`` (fuzzylite) the bisector balances areas from both ends, ``mom`` is the
middle of the first plateau of maxima, ``som``/``lom`` its first/last sample, maxima
compared within fuzzylite's ``macheps = 1e-6``.

``sampling="skfuzzy"`` (scikit-fuzzy's ``ControlSystemSimulation``): the same
``resolution`` end points as MATLAB, but integrated as scikit-fuzzy does
(:func:`defuzzify_skfuzzy`): each term concluded by a rule adds the points where its
sampled membership crosses its cut level, the aggregated set ``max_t min(a_t, m_t)`` is
read at those points too, and the centroid and bisector integrate the piecewise-linear
set through them exactly (trapezoids); ``mom``/``som``/``lom`` are the mean/smallest/
largest of those points at the maximum.  It needs each term's cut, not only the
aggregated samples, so :func:`defuzzify_sampled` does not take it.

Weighted defuzzifiers (``wtaver``, ``wtsum``) need no sampling: ``sum(w z) / sum(w)``
and ``sum(w z)`` over the rules' firing strengths ``w`` and output values ``z``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

__all__ = [
    "FUZZYLITE_MACHEPS",
    "INTEGRAL_METHODS",
    "MAX_RESOLUTION",
    "WEIGHTED_METHODS",
    "Defuzzifier",
    "Sampling",
    "defuzzify_sampled",
    "defuzzify_skfuzzy",
    "sample_points",
]

FloatArray = npt.NDArray[np.float64]
Sampling = Literal["endpoints", "midpoints", "skfuzzy", "left"]
SAMPLINGS: Final[tuple[str, ...]] = ("endpoints", "midpoints", "skfuzzy", "left")

INTEGRAL_METHODS: Final[tuple[str, ...]] = ("centroid", "bisector", "mom", "som", "lom")
WEIGHTED_METHODS: Final[tuple[str, ...]] = ("wtaver", "wtsum")

#: Largest number of output samples a defuzzifier may ask for (MATLAB uses 101, fuzzylite
#: 100 or 1,000, jFuzzyLogic 1,000); beyond it memory, not accuracy, is what grows.
MAX_RESOLUTION: Final[int] = 10_000

#: fuzzylite compares floating-point values within this tolerance (``fl::fuzzylite::macheps``).
FUZZYLITE_MACHEPS: Final[float] = 1e-6


@dataclass(frozen=True, slots=True)
class Defuzzifier:
    """How one output is defuzzified.

    Parameters
    ----------
    method : str
        One of :data:`INTEGRAL_METHODS` or :data:`WEIGHTED_METHODS`.
    resolution : int
        Number of sample points of the output universe (integral methods only).
    sampling : {'endpoints', 'midpoints', 'skfuzzy', 'left'}
        Where the samples lie and how they are integrated (see the module docstring).
    """

    method: str = "centroid"
    resolution: int = 101
    sampling: Sampling = "endpoints"

    def __post_init__(self) -> None:
        if self.method not in INTEGRAL_METHODS + WEIGHTED_METHODS:
            raise ValueError(
                f"unknown defuzzifier {self.method!r}; expected one of "
                f"{', '.join(INTEGRAL_METHODS + WEIGHTED_METHODS)}"
            )
        if self.sampling not in SAMPLINGS:
            raise ValueError(f"sampling must be one of {', '.join(SAMPLINGS)}, got {self.sampling!r}")
        try:
            ok = int(self.resolution) == self.resolution and 2 <= self.resolution <= MAX_RESOLUTION
        except (TypeError, ValueError, OverflowError):
            ok = False
        if not ok:
            raise ValueError(
                f"defuzzifier resolution must be an integer from 2 to {MAX_RESOLUTION:,}, "
                f"got {self.resolution!r}"
            )

    @property
    def is_integral(self) -> bool:
        """True for the methods that sample the aggregated output set."""
        return self.method in INTEGRAL_METHODS

    def points(self, lo: float, hi: float) -> FloatArray:
        """The sample points over ``[lo, hi]``, shape (resolution,)."""
        return sample_points(lo, hi, self.resolution, self.sampling)


def sample_points(lo: float, hi: float, resolution: int, sampling: Sampling) -> FloatArray:
    """Sample points of an output universe, shape (resolution,); see the module docstring."""
    if sampling in ("endpoints", "skfuzzy"):
        return np.linspace(lo, hi, int(resolution))
    dx = (hi - lo) / resolution
    offset = 0.0 if sampling == "left" else 0.5
    return lo + (np.arange(int(resolution), dtype=np.float64) + offset) * dx


def defuzzify_sampled(method: str, y: FloatArray, mu: FloatArray, sampling: Sampling) -> FloatArray:
    """Defuzzify sampled output sets.

    Parameters
    ----------
    method : str
        One of :data:`INTEGRAL_METHODS`.
    y : ndarray, shape (N,)
        Sample points.
    mu : ndarray, shape (P, N)
        Aggregated membership at the samples, one row per input point.
    sampling : {'endpoints', 'midpoints', 'left'}
        Selects MATLAB's (``endpoints``) or fuzzylite's conventions (the others; jFuzzyLogic's
        centroid is the same discrete centroid).

    Returns
    -------
    ndarray, shape (P,)
        Crisp values; NaN where the set is empty (zero area or zero maximum).
    """
    if sampling == "skfuzzy":
        raise ValueError("scikit-fuzzy's integration needs each term's cut: use defuzzify_skfuzzy")
    total = mu.sum(axis=1)
    empty = ~(total > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        if method == "centroid":
            out = (mu @ y) / total
        elif method == "bisector":
            out = _bisector_matlab(y, mu, total) if sampling == "endpoints" else _bisector_fuzzylite(y, mu)
        elif method in ("mom", "som", "lom"):
            if sampling == "endpoints":
                out = _maxima_matlab(method, y, mu)
            else:
                out = _maxima_fuzzylite(method, y, mu)
        else:
            raise ValueError(f"{method!r} is not an integral defuzzifier")
    return np.where(empty, np.nan, out)


def _bisector_matlab(y: FloatArray, mu: FloatArray, total: FloatArray) -> FloatArray:
    # MATLAB defuzz.m: the first sample where the running sum reaches half the total.
    running = np.cumsum(mu, axis=1)
    idx = np.argmax(running >= (total / 2.0)[:, None], axis=1)
    return np.asarray(y[idx], dtype=np.float64)


def _bisector_fuzzylite(y: FloatArray, mu: FloatArray) -> FloatArray:
    # fuzzylite Bisector: add samples from the left while the left area <= the right area,
    # otherwise from the right, then interpolate between the last two samples taken.
    p, n = mu.shape
    left = np.zeros(p, dtype=np.intp)
    right = np.zeros(p, dtype=np.intp)
    left_area = np.zeros(p)
    right_area = np.zeros(p)
    x_left = np.full(p, y[0])
    x_right = np.full(p, y[-1])
    rows = np.arange(p)
    for _ in range(n):
        go_left = left_area <= right_area
        li = np.minimum(left, n - 1)
        ri = np.maximum(n - 1 - right, 0)
        x_left = np.where(go_left, y[li], x_left)
        left_area = np.where(go_left, left_area + mu[rows, li], left_area)
        x_right = np.where(go_left, x_right, y[ri])
        right_area = np.where(go_left, right_area, right_area + mu[rows, ri])
        left = left + go_left
        right = right + ~go_left
    return np.asarray(
        (left_area * x_right + right_area * x_left) / (left_area + right_area), dtype=np.float64
    )


def _maxima_matlab(method: str, y: FloatArray, mu: FloatArray) -> FloatArray:
    peak = mu.max(axis=1, keepdims=True)
    at_max = (mu == peak) & (peak > 0)
    if method == "mom":
        return np.asarray((at_max * y).sum(axis=1) / at_max.sum(axis=1), dtype=np.float64)
    mag = np.abs(y)[None, :]
    if method == "som":
        idx = np.argmin(np.where(at_max, mag, np.inf), axis=1)
    else:
        idx = np.argmax(np.where(at_max, mag, -np.inf), axis=1)
    return np.asarray(y[idx], dtype=np.float64)


def _maxima_fuzzylite(method: str, y: FloatArray, mu: FloatArray) -> FloatArray:
    eps = FUZZYLITE_MACHEPS
    p, n = mu.shape
    ymax = np.full(p, -np.inf)
    x_small = np.full(p, np.nan)
    x_large = np.full(p, np.nan)
    same_plateau = np.zeros(p, dtype=bool)
    for i in range(n):
        v = mu[:, i]
        close = np.abs(v - ymax) < eps
        greater = (v > ymax) & ~close
        if method == "mom":
            extend = close & same_plateau & ~greater
            lower = (v < ymax) & ~close
            x_small = np.where(greater, y[i], x_small)
            x_large = np.where(greater | extend, y[i], x_large)
            same_plateau = np.where(greater, True, np.where(lower, False, same_plateau))
        elif method == "som":
            x_small = np.where(greater, y[i], x_small)
        else:  # lom: the last sample not below the maximum
            x_large = np.where(greater | close, y[i], x_large)
        ymax = np.where(greater, v, ymax)
    if method == "mom":
        return np.asarray((x_small + x_large) / 2.0, dtype=np.float64)
    return x_small if method == "som" else x_large


def defuzzify_skfuzzy(method: str, y: FloatArray, cuts: FloatArray, samples: FloatArray) -> FloatArray:
    """Defuzzify as scikit-fuzzy 0.5's ``CrispValueCalculator`` does (module docstring).

    Parameters
    ----------
    method : str
        One of :data:`INTEGRAL_METHODS`.
    y : ndarray, shape (N,)
        The output universe (increasing).
    cuts : ndarray, shape (T, P)
        Activation of each term concluded by some rule (its cut level), per input point.
    samples : ndarray, shape (T, N)
        Each of those terms' membership at ``y``.

    Returns
    -------
    ndarray, shape (P,)
        Crisp values; NaN where the aggregated set is empty (scikit-fuzzy raises there).
    """
    if method not in INTEGRAL_METHODS:
        raise ValueError(f"{method!r} is not an integral defuzzifier")
    n_pts = cuts.shape[1]
    out = np.empty(n_pts)
    # Per point the upsampled universe has up to N + T (N - 1) points; blocks keep it small.
    step = max(1, (1 << 17) // max(1, y.size * (1 + samples.shape[0])))
    for start in range(0, n_pts, step):
        stop = min(n_pts, start + step)
        out[start:stop] = _skfuzzy_block(method, y, cuts[:, start:stop], samples)
    return out


def _skfuzzy_block(method: str, y: FloatArray, cuts: FloatArray, samples: FloatArray) -> FloatArray:
    n_terms, n = samples.shape
    p = cuts.shape[1]
    dy = y[1:] - y[:-1]
    parts: list[FloatArray] = []
    for t in range(n_terms):
        # Only a segment where the term changes can cross a cut level.
        j = np.flatnonzero(samples[t, :-1] != samples[t, 1:])
        m0, m1 = samples[t, j][None, :], samples[t, j + 1][None, :]
        c = cuts[t][:, None]
        # skfuzzy's _interp_universe_fast: segments where "mf >= cut" changes (">" for a
        # zero cut), the crossing by linear interpolation, in its order of operations.
        cross = np.where(c == 0.0, (m0 > c) != (m1 > c), (m0 >= c) != (m1 >= c))
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = y[j][None, :] + (c - m0) * dy[j][None, :] / (m1 - m0)
        parts.append(np.where(cross, xc, np.nan))
    xc = np.concatenate(parts, axis=1) if parts else np.zeros((p, 0))
    xs = np.concatenate([np.broadcast_to(y, (p, n)), xc], axis=1)
    xs.sort(axis=1)  # NaN last
    # numpy.union1d: distinct points only; the missing ones move to the end as copies of
    # the last point (zero-width segments, which every formula below skips).
    valid = ~np.isnan(xs)
    valid[:, 1:] &= xs[:, 1:] != xs[:, :-1]
    order = np.argsort(~valid, axis=1, kind="stable")
    xs = np.take_along_axis(xs, order, axis=1)
    valid = np.take_along_axis(valid, order, axis=1)
    count = valid.sum(axis=1)
    last = xs[np.arange(p), count - 1]
    xs = np.where(valid, xs, last[:, None])
    mu = np.zeros_like(xs)
    for t in range(n_terms):
        if not cuts[t].any():
            continue  # min(0, mu) adds nothing to a max of non-negative sets
        term = np.interp(xs, y, samples[t], left=0.0, right=0.0)
        np.maximum(mu, np.minimum(cuts[t][:, None], term), out=mu)
    empty = ~(mu.sum(axis=1) > 0)  # skfuzzy: "mfx.sum() == 0" raises EmptyMembershipError
    with np.errstate(divide="ignore", invalid="ignore"):
        if method == "centroid":
            res = _skfuzzy_centroid(xs, mu)
        elif method == "bisector":
            res = _skfuzzy_bisector(xs, mu)
        else:
            peak = mu.max(axis=1, keepdims=True)
            at = (mu == peak) & valid
            if method == "mom":
                res = (np.where(at, xs, 0.0)).sum(axis=1) / at.sum(axis=1)
            elif method == "som":
                res = np.where(at, xs, np.inf).min(axis=1)
            else:
                res = np.where(at, xs, -np.inf).max(axis=1)
    return np.where(empty, np.nan, res)


def _segments(xs: FloatArray, mu: FloatArray) -> tuple[FloatArray, ...]:
    x1, x2 = xs[:, :-1], xs[:, 1:]
    y1, y2 = mu[:, :-1], mu[:, 1:]
    skip = ((y1 == 0.0) & (y2 == 0.0)) | (x1 == x2)
    area = np.where(skip, 0.0, 0.5 * (x2 - x1) * (y1 + y2))
    return x1, x2, y1, y2, skip, area


def _skfuzzy_centroid(xs: FloatArray, mu: FloatArray) -> FloatArray:
    # Each trapezoid's moment about 0: (x2 - x1) (x1 (2 y1 + y2) + x2 (y1 + 2 y2)) / 6,
    # the same as skfuzzy's rectangle/triangle/trapezoid cases.
    x1, x2, y1, y2, skip, area = _segments(xs, mu)
    moment = np.where(skip, 0.0, (x2 - x1) * (x1 * (2.0 * y1 + y2) + x2 * (y1 + 2.0 * y2)) / 6.0)
    return np.asarray(moment.sum(axis=1) / np.fmax(area.sum(axis=1), np.finfo(float).eps), dtype=np.float64)


def _skfuzzy_bisector(xs: FloatArray, mu: FloatArray) -> FloatArray:
    x1, x2, y1, y2, skip, area = _segments(xs, mu)
    total = area.sum(axis=1)
    # skfuzzy keeps 0 as the running area of a skipped segment (its accum_area list), which
    # matters only when the segment before the bisecting one is skipped.
    acc = np.where(skip, 0.0, np.cumsum(area, axis=1))
    rows = np.arange(xs.shape[0])
    idx = np.argmax(acc >= (total / 2.0)[:, None], axis=1)
    before = np.where(idx > 0, acc[rows, np.maximum(idx - 1, 0)], 0.0)
    sub = total / 2.0 - before
    a, b = x1[rows, idx], x2[rows, idx]
    ya, yb = y1[rows, idx], y2[rows, idx]
    w = b - a
    slope = (yb - ya) / w
    rect = sub / ya + a
    rise = a + np.sqrt(2.0 * sub * w / yb)
    fall = b - np.sqrt(w * w - 2.0 * sub * w / ya)
    trap = a - (ya - np.sqrt(ya * ya + 2.0 * slope * sub)) / slope
    res = np.where(ya == yb, rect, np.where(ya == 0.0, rise, np.where(yb == 0.0, fall, trap)))
    return np.asarray(res, dtype=np.float64)
