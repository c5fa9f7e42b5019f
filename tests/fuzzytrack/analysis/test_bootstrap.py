"""fuzzytrack.analysis.bootstrap against arch's CircularBlockBootstrap and hand derivations."""

from __future__ import annotations

import numpy as np
import pytest

from fuzzytrack.analysis.bootstrap import block_length, circular_block_indices, ratio_interval


def _data() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(5)
    seen = (rng.random(97) > 0.3).astype(float)
    return rng.normal(size=97) ** 2 * seen, seen


def test_replicates_equal_arch_circular_block_bootstrap() -> None:
    # Reference: arch 9.0 (Kevin Sheppard), arch.bootstrap.CircularBlockBootstrap.apply on the
    # same data, block and seeded Generator: the same draws give the same replicates.
    boot = pytest.importorskip("arch.bootstrap")
    a, b = _data()
    ref = boot.CircularBlockBootstrap(7, a, b, seed=np.random.default_rng(3)).apply(
        lambda x, y: np.array([np.sqrt(x.sum() / y.sum())]), 500
    )
    idx = circular_block_indices(97, 7, reps=500, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(np.sqrt(a[idx].sum(axis=1) / b[idx].sum(axis=1)), ref.ravel())


def test_percentile_interval_equals_arch_conf_int() -> None:
    boot = pytest.importorskip("arch.bootstrap")
    a, b = _data()
    ref = boot.CircularBlockBootstrap(7, a, b, seed=np.random.default_rng(0)).conf_int(
        lambda x, y: np.array([np.sqrt(x.sum() / y.sum())]), 2000, method="percentile"
    )
    iv = ratio_interval(a, b, block=7, transform=np.sqrt, reps=2000, seed=0)
    assert (iv.ci_low, iv.ci_high) == pytest.approx((ref[0, 0], ref[1, 0]), rel=1e-12)
    assert iv.estimate == pytest.approx(np.sqrt(a.sum() / b.sum()))
    assert iv.ci_low < iv.estimate < iv.ci_high


def test_hand_derivations() -> None:
    # A block as long as the series: every replicate is a rotation of it, so a sum never
    # changes and the interval collapses onto the estimate.
    x = np.arange(10.0)
    iv = ratio_interval(x, block=10, reps=200)
    assert iv.ci_low == iv.ci_high == iv.estimate == 45.0

    # Circular blocks wrap: start 8 of a block of 4 in a series of 10 reads 8, 9, 0, 1.
    class Fixed:
        def integers(self, n: int, size: int) -> np.ndarray:
            return np.array([8, 3, 5])[:size]

    idx = circular_block_indices(10, 4, reps=1, rng=Fixed())  # type: ignore[arg-type]
    assert idx.tolist() == [[8, 9, 0, 1, 3, 4, 5, 6, 5, 6]]
    # Autocorrelated frames: one-second blocks give a wider CI than an i.i.d. bootstrap.
    steps = np.repeat(np.random.default_rng(1).normal(size=20), 30)
    wide = ratio_interval(steps, np.ones_like(steps), block=30)
    narrow = ratio_interval(steps, np.ones_like(steps), block=1)
    assert (wide.ci_high - wide.ci_low) > 3 * (narrow.ci_high - narrow.ci_low)
    # No frame in the denominator: undefined, and said so.
    nan = ratio_interval(np.zeros(5), np.zeros(5), block=2)
    assert np.isnan(nan.estimate) and nan.format() == "n/a"


def test_block_length_is_about_a_second() -> None:
    assert block_length(np.arange(100) / 30) == 30
    assert block_length(np.arange(100) / 24, seconds=0.5) == 12
    assert block_length(np.arange(5) / 30) == 5  # never longer than the series
    assert block_length([0.0]) == 1
