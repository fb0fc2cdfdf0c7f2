"""Downstream sensitivity, row weights and the per-input sample sets the fitter works on.

Errors are measured on the logit margin m = logit1 - logit0 (argmax, softmax probability and
both AUCs depend on m only). In margin form an output edge g_j moves m with gain 1; a first-layer
edge i -> j is scaled by |g_j'(h_j)| at the hidden values the rows produce -- the full model's
g_j at first, the Lite's own once it exists (``recompute``). Rows are weighted by how close the
full model is to the decision there (``row_weights``): a margin error where the model is sure
barely moves a classification metric. Samples follow the data (equal-count quantile bins) plus
a uniform share over the data range, so the tails are fitted too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .fit import Unit
from .model_arrays import LayerArrays

N_QUANTILE = 768
N_UNIFORM = 256
UNIFORM_SHARE = 0.2
LAYER1_GUARD_MARGIN = 0.25  # guard interval of a hidden input: data range +- 25 %, and all it can reach
CONFIDENT_WEIGHT = 0.1  # weight of a row far from the decision (1 at m = 0)


@dataclass(frozen=True)
class Bins:
    """Rows sorted by the unit's input, cut into equal-count bins; uniform points interpolate."""

    order: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    xq: np.ndarray
    xu: np.ndarray

    def average(self, s2_rows: np.ndarray) -> np.ndarray:
        """Row values [n, E] -> per sample point [N, E] (bin means, then interpolated)."""
        ss = s2_rows[self.order]
        sq = np.add.reduceat(ss, self.starts, axis=0) / (self.ends - self.starts)[:, None]
        su = np.stack([np.interp(self.xu, self.xq, sq[:, e]) for e in range(sq.shape[1])], axis=1)
        return np.concatenate([sq, su])


def row_weights(margin: np.ndarray) -> np.ndarray:
    """CONFIDENT_WEIGHT + (1 - CONFIDENT_WEIGHT) * 4 sigma(m) (1 - sigma(m)): 1 on the decision boundary."""
    p = 0.5 * (1.0 + np.tanh(0.5 * margin))
    return CONFIDENT_WEIGHT + (1.0 - CONFIDENT_WEIGHT) * 4.0 * p * (1.0 - p)


def slope(fn, h: np.ndarray) -> np.ndarray:
    """d fn(j, x)/dx at h [B, in] by central differences, column by column -> [B, in]."""
    step = 1e-6 * np.maximum(1.0, np.abs(h))
    out = np.empty_like(h)
    for j in range(h.shape[1]):
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite models are reported by the caller
            out[:, j] = (fn(j, h[:, j] + step[:, j]) - fn(j, h[:, j] - step[:, j])) / (2 * step[:, j])
    return out


def margin_slope(margin_layer: LayerArrays, h: np.ndarray) -> np.ndarray:
    """g_j'(h_j) of the full model's margin edges at h [B, hidden] -> [B, hidden]."""
    return slope(lambda j, x: margin_layer.edges_from(j, x)[:, 0], h)


def _unit(layer_index: int, i: int, layer: LayerArrays, v: np.ndarray, s2_rows: np.ndarray, lo: float, hi: float,
          glo: float, ghi: float) -> Unit:
    """Quantile points with bin-mean sensitivities, plus uniform points with interpolated ones."""
    order = np.argsort(v, kind="stable")
    vs = v[order]
    nq = min(N_QUANTILE, vs.size)
    starts = np.unique(np.linspace(0, vs.size, nq + 1).astype(int)[:-1])
    ends = np.append(starts[1:], vs.size)
    xq = vs[(starts + ends - 1) // 2]
    xu = np.linspace(lo, hi, N_UNIFORM)
    bins = Bins(order, starts, ends, xq, xu)
    x = np.concatenate([xq, xu])
    w = np.concatenate([np.full(xq.size, (1 - UNIFORM_SHARE) / xq.size), np.full(xu.size, UNIFORM_SHARE / xu.size)])
    y = layer.edges_from(i, x)
    return Unit(layer_index, i, x, w, y, bins.average(s2_rows), list(range(layer.coef.shape[1])), lo, hi, glo, ghi,
                bins)


def build_units(l0: LayerArrays, l1: LayerArrays, z_sub: np.ndarray, h_sub: np.ndarray, rho: np.ndarray,
                z_range: tuple[np.ndarray, np.ndarray], h_range: tuple[np.ndarray, np.ndarray],
                clip: float) -> list[Unit]:
    """One Unit per input node of each layer (layer 0 then the margin layer), inputs in ascending order.

    z_sub/h_sub are the layer inputs of the sampled rows, rho their row weights; z_range/h_range
    the (min, max) over the whole table. Layer-0 guards cover the reachable [-clip, clip]; layer-1
    guards the data range with a margin and all a hidden node can reach.
    """
    s2 = margin_slope(l1, h_sub) ** 2 * rho[:, None]  # [n, hidden]
    units = []
    for i in range(z_sub.shape[1]):
        lo, hi = float(z_range[0][i]), float(z_range[1][i])
        units.append(_unit(0, i, l0, z_sub[:, i], s2, lo, hi, min(lo, -clip), max(hi, clip)))
    reach_lo, reach_hi = reachable_hidden(l0, clip)
    for j in range(h_sub.shape[1]):
        lo, hi = float(h_range[0][j]), float(h_range[1][j])
        pad = LAYER1_GUARD_MARGIN * max(hi - lo, 1e-9)
        glo, ghi = min(lo - pad, float(reach_lo[j])), max(hi + pad, float(reach_hi[j]))
        units.append(_unit(1, j, l1, h_sub[:, j], rho[:, None], lo, hi, glo, ghi))
    return units


def recompute(units: list[Unit], output_slope: np.ndarray, rho: np.ndarray) -> None:
    """Layer-0 sensitivities in the Lite's context: output_slope [n, hidden] is g_j' of the Lite's
    own output edges at the sampled rows' hidden values (0 for a pruned one)."""
    s2 = output_slope ** 2 * rho[:, None]
    for unit in units:
        if unit.layer == 0:
            unit.sens2 = unit.bins.average(s2)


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
