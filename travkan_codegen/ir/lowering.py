"""Lowering a trained TravKAN to the spline-form IR, and the checks that tie a manifest to its model.

Every unmasked edge becomes a spline edge with the mask, scale_base and scale_sp folded in;
masked edges are dropped; the normalisation is copied as float64 numbers. The symbolic stage
writes its kept spline edges, grids and model block with the same helpers.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from .. import __version__
from ..errors import InputError, param
from ..model.checkpoint import model_sha256
from ..model.deployment import model_scales, model_threshold
from .manifest import IR, Extrapolation, Layer, ModelInfo, Normalization, SplineEdge, grid_domain, validate


def _np(t) -> np.ndarray:
    return t.detach().to("cpu").double().numpy()


def layer_arrays(layer) -> dict[str, np.ndarray]:
    """grid [in, n_knots], coef [in, out, G+k], scale_base/scale_sp/mask [in, out] as float64."""
    return {name: _np(getattr(layer, name)) for name in ("grid", "coef", "scale_base", "scale_sp", "mask")}


def model_normalization(model) -> Normalization:
    """The normalisation a TravKAN stores, as float64 numbers."""
    return Normalization(tuple(float(v) for v in _np(model.norm_mean)), tuple(float(v) for v in _np(model.norm_std)),
                         float(_np(model.norm_clip).reshape(())))


def generator() -> dict[str, str]:
    return {"name": "travkan-codegen", "version": __version__}


def model_info(model, widths: Sequence[int], k: int) -> ModelInfo:
    """The manifest's model block: content hash, feature names, layer widths, spline order."""
    return ModelInfo(model_sha256(model), tuple(str(s) for s in model.feature_names), tuple(widths), int(k))


def lowered_grids(grid: np.ndarray) -> tuple[tuple[float, ...], ...]:
    """A layer's knot vectors [in, n_knots] as the manifest stores them."""
    return tuple(tuple(float(t) for t in g) for g in grid)


def lowered_edge(i: int, j: int, coef: np.ndarray, scale_base: np.ndarray, scale_sp: np.ndarray,
                 mask: np.ndarray) -> SplineEdge:
    """Edge i -> j of a layer's float64 arrays (coef [in, out, G+k], the rest [in, out]) as a spline
    edge: the mask folded into both scales."""
    return SplineEdge(i, j, tuple(float(c) for c in coef[i, j]), float(scale_base[i, j] * mask[i, j]),
                      float(scale_sp[i, j] * mask[i, j]))


def ir_from_model(model, report: dict[str, Any] | None = None, arg: str = "model") -> IR:
    """Lower a TravKAN to the spline-form IR: every unmasked edge a spline edge, mask folded.
    A model the IR cannot describe (see ``manifest.validate``) is an InputError naming ``arg``."""
    layers = []
    widths = [int(model.layers[0].grid.shape[0])]
    k = None
    for layer in model.layers:
        a = layer_arrays(layer)
        n_in, n_out, n_coef = a["coef"].shape
        layer_k = a["grid"].shape[1] - n_coef - 1
        k = layer_k if k is None else k
        if layer_k != k:
            raise InputError(f"{arg}: all layers must share the spline order k")
        widths.append(n_out)
        mask = a["mask"]
        edges = []
        for j in range(n_out):
            for i in range(n_in):
                if mask[i, j] == 0.0:
                    continue
                edges.append(lowered_edge(i, j, a["coef"], a["scale_base"], a["scale_sp"], mask))
        layers.append(Layer(n_in, n_out, lowered_grids(a["grid"]), tuple(0.0 for _ in range(n_out)), tuple(edges)))
    ir = with_deployment(IR("spline", generator(), model_info(model, widths, k), model_normalization(model),
                            tuple(layers), report or {}, domain=grid_domain(layers[0].grids, k)), model)
    problem = validate(ir)
    if problem:
        raise InputError(f"{arg}: lowers to an invalid IR: {problem}")
    return ir


def extrapolation(model) -> Extrapolation:
    """A TravKAN's domain and base scales, to migrate a format-1/2 lite manifest of it (manifest.migrate)."""
    arrays = [layer_arrays(layer) for layer in model.layers]
    return Extrapolation(model_sha256(model), grid_domain(arrays[0]["grid"], int(model.layers[0].k)),
                         tuple(a["scale_base"] * a["mask"] for a in arrays))


def with_deployment(ir: IR, model) -> IR:
    """The IR carrying the model's operating threshold and intensity scales (model/deployment.py)."""
    return replace(ir, threshold=model_threshold(model), intensity_scales=model_scales(model))


def check_model_hash(ir: IR, model, arg: str | None = None) -> None:
    """Refuse a manifest produced from a different model than the one given."""
    arg = arg or param("lite")
    actual = model_sha256(model)
    if ir.model.sha256 != actual:
        raise InputError(f"{arg}: manifest is from another model (model sha256 {ir.model.sha256[:12]}..., "
                         f"the given model is {actual[:12]}...)")
