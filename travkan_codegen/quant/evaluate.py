"""The integer model evaluated in NumPy (int64, vectorised over cells): its meaning, which the C and
NumPy targets reproduce bit for bit, and where the self-test's goldens come from."""

from __future__ import annotations

import numpy as np

from ..ir.reference import FLAG_CLIPPED, FLAG_NONFINITE, FLAG_OUT_OF_DOMAIN, FLAG_OUT_OF_GRID
from .model import QLayer, QModel, narrow

ZQ_NONFINITE = -32768  # the code NAME_quantize_f32 writes for a NaN or infinite input


def layer_forward(layer: QLayer, src: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Source values [n, in] (codes in layer 0, the previous sums after) -> (sums [n, out], out of grid [n])."""
    n = src.shape[0]
    acc = np.tile(np.asarray(layer.bias, dtype=np.int64), (n, 1))
    outside = np.zeros(n, dtype=bool)
    env = {}
    for q in layer.inputs:
        v = narrow(src[:, q.index], q.shift)
        below, above = v < q.lo, v > q.hi
        outside |= below | above
        env.update(q.program.run(np.clip(v, q.lo, q.hi)))
        if q.ends:
            out = below | above
            s = layer.silu.run(narrow(v, layer.tail_shift(q)))[layer.silu.output] if layer.silu else 0
            for e in q.ends:
                acc[:, e.node] += np.where(out, narrow(e.coef * (s - np.where(below, q.s_lo, q.s_hi)), layer.end_shift)
                                            + np.where(below, e.below, e.above), 0)
    for t in layer.terms:
        acc[:, t.node] += t.coef * env[t.feature]
    return acc, outside


def forward(q: QModel, zq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """zq int16 codes [n, n_in] -> (margin in Q(out_frac) [n], flags [n]), as NAME_q_batch computes them."""
    z = np.asarray(zq, dtype=np.int64).reshape(-1, q.n_in)
    nonfinite = (z == ZQ_NONFINITE).any(axis=1)
    z = np.where(nonfinite[:, None], 0, z)
    flags = np.where((np.abs(z) > q.clip_q).any(axis=1), FLAG_CLIPPED, 0)
    z = np.clip(z, -q.clip_q, q.clip_q)
    if q.dom_lo is not None:
        flags |= np.where(((z < np.asarray(q.dom_lo)) | (z > np.asarray(q.dom_hi))).any(axis=1), FLAG_OUT_OF_DOMAIN, 0)
    v = z
    for layer in q.layers:
        v, off = layer_forward(layer, v)
        flags |= np.where(off, FLAG_OUT_OF_GRID, 0)
    margin = narrow(v[:, 0] if q.margin else v[:, 1] - v[:, 0], q.out_shift)
    return np.where(nonfinite, 0, margin), np.where(nonfinite, FLAG_NONFINITE, flags)


def traversable(q: QModel, margin: np.ndarray, flags: np.ndarray, ood: str) -> np.ndarray:
    """NAME_classify_q_batch: margin > NAME_THRESHOLD_Q, never for a non-finite input, nor (ood "unknown")
    for a cell out of the domain."""
    undecided = FLAG_NONFINITE | (FLAG_OUT_OF_DOMAIN if ood == "unknown" else 0)
    return ((np.asarray(flags) & undecided) == 0) & (np.asarray(margin) > q.threshold_q)
