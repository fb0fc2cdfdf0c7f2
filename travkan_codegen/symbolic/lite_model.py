"""The TravKAN-Lite model in memory: per-edge fits over the KAN's arrays, its float64 NumPy
forward (one vectorised call per family) and the numbers it carries.

The pipeline (``pipeline.py``) builds it, the global refit (``refit.py``) tunes it in place, and
``pipeline.to_ir`` writes it as the lite IR manifest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..ir.manifest import Normalization
from ..ir.reference import normalize
from .families import FAMILIES
from .fit import EdgeFit, Unit
from .model_arrays import LayerArrays


@dataclass
class LiteLayer:
    arrays: LayerArrays
    bias: np.ndarray
    fits: list[EdgeFit] = field(default_factory=list)  # sorted by (j, i), every edge once

    @property
    def in_dim(self) -> int:
        return self.arrays.coef.shape[0]

    @property
    def out_dim(self) -> int:
        return self.arrays.coef.shape[1]


@dataclass
class Lite:
    layers: list[LiteLayer]
    normalization: Normalization
    tol: float = 0.0
    units: dict[tuple[int, int], Unit] = field(default_factory=dict)  # (layer, input) -> its samples
    refit_info: dict = field(default_factory=dict)

    def normalize(self, X: np.ndarray) -> np.ndarray:
        return normalize(self.normalization, X)[0]

    def forward_normalized(self, z: np.ndarray) -> np.ndarray:
        for layer in self.layers:
            z = layer_forward(layer, z)
        return z

    def logits(self, X: np.ndarray) -> np.ndarray:
        return self.forward_normalized(self.normalize(X))


def layer_forward(layer: LiteLayer, z: np.ndarray) -> np.ndarray:
    """Lite layer in float64 NumPy: bias + symbolic groups (one vectorised call per family) + splines."""
    out = np.tile(layer.bias, (z.shape[0], 1))
    for name, (ii, jj, P) in symbolic_groups(layer).items():
        vals = FAMILIES[name].evaluate(z[:, ii], list(P.T))
        np.add.at(out.T, jj, vals.T)
    for f in layer.fits:
        if f.status == "spline":
            out[:, f.j] += layer.arrays.edges_from(f.i, z[:, f.i])[:, f.j]
    return out


def symbolic_groups(layer: LiteLayer) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """family -> (input indices, output indices, params [n_edges, n_params]), sorted by family."""
    groups: dict[str, list[EdgeFit]] = {}
    for f in layer.fits:
        if f.status == "symbolic":
            groups.setdefault(f.family, []).append(f)
    return {
        name: (np.array([f.i for f in fs]), np.array([f.j for f in fs]), np.array([f.params for f in fs], dtype=np.float64))
        for name, fs in sorted(groups.items())
    }


def n_params(lite: Lite) -> dict[str, int]:
    """Numbers the Lite formula carries (normalisation excluded: it is shared with the full model)."""
    edges = sum(len(f.params) for layer in lite.layers for f in layer.fits if f.status == "symbolic")
    spline = sum(layer.arrays.coef.shape[2] + 2 for layer in lite.layers for f in layer.fits if f.status == "spline")
    bias = sum(layer.out_dim for layer in lite.layers)
    return {"total": edges + spline + bias, "symbolic_edges": edges, "spline_edges": spline, "bias": bias,
            "normalization_not_counted": 2 * lite.layers[0].in_dim}
