"""Statistics of experiment results, from :mod:`scipy.stats`.

* :func:`estimate` — mean or median with a percentile-bootstrap 95 % CI
  (:func:`scipy.stats.bootstrap`, seeded) and ``n``;
* :func:`success_rate` — ``k`` of ``n`` with the Wilson score interval
  (:meth:`scipy.stats.binomtest(...).proportion_ci <scipy.stats.binomtest>`);
* :func:`km_median` — Kaplan-Meier median of right-censored times
  (:func:`scipy.stats.ecdf` on :class:`scipy.stats.CensoredData`): the time by which
  half the runs have succeeded, NaN when fewer than half ever do;
* :func:`paired` — two controllers on the same runs: median paired difference ``a - b``
  with its bootstrap CI, the Wilcoxon signed-rank p-value (:func:`scipy.stats.wilcoxon`,
  zero differences dropped) and Cliff's delta ``P(a > b) - P(a < b)`` over all pairs
  across the two samples, computed as ``2 U / (n m) - 1`` from
  :func:`scipy.stats.mannwhitneyu`'s ``U``;
* :func:`holm` — Holm's step-down adjustment across a table of p-values (scipy has no
  Holm; it is three lines: sort, multiply the ``i``-th smallest by ``m - i``, keep it
  monotone, cap at 1).

Pairs where either value is missing (NaN) are left out and ``n`` says how many remain.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import stats

__all__ = [
    "CONFIDENCE",
    "Estimate",
    "PairedResult",
    "SuccessRate",
    "estimate",
    "holm",
    "km_median",
    "paired",
    "success_rate",
]

#: Confidence level of every interval.
CONFIDENCE = 0.95
#: Bootstrap resamples (percentile method).
N_RESAMPLES = 2000


@dataclass(frozen=True, slots=True)
class Estimate:
    """A point estimate with its CI over ``n`` values."""

    estimate: float
    ci_low: float
    ci_high: float
    n: int


@dataclass(frozen=True, slots=True)
class SuccessRate:
    """``successes`` of ``n`` with the Wilson interval of the rate."""

    successes: int
    n: int
    rate: float
    ci_low: float
    ci_high: float


@dataclass(frozen=True, slots=True)
class PairedResult:
    """Paired comparison of ``a`` against ``b`` (differences ``a - b``)."""

    median_diff: float
    ci_low: float
    ci_high: float
    p_value: float
    effect_size: float
    n: int


def _clean(values: npt.ArrayLike) -> npt.NDArray[np.float64]:
    v = np.asarray(values, dtype=float).ravel()
    return v[np.isfinite(v)]


def _bootstrap(v: npt.NDArray[np.float64], statistic: str, seed: int) -> tuple[float, float]:
    if v.size < 2:
        return math.nan, math.nan
    if np.all(v == v[0]):
        return float(v[0]), float(v[0])
    fn = np.mean if statistic == "mean" else np.median
    res = stats.bootstrap(
        (v,),
        fn,
        confidence_level=CONFIDENCE,
        n_resamples=N_RESAMPLES,
        method="percentile",
        vectorized=True,
        axis=-1,
        rng=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def estimate(values: npt.ArrayLike, *, statistic: str = "mean", seed: int = 0) -> Estimate:
    """Mean or median of the finite ``values`` with a bootstrap 95 % CI (NaN CI for fewer than 2)."""
    if statistic not in ("mean", "median"):
        raise ValueError(f"statistic must be 'mean' or 'median', got {statistic!r}")
    v = _clean(values)
    if v.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    point = float(np.mean(v) if statistic == "mean" else np.median(v))
    lo, hi = _bootstrap(v, statistic, seed)
    return Estimate(point, lo, hi, int(v.size))


def success_rate(success: npt.ArrayLike) -> SuccessRate:
    """Share of True values with the Wilson 95 % interval."""
    s = np.asarray(success, dtype=bool).ravel()
    n, k = int(s.size), int(np.count_nonzero(s))
    if n == 0:
        return SuccessRate(0, 0, math.nan, math.nan, math.nan)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=CONFIDENCE, method="wilson")
    return SuccessRate(k, n, k / n, float(ci.low), float(ci.high))


def km_median(times: npt.ArrayLike, observed: npt.ArrayLike, censor_at: npt.ArrayLike) -> float:
    """Kaplan-Meier median of times to an event, right-censored where not ``observed``.

    Parameters
    ----------
    times : array
        Event times where observed (other entries are ignored).
    observed : array of bool
        Whether the event happened in the run.
    censor_at : array
        The time each unobserved run was censored at (its duration).
    """
    t = np.asarray(times, dtype=float).ravel()
    ok = np.asarray(observed, dtype=bool).ravel()
    c = np.broadcast_to(np.asarray(censor_at, dtype=float), t.shape)
    if not ok.any():
        return math.nan
    data = stats.CensoredData(uncensored=t[ok], right=c[~ok])
    sf = stats.ecdf(data).sf
    below = np.nonzero(sf.probabilities <= 0.5)[0]
    return float(sf.quantiles[below[0]]) if below.size else math.nan


def paired(a: npt.ArrayLike, b: npt.ArrayLike, *, seed: int = 0) -> PairedResult:
    """Compare ``a`` with ``b`` on the same runs (equal length; pairs with a NaN are dropped)."""
    x = np.asarray(a, dtype=float).ravel()
    y = np.asarray(b, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired: samples differ in length ({x.size} and {y.size})")
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = int(x.size)
    if n == 0:
        return PairedResult(math.nan, math.nan, math.nan, math.nan, math.nan, 0)
    d = x - y
    lo, hi = _bootstrap(d, "median", seed)
    if np.count_nonzero(d) == 0:
        p = 1.0
    else:
        p = float(stats.wilcoxon(d).pvalue)
    u = float(stats.mannwhitneyu(x, y).statistic)
    delta = 2.0 * u / (n * n) - 1.0
    return PairedResult(float(np.median(d)), lo, hi, p, delta, n)


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm-adjusted p-values (NaN entries stay NaN and do not count toward ``m``)."""
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    idx = np.nonzero(np.isfinite(p))[0]
    m = idx.size
    if m == 0:
        return out.tolist()
    order = idx[np.argsort(p[idx], kind="stable")]
    adj = np.minimum(1.0, np.maximum.accumulate(p[order] * (m - np.arange(m))))
    out[order] = adj
    return out.tolist()
