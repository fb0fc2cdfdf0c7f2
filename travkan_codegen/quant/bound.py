"""The proved worst-case bound on |margin_fixed - margin| of an integer model (quant/model.py).

``margin`` is the IR's own semantics (ir/reference.py) in real arithmetic at the same inputs: for a
layer-0 input, z = zq / 2^in_frac. The bound is assembled edge by edge, node by node:

* every edge's whole integer contribution -- its int16 features, rounded coefficients and, beyond
  its fitted range, its tail -- is evaluated on every code its input can take (an int16 code: at
  most 65,536) and compared with the edge's formula there, in float64: the largest difference is
  the edge's own error, exactly (no model of the kernels or of rounding is assumed);
* past layer 0 an edge's input is a previous node's sum, off by that node's bound d; the edge's
  formula moves by at most L * d, L its Lipschitz constant (the largest |slope| of the clamped
  formula and of its SiLU tail), enclosed by interval arithmetic on its derivative: the formula's
  tree evaluated over 4,096 sub-intervals with interval dual numbers (ir/interval.py through
  ir.tree.Values, the interpreter every other form uses); narrowing a sum to its code adds half a
  code step, times L (the fitted range's ends are codes, so the clamp adds nothing);
* a node's bound is its bias's rounding plus the bounds of its edges; the margin's is its node's
  (or both logit nodes') plus the rounding of the int32 margin.

``margin_z`` adds the rounding of z to its code (half a step per input, times each edge's L):
the bound against the model at the unrounded z. Both are computed in float64 and widened by
a relative 2^-20 and an absolute 2^-30, far above the float64 rounding of the reference and of
the bound's own sums.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..ir.interval import DUALS, Dual, subintervals
from ..ir.manifest import PPolyEdge, SymbolicEdge
from ..ir.reference import ppoly_edge, symbolic_edge
from ..ir.tree import Values
from .model import EdgeQ, QInput, QLayer, QModel, edge_sums, narrow, outside_codes, outside_silu

SILU_SLOPE = 1.0998  # max |silu'(x)| = 1.0998 (at x = 2.3994)
PIECES = 4096
WIDEN_REL, WIDEN_ABS = 2.0**-20, 2.0**-30


@dataclass(frozen=True)
class Bound:
    margin: float                           # given zq: |margin_q / 2^out_frac - margin(zq / 2^in_frac)|
    margin_z: float                         # given z in [-clip, clip] and zq = round(z 2^in_frac)
    nodes: tuple[tuple[float, ...], ...]    # each layer's node bounds (given zq)
    edges: tuple[tuple[float, ...], ...]    # each layer's edges' own errors (QLayer.edges order)


def lipschitz(e: SymbolicEdge | PPolyEdge, widen: float = 0.0) -> float:
    """max |d/dx| of the edge's formula on its domain (widened by ``widen`` each side), by interval
    dual numbers on PIECES sub-intervals (a piecewise cubic: its derivative bounded piece by piece)."""
    lo, hi = e.domain
    if isinstance(e, PPolyEdge):
        b, c = np.asarray(e.breaks), np.asarray(e.coef)
        h = np.diff(b)[:, None] ** np.arange(c.shape[1] - 1)[None, :]
        return float(np.max(np.sum(np.abs(c[:, 1:]) * np.arange(1, c.shape[1]) * h, axis=1)))
    x = Dual.variable(subintervals(lo - widen, hi + widen, PIECES))
    d = Values(x, e.params, DUALS)(e.tree).d
    slope = float(np.max(np.maximum(np.abs(d.lo), np.abs(d.hi))))
    return slope if math.isfinite(slope) else math.inf


def _edge_value(e: EdgeQ, x: np.ndarray) -> np.ndarray:
    """The edge's value (clamp and tail) less its constant, in float64."""
    v = symbolic_edge(e.source, x) if isinstance(e.source, SymbolicEdge) else ppoly_edge(e.source, x)
    return v - e.const


def _edge_error(q: QLayer, qi: QInput, n: int, e: EdgeQ, env, silu) -> float:
    """The edge's own error as a function of its input's code: inside the fitted range on every code;
    beyond an end on every tail code, plus the tail's slope times half a tail code step where the
    tail code is coarser than the input's. The larger of the two."""
    a = q.fracs[e.j]
    sums = edge_sums(q, qi, n, env)
    err = float(np.max(np.abs(sums / 2.0**a - _edge_value(e, qi.codes / 2.0**qi.frac))))
    end = next((d for d in qi.ends if d.edge == n), None)
    coarse = 0.5 * 2.0**-q.tail_frac if q.tail_shift(qi) > 0 else 0.0
    for t, s, k, code, s_end in zip(outside_codes(q, qi), silu, (end.below, end.above) if end else (0, 0), (0, -1),
                                    (qi.s_lo, qi.s_hi)):
        if t is not None:
            got = sums[code] + k + (narrow(end.coef * (s - s_end), q.end_shift) if end else 0)
            worst = float(np.max(np.abs(got / 2.0**a - _edge_value(e, t / 2.0**q.tail_frac))))
            err = max(err, worst + abs(e.source.tail) * SILU_SLOPE * coarse)
    return err


def _slope(e: EdgeQ) -> float:
    """The Lipschitz constant of the whole edge: its clamped formula, and its tail beyond the range."""
    return max(lipschitz(e.source), abs(e.source.tail) * SILU_SLOPE)


def jump(e: SymbolicEdge | PPolyEdge) -> float:
    """The largest step of the edge's value at a breakpoint (0 for a formula, and for a continuous piecewise
    cubic up to float64 rounding): an input off by any amount may land across it."""
    if not isinstance(e, PPolyEdge) or len(e.breaks) < 3:
        return 0.0
    b, c = np.asarray(e.breaks), np.asarray(e.coef)
    h = np.diff(b)[:-1, None] ** np.arange(c.shape[1])[None, :]
    left = np.sum(c[:-1] * h, axis=1)  # each piece at its right end
    return float(np.max(np.abs(left - c[1:, 0])))


def bound(q: QModel, ir) -> Bound:
    """The proved bound of ``q`` (the integer model of ``ir``)."""
    in_err = [0.0] * q.n_in          # the inputs' errors given zq
    in_err_z = [0.5 * 2.0**-q.in_frac] * q.n_in  # given z
    nodes, edges = [], []
    for li, (layer, ql) in enumerate(zip(ir.layers, q.layers)):
        bias_real = np.asarray(layer.bias, dtype=np.float64).copy()
        for e in ql.edges:
            bias_real[e.j] += e.const
        node = np.abs(np.asarray(ql.bias) / 2.0 ** np.asarray(ql.fracs) - bias_real)
        node_z = node.copy()
        own = [0.0] * len(ql.edges)
        for qi in ql.inputs:
            env, silu = qi.program.run(qi.codes), outside_silu(ql, qi)
            step = 0.5 * 2.0**-qi.frac if qi.shift > 0 else 0.0  # narrowing the previous sum to the code
            for n, e in enumerate(ql.edges):
                if e.i != qi.index:
                    continue
                own[n] = _edge_error(ql, qi, n, e, env, silu)
                slope, gap = _slope(e), jump(e.source)
                for acc, err in ((node, in_err[e.i] + step), (node_z, in_err_z[e.i] + step)):
                    acc[e.j] += own[n] + slope * err + (gap if err > 0 else 0.0)
        nodes.append(tuple(float(v) for v in node))
        edges.append(tuple(own))
        in_err, in_err_z = list(node), list(node_z)
    rounding = 0.5 * 2.0**-q.out_frac if q.out_shift > 0 else 0.0
    last, last_z = (in_err[0], in_err_z[0]) if q.margin else (in_err[0] + in_err[1], in_err_z[0] + in_err_z[1])
    widen = lambda v: v * (1 + WIDEN_REL) + WIDEN_ABS  # noqa: E731
    return Bound(widen(last + rounding), widen(last_z + rounding), tuple(nodes), tuple(edges))
