"""The TravKAN-Lite model in memory: per-edge decisions in margin form, its float64 NumPy forward
(one vectorised call per family and one for all piecewise cubics of a layer) and its size.

The last layer has one node, the margin m = logit1 - logit0; the logits are (-m/2, m/2) as in the
IR's margin output. Every kept edge is bounded as the IR's are: its formula sees its input clamped
into the range it was fitted on, and beyond it the parent edge's SiLU asymptote takes over
(``Bounds``). The search (``search.py``) builds it, the joint refit (``refit.py``) tunes it in
place, and ``pipeline.to_ir`` writes it as the lite IR manifest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..ir.bspline import silu
from ..ir.manifest import Normalization
from ..ir.reference import margin_logits, normalize, ppoly_batch, ppoly_tables
from .families import FAMILIES
from .fit import EdgeFit, Unit
from .ppoly import evaluate as ppoly_evaluate


@dataclass(frozen=True)
class Bounds:
    """One layer's fitted input ranges lo, hi [in] (the data range of each input's samples) and the
    parent's SiLU base scale of every edge, tail [in, out] (the output layer in margin form)."""

    lo: np.ndarray
    hi: np.ndarray
    tail: np.ndarray

    def clamp(self, v: np.ndarray) -> np.ndarray:
        return np.clip(v, self.lo, self.hi)

    def beyond(self, v: np.ndarray, c: np.ndarray) -> np.ndarray:
        """silu(v) - silu(c) [B, in], exactly 0 inside the ranges (v == c)."""
        with np.errstate(over="ignore", invalid="ignore"):
            return np.where(v == c, 0.0, silu(v) - silu(c))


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
    bounds: tuple[Bounds, ...]
    units: dict[tuple[int, int], Unit] = field(default_factory=dict)  # (layer, input) -> its samples
    refit_info: dict = field(default_factory=dict)

    def normalize(self, X: np.ndarray) -> np.ndarray:
        return normalize(self.normalization, X)[0]

    def margin_normalized(self, z: np.ndarray) -> np.ndarray:
        for layer, bounds in zip(self.layers, self.bounds):
            z = layer_forward(layer, bounds, z)
        return z[:, 0]

    def margin(self, X: np.ndarray) -> np.ndarray:
        return self.margin_normalized(self.normalize(X))

    def logits(self, X: np.ndarray) -> np.ndarray:
        return margin_logits(self.margin(X)[:, None])


def edge_values(f: EdgeFit, bounds: Bounds, x: np.ndarray) -> np.ndarray:
    """One edge's emitted function (its constant lives in the bias) at x [B], bounded as in layer_forward."""
    if f.status not in ("symbolic", "ppoly"):
        return np.zeros_like(x)
    c = np.clip(x, bounds.lo[f.i], bounds.hi[f.i])
    inside = (FAMILIES[f.family].evaluate(c, f.params) if f.status == "symbolic"
              else ppoly_evaluate(f.ppoly.breaks, f.ppoly.pieces, c))
    with np.errstate(over="ignore", invalid="ignore"):
        return inside + bounds.tail[f.i, f.j] * np.where(x == c, 0.0, silu(x) - silu(c))


def layer_forward(layer: LiteLayer, bounds: Bounds, v: np.ndarray) -> np.ndarray:
    """bias + the kept edges' tails beyond their ranges + symbolic groups (one vectorised call per
    family) + every piecewise cubic at once, the formulas on the clamped inputs."""
    c = bounds.clamp(v)
    out = np.tile(layer.bias, (v.shape[0], 1)) + bounds.beyond(v, c) @ kept_tails(layer, bounds)
    for name, (ii, jj, P) in symbolic_groups(layer).items():
        vals = FAMILIES[name].evaluate(c[:, ii], list(P.T))
        np.add.at(out.T, jj, vals.T)
    pp = [f for f in layer.fits if f.status == "ppoly"]
    if pp:
        vals = ppoly_batch(ppoly_tables([(f.ppoly.breaks, f.ppoly.pieces) for f in pp]), c[:, [f.i for f in pp]])
        np.add.at(out.T, np.array([f.j for f in pp]), vals.T)
    return out


def kept_tails(layer: LiteLayer, bounds: Bounds) -> np.ndarray:
    """[in, out]: the parent's base scale of every kept (symbolic or piecewise-cubic) edge, else 0."""
    t = np.zeros_like(bounds.tail)
    for f in layer.fits:
        if f.status in ("symbolic", "ppoly"):
            t[f.i, f.j] = bounds.tail[f.i, f.j]
    return t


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
