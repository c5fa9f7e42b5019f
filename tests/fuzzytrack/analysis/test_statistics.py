"""fuzzytrack.analysis.statistics against scipy.stats and hand-worked values on fixed data."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from fuzzytrack.analysis.statistics import estimate, holm, km_median, paired, success_rate

A = np.array([3.1, 2.4, 5.0, 4.4, 3.9, 2.2, 6.1, 3.3, 4.8, 2.9, 3.6, 5.2])
B = np.array([3.4, 2.9, 4.1, 5.0, 4.5, 2.8, 6.9, 3.0, 5.5, 3.9, 4.4, 5.1])


def test_estimate_is_scipy_bootstrap() -> None:
    e = estimate(A, statistic="mean", seed=4)
    ref = stats.bootstrap(
        (A,), np.mean, n_resamples=2000, method="percentile", rng=np.random.default_rng(4), vectorized=True
    )
    assert e.estimate == pytest.approx(A.mean())
    assert (e.ci_low, e.ci_high) == pytest.approx((ref.confidence_interval.low, ref.confidence_interval.high))
    assert e.n == 12 and e.ci_low < e.estimate < e.ci_high
    # NaN values are left out and counted out of n; a constant sample has a zero-width CI.
    assert estimate([1.0, math.nan, 1.0]).n == 2
    assert (estimate([2.0, 2.0]).ci_low, estimate([2.0, 2.0]).ci_high) == (2.0, 2.0)


def test_wilson_interval_by_formula() -> None:
    s = success_rate([True] * 14 + [False] * 6)
    # Wilson: (p + z^2/2n +- z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), p = 0.7, n = 20.
    z = stats.norm.ppf(0.975)
    p, n = 0.7, 20
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert (s.successes, s.n, s.rate) == (14, 20, 0.7)
    assert (s.ci_low, s.ci_high) == pytest.approx((centre - half, centre + half))


def test_paired_wilcoxon_and_cliffs_delta() -> None:
    r = paired(A, B, seed=1)
    d = A - B
    assert r.median_diff == pytest.approx(np.median(d))
    assert r.p_value == pytest.approx(stats.wilcoxon(d).pvalue)
    # Cliff's delta by its definition over all 144 cross pairs.
    gt = sum(a > b for a in A for b in B)
    lt = sum(a < b for a in A for b in B)
    assert r.effect_size == pytest.approx((gt - lt) / 144)
    assert r.ci_low <= r.median_diff <= r.ci_high and r.n == 12
    # Pairs with a missing value are dropped; identical samples have p = 1.
    assert paired([1.0, math.nan, 3.0], [1.0, 2.0, 2.0]).n == 2
    assert paired(A, A).p_value == 1.0


def test_holm_by_hand() -> None:
    # Sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04 -> monotone 0.06.
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    out = holm([0.5, math.nan, 0.9])
    assert math.isnan(out[1]) and out[0] == pytest.approx(1.0) and out[2] == pytest.approx(1.0)


def test_kaplan_meier_median_with_censoring() -> None:
    # Events at 1, 2, 3 s; two runs censored at 5 s: S = 0.8, 0.6, 0.4 after each event.
    assert km_median([1, 2, 3, math.nan, math.nan], [True, True, True, False, False], 5.0) == 3.0
    # Two successes of five: S never reaches one half.
    assert math.isnan(km_median([1, 2, 0, 0, 0], [True, True, False, False, False], 5.0))
