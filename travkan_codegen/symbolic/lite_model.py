"""The TravKAN-Lite model in memory: per-edge decisions in margin form, its float64 NumPy forward
(one vectorised call per family and one for all piecewise cubics of a layer) and its size.

The last layer has one node, the margin m = logit1 - logit0; the logits are (-m/2, m/2) as in the
IR's margin output. The search (``search.py``) builds it, the joint refit (``refit.py``) tunes it in
place, and ``pipeline.to_ir`` writes it as the lite IR manifest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..ir.manifest import Normalization
from ..ir.reference import margin_logits, normalize, ppoly_batch, ppoly_tables
from .families import FAMILIES
from .fit import EdgeFit, Unit
from .ppoly import evaluate as ppoly_evaluate


@dataclass
class LiteLayer:
    in_dim: int
    out_dim: int
    bias: np.ndarray
    fits: list[EdgeFit] = field(default_factory=list)  # sorted by (j, i), every edge once


@dataclass
class Lite:
    layers: list[LiteLayer]
    normalization: Normalization
    units: dict[tuple[int, int], Unit] = field(default_factory=dict)  # (layer, input) -> its samples
    refit_info: dict = field(default_factory=dict)

    def normalize(self, X: np.ndarray) -> np.ndarray:
        return normalize(self.normalization, X)[0]

    def margin_normalized(self, z: np.ndarray) -> np.ndarray:
        for layer in self.layers:
            z = layer_forward(layer, z)
        return z[:, 0]

    def margin(self, X: np.ndarray) -> np.ndarray:
        return self.margin_normalized(self.normalize(X))

    def logits(self, X: np.ndarray) -> np.ndarray:
        return margin_logits(self.margin(X)[:, None])


def edge_values(f: EdgeFit, x: np.ndarray) -> np.ndarray:
    """One edge's emitted function (its constant lives in the bias) at x [B]."""
    if f.status == "symbolic":
        return FAMILIES[f.family].evaluate(x, f.params)
    if f.status == "ppoly":
        return ppoly_evaluate(f.ppoly.breaks, f.ppoly.pieces, x)
    return np.zeros_like(x)


def layer_forward(layer: LiteLayer, z: np.ndarray) -> np.ndarray:
    """bias + symbolic groups (one vectorised call per family) + every piecewise cubic at once."""
    out = np.tile(layer.bias, (z.shape[0], 1))
    for name, (ii, jj, P) in symbolic_groups(layer).items():
        vals = FAMILIES[name].evaluate(z[:, ii], list(P.T))
        np.add.at(out.T, jj, vals.T)
    pp = [f for f in layer.fits if f.status == "ppoly"]
    if pp:
        vals = ppoly_batch(ppoly_tables([(f.ppoly.breaks, f.ppoly.pieces) for f in pp]), z[:, [f.i for f in pp]])
        np.add.at(out.T, np.array([f.j for f in pp]), vals.T)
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


def edge_params(f: EdgeFit) -> int:
    if f.status == "symbolic":
        return len(f.params)
    return f.ppoly.n_params if f.status == "ppoly" else 0


def n_params(lite: Lite) -> dict[str, int]:
    """Numbers the Lite formula carries (normalisation excluded: it is shared with the full model)."""
    fits = [f for layer in lite.layers for f in layer.fits]
    edges = sum(edge_params(f) for f in fits if f.status == "symbolic")
    pieces = sum(edge_params(f) for f in fits if f.status == "ppoly")
    bias = sum(layer.out_dim for layer in lite.layers)
    return {"total": edges + pieces + bias, "symbolic_edges": edges, "ppoly_edges": pieces, "bias": bias,
            "normalization_not_counted": 2 * lite.layers[0].in_dim}
