"""Downstream sensitivity and the per-input sample sets the fitter works on.

Errors are measured on the logit margin (logit 1 - logit 0): argmax, softmax probability and
both AUCs depend on the margin only. An output-layer edge moves the margin with gain 1; a
first-layer edge i -> j is scaled by |d(phi_j1 - phi_j0)/dh_j| at the hidden values the data
produces. Samples follow the data (equal-count quantile bins) plus a uniform share over the
data range, so the tails are fitted too.
"""

from __future__ import annotations

import numpy as np

from .model_arrays import LayerArrays
from .fit import Unit

N_QUANTILE = 768
N_UNIFORM = 256
UNIFORM_SHARE = 0.2
LAYER1_GUARD_MARGIN = 0.25  # guard interval of a hidden input: data range +- 25 %, and all it can reach


def margin_slope(layer: LayerArrays, h: np.ndarray) -> np.ndarray:
    """d(phi_j1 - phi_j0)/dh_j at h [B, in] by central differences in float64 -> [B, in]."""
    step = 1e-6 * np.maximum(1.0, np.abs(h))
    out = np.empty_like(h)
    for j in range(h.shape[1]):
        up = layer.edges_from(j, h[:, j] + step[:, j])
        dn = layer.edges_from(j, h[:, j] - step[:, j])
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite models are reported by the caller
            out[:, j] = ((up[:, 1] - up[:, 0]) - (dn[:, 1] - dn[:, 0])) / (2 * step[:, j])
    return out


def _unit(layer_index: int, i: int, layer: LayerArrays, v: np.ndarray, sens2: np.ndarray, lo: float, hi: float,
          glo: float, ghi: float) -> Unit:
    """Quantile points with bin-mean sensitivities, plus uniform points with interpolated ones."""
    order = np.argsort(v, kind="stable")
    vs, ss = v[order], sens2[order]
    nq = min(N_QUANTILE, vs.size)
    starts = np.linspace(0, vs.size, nq + 1).astype(int)
    starts = np.unique(starts[:-1])
    ends = np.append(starts[1:], vs.size)
    xq = vs[(starts + ends - 1) // 2]
    sq = np.add.reduceat(ss, starts, axis=0) / (ends - starts)[:, None]
    xu = np.linspace(lo, hi, N_UNIFORM)
    su = np.stack([np.interp(xu, xq, sq[:, e]) for e in range(sq.shape[1])], axis=1)
    x = np.concatenate([xq, xu])
    w = np.concatenate([np.full(xq.size, (1 - UNIFORM_SHARE) / xq.size), np.full(xu.size, UNIFORM_SHARE / xu.size)])
    y = layer.edges_from(i, x)
    js = list(range(layer.coef.shape[1]))
    return Unit(layer_index, i, x, w, y, np.concatenate([sq, su]), js, lo, hi, glo, ghi)


def build_units(layers: list[LayerArrays], z_sub: np.ndarray, h_sub: np.ndarray, z_range: tuple[np.ndarray, np.ndarray],
                h_range: tuple[np.ndarray, np.ndarray], clip: float) -> list[Unit]:
    """One Unit per input node of each layer (layer 0 then layer 1), inputs in ascending order.

    z_sub/h_sub are the layer inputs of the sampled rows; z_range/h_range the (min, max) over the
    whole table. Layer-0 guards cover the reachable [-clip, clip]; layer-1 guards the data range
    with a margin.
    """
    l0, l1 = layers
    slope2 = margin_slope(l1, h_sub) ** 2  # [n, hidden]
    units = []
    for i in range(z_sub.shape[1]):
        lo, hi = float(z_range[0][i]), float(z_range[1][i])
        units.append(_unit(0, i, l0, z_sub[:, i], slope2, lo, hi, min(lo, -clip), max(hi, clip)))
    ones = np.ones((h_sub.shape[0], l1.coef.shape[1]))
    reach_lo, reach_hi = reachable_hidden(l0, clip)
    for j in range(h_sub.shape[1]):
        lo, hi = float(h_range[0][j]), float(h_range[1][j])
        pad = LAYER1_GUARD_MARGIN * max(hi - lo, 1e-9)
        glo, ghi = min(lo - pad, float(reach_lo[j])), max(hi + pad, float(reach_hi[j]))
        units.append(_unit(1, j, l1, h_sub[:, j], ones, lo, hi, glo, ghi))
    return units


def reachable_hidden(l0: LayerArrays, clip: float, n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of every hidden node over all inputs in [-clip, clip]^d (sum of per-edge extremes
    on a dense grid): a layer-1 pole or exp guard must hold there, not only on the data."""
    x = np.linspace(-clip, clip, n)
    lo = np.zeros(l0.coef.shape[1])
    hi = np.zeros(l0.coef.shape[1])
    for i in range(l0.coef.shape[0]):
        v = l0.edges_from(i, x)
        lo += v.min(axis=0)
        hi += v.max(axis=0)
    return lo, hi
