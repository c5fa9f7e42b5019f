"""Circular block bootstrap of per-frame series: 95 % CIs for metrics of one autocorrelated run.

Consecutive frames of a run are not independent (the ball moves smoothly, the
controller holds a command for many frames), so an i.i.d. bootstrap over frames gives
intervals that are far too narrow.  The circular block bootstrap (Politis and Romano,
1992) resamples whole blocks of ``block`` consecutive frames, wrapping at the end so
that every frame is equally likely to be drawn, and keeps the dependence inside a
block.  Blocks of about one second hold a control loop's memory (the longest re-centring
or turn takes about that long).

Every metric here is a ratio of sums over frames, ``f(sum(num) / sum(den))`` (``den``
absent: the sum itself), so one resampling of frame indices serves all of them and a
metric over "frames with the ball seen" stays correct inside a resample (both sums are
taken over the same drawn frames).

The draws follow ``arch.bootstrap.CircularBlockBootstrap`` exactly (per replicate:
``ceil(n / block)`` block starts from ``rng.integers(n)``, blocks laid end to end,
indices mod ``n``, cut to ``n``), so the same seed gives the same replicates; the
percentile interval is that of ``conf_int(method="percentile")``.  ``tests`` check
both against ``arch``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "CONFIDENCE",
    "N_RESAMPLES",
    "Interval",
    "block_length",
    "circular_block_indices",
    "ratio_interval",
]

#: Confidence level of every interval.
CONFIDENCE = 0.95
#: Bootstrap replicates per interval.
N_RESAMPLES = 2000


@dataclass(frozen=True, slots=True)
class Interval:
    """A point estimate with its block-bootstrap CI.

    Parameters
    ----------
    estimate : float
        The statistic on the data as logged (NaN when undefined, e.g. no frame with the ball).
    ci_low, ci_high : float
        Percentile interval at :data:`CONFIDENCE` (NaN when fewer than two items).
    n : int
        Number of items (frames, or segments) resampled.
    block : int
        Block length in items.
    """

    estimate: float
    ci_low: float
    ci_high: float
    n: int
    block: int

    def format(self, spec: str = ".2f") -> str:
        """``estimate [low, high]``, or ``n/a`` for an undefined estimate."""
        if math.isnan(self.estimate):
            return "n/a"
        if math.isnan(self.ci_low):
            return f"{self.estimate:{spec}} [no CI]"
        return f"{self.estimate:{spec}} [{self.ci_low:{spec}}, {self.ci_high:{spec}}]"


def block_length(t_s: npt.ArrayLike, *, seconds: float = 1.0) -> int:
    """Frames in a block of about ``seconds``: ``round(seconds / median frame period)``, at least 1.

    Parameters
    ----------
    t_s : array, shape (n,)
        Frame times in seconds.
    seconds : float
        Block duration.
    """
    t = np.asarray(t_s, dtype=float)
    if t.size < 2:
        return 1
    dt = float(np.median(np.diff(t)))
    if not math.isfinite(dt) or dt <= 0:
        return 1
    return int(min(t.size, max(1, round(seconds / dt))))


def circular_block_indices(
    n: int, block: int, *, reps: int, rng: np.random.Generator
) -> npt.NDArray[np.int64]:
    """Resampled frame indices of the circular block bootstrap, shape ``(reps, n)``.

    Parameters
    ----------
    n : int
        Series length.
    block : int
        Block length (1 gives the ordinary i.i.d. bootstrap).
    reps : int
        Replicates.
    rng : numpy.random.Generator
        Consumed exactly as ``arch.bootstrap.CircularBlockBootstrap`` does.
    """
    if n < 1 or block < 1:
        raise ValueError(f"circular block bootstrap needs n >= 1 and block >= 1, got n={n}, block={block}")
    blocks = -(-n // block)
    offsets = np.arange(block, dtype=np.int64)
    out = np.empty((reps, n), dtype=np.int64)
    for r in range(reps):
        # One draw per replicate, as arch does: drawing all replicates at once would
        # consume the generator differently (numpy buffers 32-bit draws per call).
        starts = rng.integers(n, size=blocks)
        out[r] = ((starts[:, None] + offsets).ravel() % n)[:n]
    return out


def _percentile(values: npt.NDArray[np.float64], confidence: float) -> tuple[float, float]:
    v = values[np.isfinite(values)]
    if v.size == 0:
        return math.nan, math.nan
    a = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(v, [a, 100 - a])
    return float(lo), float(hi)


def ratio_interval(
    num: npt.ArrayLike,
    den: npt.ArrayLike | None = None,
    *,
    block: int,
    transform: Callable[[npt.NDArray[np.float64]], npt.NDArray[np.float64]] | None = None,
    reps: int = N_RESAMPLES,
    seed: int = 0,
    confidence: float = CONFIDENCE,
) -> Interval:
    """``transform(sum(num) / sum(den))`` with its circular-block-bootstrap percentile CI.

    Parameters
    ----------
    num : array, shape (n,)
        Per-frame numerator contributions.
    den : array, shape (n,), optional
        Per-frame denominator contributions; without it the statistic is ``sum(num)``.
    block : int
        Block length in frames (:func:`block_length`).
    transform : callable, optional
        Applied elementwise to the ratio (``np.sqrt`` for an RMS).
    reps, seed, confidence
        Replicates, seed of ``numpy.random.default_rng``, confidence level.

    Returns
    -------
    Interval
        NaN estimate when ``sum(den)`` is zero; replicates with a zero denominator are
        left out of the percentiles.
    """
    a = np.asarray(num, dtype=float).ravel()
    b = np.ones_like(a) if den is None else np.asarray(den, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"numerator and denominator differ in length ({a.size} and {b.size})")
    n = int(a.size)
    block = int(min(max(block, 1), max(n, 1)))

    def stat(sa: npt.NDArray[np.float64], sb: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        with np.errstate(divide="ignore", invalid="ignore"):
            r = sa if den is None else np.where(sb != 0, sa / np.where(sb != 0, sb, 1.0), np.nan)
        return transform(r) if transform is not None else r

    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, block)
    point = float(stat(np.array([a.sum()]), np.array([b.sum()]))[0])
    if n < 2 or math.isnan(point):
        return Interval(point, math.nan, math.nan, n, block)
    idx = circular_block_indices(n, block, reps=reps, rng=np.random.default_rng(seed))
    reps_v = stat(a[idx].sum(axis=1), b[idx].sum(axis=1))
    lo, hi = _percentile(np.asarray(reps_v, dtype=float), confidence)
    return Interval(point, lo, hi, n, block)
