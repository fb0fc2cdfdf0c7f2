"""The spline edge's B-splines in float64 NumPy: the one basis and the one piecewise-polynomial form.

A spline edge is phi(x) = scale_base*silu(x) + scale_sp*sum_m coef[m]*B_m(x; t), order k on a knot
vector t of G+2k+1 knots, with pykan's semantics: order-0 support is half-open (t_m <= x < t_{m+1}),
so every basis is exactly 0 outside [t_0, t_last), and a term whose knot difference is 0 (repeated
knots) is 0 -- the textbook value, which the generated C's de Boor triangle and the torch basis
(``model.kan.b_spline_basis``, checked against this one in the tests) compute. pykan's nan_to_num
after the sum zeroes the whole basis next to a repeated knot instead.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline, PPoly


def silu(x: np.ndarray) -> np.ndarray:
    """x * sigmoid(x), the edge's base function (overflow of exp(-x) gives the right limit, -0)."""
    with np.errstate(over="ignore"):
        return x / (1.0 + np.exp(-x))


def bspline_basis(x: np.ndarray, grid: np.ndarray, k: int) -> np.ndarray:
    """Every order-k basis of every input by Cox-de Boor: x [B, in], grid [in, n_knots] -> [B, in, n_knots-k-1].

    NaN and +-Inf inputs give NaN bases (the callers replace non-finite rows first).
    """
    x = np.asarray(x, dtype=np.float64)[:, :, None]  # [B, in, 1]
    g = np.asarray(grid, dtype=np.float64)[None]  # [1, in, n_knots]
    value = ((x >= g[:, :, :-1]) & (x < g[:, :, 1:])).astype(np.float64)  # order 0: [B, in, n_knots-1]
    for p in range(1, k + 1):
        n = g.shape[2] - p - 1  # bases of order p
        d_left = g[:, :, p:p + n] - g[:, :, :n]  # [1, in, n]
        d_right = g[:, :, p + 1:p + 1 + n] - g[:, :, 1:1 + n]
        left = np.where(d_left > 0, (x - g[:, :, :n]) / np.where(d_left > 0, d_left, 1.0), 0.0) * value[:, :, :-1]
        right = np.where(d_right > 0, (g[:, :, p + 1:p + 1 + n] - x) / np.where(d_right > 0, d_right, 1.0), 0.0)
        value = left + right * value[:, :, 1:]  # [B, in, n]
    return value


def pad_knots(grid: np.ndarray, k: int) -> np.ndarray:
    """grid [n_knots] -> [n_knots + 2k]: k more knots per side at the mean spacing. Any strictly
    increasing values would do: the bases they add get zero coefficients."""
    span = grid[-1] - grid[0]
    h = span / (len(grid) - 1) if span > 0 else 1.0
    left = grid[0] - h * np.arange(k, 0, -1)
    right = grid[-1] + h * np.arange(1, k + 1)
    return np.concatenate([left, grid, right])


def spline_pieces(grid: np.ndarray, coef: np.ndarray, k: int) -> np.ndarray:
    """The spline sum_m coef[m]*B_m as one polynomial per knot interval, exactly (no fitting).

    grid [n_knots], coef [n_knots-k-1, ...] (trailing axes: several splines on one grid) ->
    c [n_knots-1, k+1, ...] with piece m = sum_q c[m, q] * (x - t_m)^q valid on [t_m, t_{m+1}).
    SciPy's PPoly.from_spline on the knots padded by k per side and the coefficients by k zeros:
    its base interval is then the original [t_0, t_last], where pykan's outer bases are partial.
    A zero-length interval holds the next interval's polynomial at t_m; it is never selected.
    """
    coef = np.asarray(coef, dtype=np.float64)
    cols = coef.reshape(coef.shape[0], -1)  # [n_coef, n_splines]: PPoly.from_spline takes one spline at a time
    knots = pad_knots(np.asarray(grid, dtype=np.float64), k)
    n_int = len(grid) - 1
    out = np.empty((n_int, k + 1, cols.shape[1]))
    for col in range(cols.shape[1]):
        padded = np.concatenate([np.zeros(k), cols[:, col], np.zeros(k)])
        c = PPoly.from_spline(BSpline(knots, padded, k, extrapolate=False)).c  # [k+1, n_knots+2k-1], highest power first
        out[:, :, col] = c[::-1, k:k + n_int].T
    return out.reshape(n_int, k + 1, *coef.shape[1:])
