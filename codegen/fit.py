"""Choosing the node values of a table.

The table's output before the final rounding is linear in the node values:
``y(u0, u1) = sum_k W[(u0, u1), k] * v[k]`` with the bilinear weights of
:mod:`codegen.model` (products of the 4-bit fractions, over 256).  Three ways to pick
the integer nodes ``v`` (codes -127..127):

``sample``
    ``v`` = the rule base at each breakpoint, rounded: plain bilinear interpolation,
    the baseline.  Its error is largest inside cells where the surface bends.
``lsq``
    least squares over all 65,536 codes, rounded: minimises the RMS error.
``minimax`` (default)
    Lawson's iteratively reweighted least squares (weights multiplied by the error at
    each pass) approaches the continuous minimax (Chebyshev) fit; the nodes are then
    rounded and improved one integer step at a time, each step taken only if it
    lowers the worst error of the exact fixed-point model over every code.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from codegen.fixedpoint import OUTPUT_FULL_SCALE, round_half_away
from codegen.grid import FRAC_BITS, N_CODES, Grid
from codegen.model import NODE_BIAS

__all__ = ["FIT_METHODS", "FitMethod", "FitSettings", "design_matrix", "fit_nodes"]

FitMethod = Literal["sample", "lsq", "minimax"]
FIT_METHODS: tuple[FitMethod, ...] = ("sample", "lsq", "minimax")

_ONE = 1 << FRAC_BITS


@dataclass(frozen=True, slots=True)
class FitSettings:
    """Knobs of the ``minimax`` fit.

    Parameters
    ----------
    lawson_iterations : int
        Reweighting passes (each one sparse least-squares solve).
    integer_steps : int
        Upper bound on accepted one-code node changes in the integer search.
    """

    lawson_iterations: int = 40
    integer_steps: int = 1500


@functools.lru_cache(maxsize=8)
def design_matrix(grid: Grid) -> sp.csr_matrix:
    """Bilinear weights of every code pair on every node (cached per grid: do not modify it).

    Returns
    -------
    scipy.sparse.csr_matrix, shape (65536, n0 * n1)
        Row ``u0 * 256 + u1``, column ``i * n1 + j``; each row has the four weights
        ``(16 - fx)(16 - fy) / 256`` ... ``fx * fy / 256`` (zeros are kept out).
    """
    u = np.arange(N_CODES)
    i, fx = grid.axes[0].locate(u)
    j, fy = grid.axes[1].locate(u)
    n1 = grid.shape[1]
    ii, jj = np.meshgrid(i, j, indexing="ij")
    fxx, fyy = np.meshgrid(fx, fy, indexing="ij")
    rows = np.arange(N_CODES * N_CODES)
    cols_l, vals_l = [], []
    for di, dj, wv in (
        (0, 0, (_ONE - fxx) * (_ONE - fyy)),
        (0, 1, (_ONE - fxx) * fyy),
        (1, 0, fxx * (_ONE - fyy)),
        (1, 1, fxx * fyy),
    ):
        cols_l.append(((ii + di) * n1 + (jj + dj)).ravel())
        vals_l.append(wv.ravel() / float(_ONE * _ONE))
    cols = np.concatenate(cols_l)
    vals = np.concatenate(vals_l)
    r = np.tile(rows, 4)
    keep = vals != 0
    return sp.csr_matrix((vals[keep], (r[keep], cols[keep])), shape=(N_CODES * N_CODES, grid.n_nodes))


def _solve(
    w: sp.csr_matrix, t: npt.NDArray[np.float64], d: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """The weighted least-squares nodes ``argmin sum d (W v - t)^2`` through sparse normal equations.

    The reference for :class:`_NormalEquations`, which gives the same nodes from the
    grid's separable weights (``tests/codegen/test_fit_speed.py`` compares them).
    """
    wd = w.multiply(d[:, None]).tocsr()
    a = (w.T @ wd).tocsc()
    rhs = wd.T @ t
    ridge = 1e-12 * float(a.diagonal().max())
    a = a + ridge * sp.identity(a.shape[0], format="csc")
    return np.asarray(spla.spsolve(a, rhs), dtype=float)


class _NormalEquations:
    """Weighted least squares on one grid from its separable weights, without sparse products.

    Row ``(u0, u1)`` of the design matrix is ``wx(u0) (x) wy(u1)``: ``wx(u0)`` holds the
    first input's two weights ``(16 - fx) / 16`` and ``fx / 16`` (on nodes ``i``, ``i + 1``),
    ``wy(u1)`` the second's.  So the normal matrix is

    ``A[(i, j), (i', j')] = sum_u0 wx_i(u0) wx_i'(u0) sum_u1 D[u0, u1] wy_j(u1) wy_j'(u1)``

    which is non-zero for ``|i - i'| <= 1`` and ``|j - j'| <= 1`` only: two small dense
    products per solve (``D`` times the ``wy`` products of the three offsets, then the
    ``wx`` products of the three offsets times that), and ``rhs = Wx^T (D * T) Wy``.
    With nodes numbered ``i * n1 + j`` the matrix is banded (half-bandwidth ``n1 + 1``):
    the system (same ridge as :func:`_solve`) is solved by banded Cholesky
    (:func:`scipy.linalg.solveh_banded`).  Same nodes as :func:`_solve` to ~1e-12
    (``tests/codegen/test_fit_normal.py``), a fraction of its time.
    """

    def __init__(self, grid: Grid) -> None:
        u = np.arange(N_CODES)
        n0, n1 = grid.shape
        self.shape = (n0, n1)
        self.wx = self._weights(grid, 0, u)
        self.wy = self._weights(grid, 1, u)
        self.pxx = self._offset_products(self.wx)  # (256, 3 n0)
        self.pyy = self._offset_products(self.wy)  # (256, 3 n1)
        # Where entry (i, j) of block (p, o) of pxx^T @ (D @ pyy), i.e.
        # A[(i, j), (i + p, j + o)], lands in the upper band storage of solveh_banded:
        # ab[u + r - c, c] = A[r, c] for r <= c, u = n1 + 1 (only p * n1 + o >= 0).
        self.u = n1 + 1
        src, dst_r, dst_c = [], [], []
        ii, jj = np.meshgrid(np.arange(n0), np.arange(n1), indexing="ij")
        for pi, p in enumerate((-1, 0, 1)):
            for oi, o in enumerate((-1, 0, 1)):
                if p * n1 + o < 0:
                    continue
                ok = (ii + p < n0) & (jj + o >= 0) & (jj + o < n1)
                i, j = ii[ok], jj[ok]
                src.append((pi * n0 + i) * (3 * n1) + oi * n1 + j)
                dst_r.append(np.full_like(i, self.u - (p * n1 + o)))
                dst_c.append((i + p) * n1 + (j + o))
        self.src = np.concatenate(src)
        self.dst = (np.concatenate(dst_r), np.concatenate(dst_c))

    @staticmethod
    def _weights(grid: Grid, k: int, u: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        cell, frac = grid.axes[k].locate(u)
        out = np.zeros((N_CODES, grid.shape[k]))
        out[u, cell] = (_ONE - frac) / _ONE
        out[u, cell + 1] += frac / _ONE
        return out

    @staticmethod
    def _offset_products(w: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Columns ``[w_i w_{i-1} | w_i w_i | w_i w_{i+1}]`` (zero past the ends)."""
        n = w.shape[1]
        out = np.zeros((w.shape[0], 3 * n))
        out[:, 1:n] = w[:, 1:] * w[:, :-1]
        out[:, n : 2 * n] = w * w
        out[:, 2 * n : 3 * n - 1] = w[:, :-1] * w[:, 1:]
        return out

    def solve(self, t: npt.NDArray[np.float64], d: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Nodes (flat, ``i * n1 + j``) for target ``t`` and weights ``d``, both flat (65536,)."""
        d2 = d.reshape(N_CODES, N_CODES)
        blocks = self.pxx.T @ (d2 @ self.pyy)
        m = self.shape[0] * self.shape[1]
        ab = np.zeros((self.u + 1, m))
        ab[self.dst] = blocks.ravel()[self.src]
        rhs = (self.wx.T @ (d2 * t.reshape(N_CODES, N_CODES)) @ self.wy).ravel()
        ab[self.u] += 1e-12 * float(ab[self.u].max())
        return np.asarray(sla.solveh_banded(ab, rhs, check_finite=False), dtype=float)


@functools.lru_cache(maxsize=8)
def _normal_equations(grid: Grid) -> _NormalEquations:
    return _NormalEquations(grid)


@functools.lru_cache(maxsize=1)
def _blas() -> Any:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _one_blas_thread() -> Any:
    """A context with BLAS on one thread: the fit's products are small, and on a loaded
    machine OpenBLAS's threads made one solve ~60x slower (measured 1.6 s against 24 ms)."""
    return _blas().limit(limits=1, user_api="blas")


def _quantise_nodes(v: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    return np.clip(round_half_away(v), -OUTPUT_FULL_SCALE, OUTPUT_FULL_SCALE)


class _Evaluator:
    """The exact fixed-point model (:func:`codegen.model.interpolate`) on sub-rectangles, for the search."""

    def __init__(self, grid: Grid) -> None:
        u = np.arange(N_CODES)
        self.grid = grid
        self.i, self.fx = grid.axes[0].locate(u)
        self.j, self.fy = grid.axes[1].locate(u)
        self.b0 = np.asarray(grid.axes[0].breaks)
        self.b1 = np.asarray(grid.axes[1].breaks)

    def patch(self, w: npt.NDArray[np.int64], s0: slice, s1: slice) -> npt.NDArray[np.int64]:
        i = self.i[s0][:, None]
        fx = self.fx[s0][:, None]
        j = self.j[s1][None, :]
        fy = self.fy[s1][None, :]
        r0 = _ONE * w[i, j] + fy * (w[i, j + 1] - w[i, j])
        r1 = _ONE * w[i + 1, j] + fy * (w[i + 1, j + 1] - w[i + 1, j])
        acc = _ONE * r0 + fx * (r1 - r0)
        return ((acc + 128) >> 8) - NODE_BIAS

    def support(self, a: int, b: int) -> tuple[slice, slice]:
        """Codes whose value depends on node (a, b)."""
        lo0 = self.b0[max(a - 1, 0)]
        hi0 = min(self.b0[min(a + 1, len(self.b0) - 1)], N_CODES)
        lo1 = self.b1[max(b - 1, 0)]
        hi1 = min(self.b1[min(b + 1, len(self.b1) - 1)], N_CODES)
        return slice(int(lo0), int(hi0)), slice(int(lo1), int(hi1))


def _key(err: npt.NDArray[np.float64]) -> tuple[float, int, float]:
    """What the integer search lowers, in order: worst |error|, how many codes reach it, sum of squares."""
    a = np.abs(err)
    worst = float(a.max())
    return (round(worst, 9), int(np.count_nonzero(a >= worst - 1e-9)), float(np.sum(err * err)))


def _integer_search(
    v: npt.NDArray[np.int64], t: npt.NDArray[np.float64], grid: Grid, steps: int
) -> npt.NDArray[np.int64]:
    """Greedy one-code node moves around the worst code that lower :func:`_key` of the exact model.

    Counting the codes at the worst error lets the search fix ties one at a time
    (a single move rarely lowers the maximum when it sits in several cells).
    """
    ev = _Evaluator(grid)
    w = v + NODE_BIAS
    full = (slice(0, N_CODES), slice(0, N_CODES))
    err = ev.patch(w, *full) - t
    key = _key(err)
    for _ in range(steps):
        k = int(np.argmax(np.abs(err)))
        u0, u1 = divmod(k, N_CODES)
        direction = -1 if err[u0, u1] > 0 else 1
        i, j = int(ev.i[u0]), int(ev.j[u1])
        best: tuple[tuple[float, int, float], int, int, npt.NDArray[np.float64]] | None = None
        for a, b in ((i, j), (i, j + 1), (i + 1, j), (i + 1, j + 1)):
            new = int(w[a, b]) + direction
            if not 0 <= new <= 2 * NODE_BIAS:
                continue
            s0, s1 = ev.support(a, b)
            old_patch = err[s0, s1].copy()
            w[a, b] = new
            new_patch = ev.patch(w, s0, s1) - t[s0, s1]
            w[a, b] -= direction
            err[s0, s1] = new_patch
            cand = _key(err)
            err[s0, s1] = old_patch
            if cand < key and (best is None or cand < best[0]):
                best = (cand, a, b, new_patch)
        if best is None:
            break
        key, a, b, new_patch = best
        w[a, b] += direction
        s0, s1 = ev.support(a, b)
        err[s0, s1] = new_patch
    return w - NODE_BIAS


def fit_nodes(
    target: npt.NDArray[np.float64],
    grid: Grid,
    *,
    method: FitMethod = "minimax",
    node_values: npt.NDArray[np.float64] | None = None,
    settings: FitSettings | None = None,
    design: sp.csr_matrix | None = None,
) -> npt.NDArray[np.int64]:
    """Integer node codes for one output.

    Parameters
    ----------
    target : ndarray of float, shape (256, 256)
        The rule base at every code pair ``[u0, u1]``, in output code units
        (:meth:`codegen.fixedpoint.OutputQuant.to_code_units`), clipped to +-127.
    grid : Grid
    method : {'minimax', 'lsq', 'sample'}
    node_values : ndarray of float, shape (n0, n1), optional
        The rule base at the breakpoints in code units; required by ``sample``.
    settings : FitSettings, optional
    design : scipy.sparse matrix, optional
        :func:`design_matrix` of ``grid``, when the caller already has it.

    Returns
    -------
    ndarray of int64, shape (n0, n1)
        Node codes in -127..127.
    """
    t = np.asarray(target, dtype=float)
    if t.shape != (N_CODES, N_CODES):
        raise ValueError(f"target must have shape (256, 256), got {t.shape}")
    cfg = settings or FitSettings()
    if method == "sample":
        if node_values is None or np.shape(node_values) != grid.shape:
            raise ValueError(f"method 'sample' needs node_values of shape {grid.shape}")
        return _quantise_nodes(np.asarray(node_values, dtype=float))
    if method not in FIT_METHODS:
        raise ValueError(f"unknown fit method {method!r}; expected one of {', '.join(FIT_METHODS)}")
    with _one_blas_thread():
        return _fit(t, grid, method, cfg, design)


def _fit(
    t: npt.NDArray[np.float64],
    grid: Grid,
    method: FitMethod,
    cfg: FitSettings,
    design: sp.csr_matrix | None,
) -> npt.NDArray[np.int64]:
    w = design if design is not None else design_matrix(grid)
    tf = t.ravel()
    d = np.ones(tf.size)
    normal = _normal_equations(grid)
    v = normal.solve(tf, d)
    if method == "minimax":
        best_v, best_max = v, float(np.abs(w @ v - tf).max())
        for _ in range(cfg.lawson_iterations):
            e = np.abs(w @ v - tf)
            if float(e.max()) < best_max:
                best_v, best_max = v, float(e.max())
            d = d * np.maximum(e, 1e-6)
            d /= d.sum()
            d = np.maximum(d, 1e-9)
            v = normal.solve(tf, d)
        if float(np.abs(w @ v - tf).max()) < best_max:
            best_v = v
        v = best_v
    nodes = _quantise_nodes(v).reshape(grid.shape)
    if method == "minimax":
        nodes = _integer_search(nodes, t, grid, cfg.integer_steps)
    return nodes
