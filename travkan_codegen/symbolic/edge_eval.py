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
    """Cox-de Boor for one input: x [N], grid [G+2k+1] -> [N, G+k] (half-open, 0 outside).

    pykan turns the 0/0 of a repeated knot into 0: the same division, skipped where the span
    is empty, gives identical numbers without a nan_to_num pass.
    """
    xe = x[:, None]
    value = ((xe >= grid[:-1]) & (xe < grid[1:])).astype(np.float64)
    for p in range(1, k + 1):
        d_l = grid[p:-1] - grid[: -(p + 1)]
        d_r = grid[p + 1 :] - grid[1:-p]
        left = np.divide(xe - grid[: -(p + 1)], d_l, out=np.zeros((x.size, d_l.size)), where=d_l != 0)
        right = np.divide(grid[p + 1 :] - xe, d_r, out=np.zeros((x.size, d_r.size)), where=d_r != 0)
        value = left * value[:, :-1] + right * value[:, 1:]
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
        """phi_ij(x) for every j of input i: x [N] -> [N, out].

        The spline is evaluated from its per-interval cubics (Horner in the local coordinate),
        which agrees with Cox-de Boor to ~1e-15 and costs a gather instead of a full basis.
        """
        g, h, cs = self._pieces(i)
        m = np.searchsorted(g, x, side="right") - 1
        inside = (m >= 0) & (m < h.size)
        mm = np.clip(m, 0, h.size - 1)
        s = (x - g[mm]) / np.where(h[mm] > 0, h[mm], 1.0)
        c = cs[mm]  # [N, k+1, out]
        acc = c[:, 0]
        for q in range(1, c.shape[1]):
            acc = acc * s[:, None] + c[:, q]
        spline = np.where(inside[:, None], acc, 0.0)
        return self.mask[i] * (self.scale_base[i] * silu(x)[:, None] + self.scale_sp[i] * spline)

    def _pieces(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(knots, interval widths, local cubic coefficients [n_int, k+1, out], highest power first)."""
        cache = self.__dict__.setdefault("_piece_cache", {})
        if i not in cache:
            g, k = self.grid[i], self.k
            h = np.diff(g)
            frac = np.arange(k + 1) / (k + 1)  # k+1 points inside [t_m, t_{m+1})
            pts = g[:-1, None] + h[:, None] * frac
            with np.errstate(invalid="ignore", over="ignore"):
                vals = (basis(pts.ravel(), g, k) @ self.coef[i].T).reshape(h.size, k + 1, -1)
            vander = frac[:, None] ** np.arange(k, -1, -1)[None, :]
            cache[i] = (g, h, np.linalg.solve(vander, vals))
        return cache[i]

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
