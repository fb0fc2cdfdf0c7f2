"""Float64 NumPy evaluation of KAN edges with pykan semantics, and their piecewise-cubic form.

The symbolic stage samples edges here (no torch in the worker processes) and the assembled
formula keeps an unfitted edge exactly: as pieces p_m(x - t_m) on [t_m, t_{m+1}), 0 outside
[t_0, t_last), plus the silu base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, PPoly


def basis(x: np.ndarray, grid: np.ndarray, k: int) -> np.ndarray:
    """Cox-de Boor for one input: x [N], grid [G+2k+1] -> [N, G+k] (half-open, 0 outside)."""
    xe = x[:, None]
    g = grid[None, :]
    value = ((xe >= g[:, :-1]) & (xe < g[:, 1:])).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        for p in range(1, k + 1):
            left = (xe - g[:, : -(p + 1)]) / (g[:, p:-1] - g[:, : -(p + 1)])
            right = (g[:, p + 1 :] - xe) / (g[:, p + 1 :] - g[:, 1:-p])
            value = np.nan_to_num(left * value[:, :-1] + right * value[:, 1:], nan=0.0, posinf=0.0, neginf=0.0)
    return value


def silu(x: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        return x / (1.0 + np.exp(-x))


@dataclass(frozen=True)
class LayerArrays:
    """One KAN layer in float64: grid [in, n_knots], coef [in, out, G+k], scales/mask [in, out]."""

    grid: np.ndarray
    coef: np.ndarray
    scale_base: np.ndarray
    scale_sp: np.ndarray
    mask: np.ndarray

    @property
    def k(self) -> int:
        return self.grid.shape[1] - self.coef.shape[2] - 1

    def edges_from(self, i: int, x: np.ndarray) -> np.ndarray:
        """phi_ij(x) for every j of input i: x [N] -> [N, out]."""
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite models are reported by the caller
            spline = basis(x, self.grid[i], self.k) @ self.coef[i].T
        return self.mask[i] * (self.scale_base[i] * silu(x)[:, None] + self.scale_sp[i] * spline)

    def forward(self, z: np.ndarray) -> np.ndarray:
        """z [B, in] -> [B, out]."""
        out = np.zeros((z.shape[0], self.coef.shape[1]))
        for i in range(z.shape[1]):
            out += self.edges_from(i, z[:, i])
        return out


def pieces(grid: np.ndarray, coef: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The spline sum_m coef_m B_m on each knot interval as local polynomials.

    Returns (breaks [n_knots], c [k+1, n_knots-1]) with piece m = sum_q c[q, m] (x - t_m)^(k-q)
    valid on [t_m, t_{m+1}); padding k knots and k zero coefficients per side makes SciPy's
    base interval cover the outer cells, where pykan's basis is partial.
    """
    h_lo = grid[1] - grid[0] if grid[1] > grid[0] else 1.0
    h_hi = grid[-1] - grid[-2] if grid[-1] > grid[-2] else 1.0
    t = np.concatenate([grid[0] - h_lo * np.arange(k, 0, -1), grid, grid[-1] + h_hi * np.arange(1, k + 1)])
    c = np.concatenate([np.zeros(k), coef, np.zeros(k)])
    pp = PPoly.from_spline(BSpline(t, c, k, extrapolate=False))
    brk, pc = pp.x, pp.c
    out = np.zeros((k + 1, grid.size - 1))
    for m in range(grid.size - 1):
        if grid[m + 1] > grid[m]:
            idx = int(np.searchsorted(brk, grid[m], side="right")) - 1
            out[:, m] = pc[:, idx]
    return grid.copy(), out
