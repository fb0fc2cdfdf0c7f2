"""The trained TravKAN as float64 NumPy arrays, evaluated edge by edge with pykan semantics.

The symbolic stage samples edges here (no torch in the worker processes). The spline part is
evaluated from its per-interval polynomials (``ir.bspline.spline_pieces``), 0 outside [t_0, t_last).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ir.bspline import silu, spline_pieces
from ..ir.lowering import layer_arrays, model_normalization
from ..ir.manifest import Normalization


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

        Horner in x - t_m on the interval's polynomial agrees with Cox-de Boor to ~1e-15 and
        costs a gather instead of a full basis.
        """
        g, c = self._pieces(i)  # knots [n_knots], c [n_knots-1, k+1, out]
        m = np.searchsorted(g, x, side="right") - 1
        inside = (m >= 0) & (m < c.shape[0])
        mm = np.clip(m, 0, c.shape[0] - 1)
        u = (x - g[mm])[:, None]  # [N, 1]
        cm = c[mm]  # [N, k+1, out]
        acc = cm[:, -1]
        with np.errstate(invalid="ignore", over="ignore"):  # a non-finite model is reported by the caller
            for q in range(cm.shape[1] - 2, -1, -1):
                acc = acc * u + cm[:, q]
        spline = np.where(inside[:, None], acc, 0.0)
        return self.mask[i] * (self.scale_base[i] * silu(x)[:, None] + self.scale_sp[i] * spline)

    def _pieces(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        cache = self.__dict__.setdefault("_piece_cache", {})
        if i not in cache:
            with np.errstate(invalid="ignore", over="ignore"):
                cache[i] = (self.grid[i], spline_pieces(self.grid[i], self.coef[i].T, self.k))
        return cache[i]

    def forward(self, z: np.ndarray) -> np.ndarray:
        """z [B, in] -> [B, out]."""
        out = np.zeros((z.shape[0], self.coef.shape[1]))
        for i in range(z.shape[1]):
            out += self.edges_from(i, z[:, i])
        return out


def margin_layer(layer: LayerArrays) -> LayerArrays:
    """A [hidden, 2] output layer as its margin edges g_j = phi_j1 - phi_j0, [hidden, 1]: the two
    edges of a hidden node share its grid, so the difference is one spline (coefficients and base
    scales subtracted, masks folded in), exact up to rounding."""
    sp = layer.scale_sp * layer.mask
    sb = layer.scale_base * layer.mask
    coef = sp[:, 1, None] * layer.coef[:, 1] - sp[:, 0, None] * layer.coef[:, 0]
    live = ((layer.mask[:, 0] != 0) | (layer.mask[:, 1] != 0)).astype(np.float64)
    return LayerArrays(layer.grid, coef[:, None, :], (sb[:, 1] - sb[:, 0])[:, None], np.ones((coef.shape[0], 1)),
                       live[:, None])


def model_arrays(model) -> tuple[list[LayerArrays], Normalization]:
    """Every layer of a TravKAN, and its input normalisation."""
    return [LayerArrays(**layer_arrays(layer)) for layer in model.layers], model_normalization(model)
