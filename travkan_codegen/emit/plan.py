"""Precision-independent evaluation plan of an IR, shared by the C and NumPy emitters.

Per layer: the spline block (inputs that own spline edges; knots padded by k on each side and
coefficients padded by k zeros, so the k+1 nonzero bases of any span index one contiguous
[k+1][out] slab; scale_sp folded into the coefficients), the bounds block (every input of a kept
symbolic or piecewise-cubic edge with its fitted range, and those edges' nonzero tails: an input
outside its range raises OUT_OF_GRID, adds the tails and is clamped before the formulas read it),
the piecewise-cubic block (each ppoly edge's own breakpoints and pieces, concatenated) and the
symbolic block (one sympy expression per output node, common subexpressions eliminated over the
layer; a sine or cosine whose argument is bounded over its edge's fitted range is a ``BoundedCall``
carrying that bound). A layer without spline edges has
no spline block at all: no knots, no span search, no coefficient slabs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import sympy

from ..ir.bspline import pad_knots, spline_pieces
from ..ir.interval import INTERVALS, Interval
from ..ir.manifest import IR, Layer, PPolyEdge, SplineEdge, SymbolicEdge
from ..ir.tree import Call, call_arguments, to_sympy


@dataclass(frozen=True)
class SplineBlock:
    inputs: tuple[int, ...]      # layer inputs that own >= 1 spline edge
    k: int
    n_knots: int                 # G + 2k + 1 (original knots per input)
    knots: np.ndarray            # [n_sp, n_knots + 2k], padded
    coef: np.ndarray             # [n_sp, G + 3k, out], scale_sp folded, zero-padded
    scale_base: np.ndarray       # [n_sp, out]
    lut: "SpanTable | None"      # bucket -> first candidate span; None: binary search
    inv_dt: np.ndarray           # [n_sp, k, n_padded_knots]: 1/(t[p+q] - t[p]), q = 1..k; 0 if empty
    ppoly: np.ndarray | None     # [n_sp, n_knots, k+1, out]: per-span monomials in u = x - t_s
                                 # (last slab zero, for "outside"); used instead of coef/inv_dt when set

    @property
    def n_sp(self) -> int:
        return len(self.inputs)

    @property
    def n_padded_knots(self) -> int:
        return self.knots.shape[1]

    @property
    def n_padded_coef(self) -> int:
        return self.coef.shape[1]

    @property
    def identity(self) -> bool:
        return self.inputs == tuple(range(len(self.inputs)))


@dataclass(frozen=True)
class BoundsBlock:
    """Inputs of the layer's kept (symbolic, ppoly) edges with their fitted range (one per input:
    manifest.validate), and the nonzero tails of those edges grouped by input: for inputs[a], tail
    tails[t] goes to node nodes[t] for t in first[a] .. first[a + 1] - 1."""

    inputs: tuple[int, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    first: tuple[int, ...]       # [len(inputs) + 1]
    nodes: tuple[int, ...]
    tails: tuple[float, ...]

    @property
    def has_tails(self) -> bool:
        return bool(self.tails)


@dataclass(frozen=True)
class SymbolicBlock:
    inputs: tuple[int, ...]      # inputs feeding >= 1 symbolic edge
    temps: tuple[tuple[str, sympy.Expr], ...]      # cse temporaries in evaluation order
    outputs: tuple[tuple[int, sympy.Expr], ...]    # (node j, expression added to node j)


@dataclass(frozen=True)
class PPolyBlock:
    """The layer's ppoly edges in manifest order. Edge e: input inputs[e] -> node outputs[e], its
    breakpoints breaks[first[e] : first[e] + pieces[e] + 1], its piece m in coef row first[e] - e + m
    (every edge has one more breakpoint than pieces)."""

    inputs: tuple[int, ...]
    outputs: tuple[int, ...]
    first: tuple[int, ...]
    pieces: tuple[int, ...]
    breaks: np.ndarray           # [sum(pieces) + n_edges]
    coef: np.ndarray             # [sum(pieces), degree + 1], lowest power first

    @property
    def n_edges(self) -> int:
        return len(self.inputs)

    @property
    def max_index(self) -> int:
        return max(max(self.inputs), max(self.outputs), self.breaks.size)


@dataclass(frozen=True)
class LayerPlan:
    index: int
    in_dim: int
    out_dim: int
    bias: tuple[float, ...]
    spline: SplineBlock | None
    symbolic: SymbolicBlock | None
    n_pruned: int
    ppoly: PPolyBlock | None = None
    bounds: BoundsBlock | None = None

    @property
    def has_bias(self) -> bool:
        return any(b != 0.0 for b in self.bias)


def input_symbol(i: int) -> sympy.Symbol:
    return sympy.Symbol(f"in_{i}", real=True)


@dataclass(frozen=True)
class SpanTable:
    """O(1) span search: bucket b = floor((x - t_0) * inv_w[a]) gives a lower bound start[a][b] of
    the span, and ``steps`` branch-free increments s += (t[s+1] <= x) reach it exactly. Each start is
    taken one bucket early and ``steps`` covers two buckets, so a rounding error of the bucket index
    (float32 included) cannot miss the span; uniform grids need 1-2 steps, adaptive grids a few."""

    buckets: int
    steps: int
    inv_w: np.ndarray            # [n_sp]
    start: np.ndarray            # [n_sp, buckets] int


MAX_LUT_STEPS = 4


def span_table(grids: np.ndarray) -> SpanTable | None:
    """The smallest bucket table (2, 4, 8 or 16 buckets per knot interval) needing <= 4 steps."""
    n = grids.shape[1]
    if np.any(grids[:, -1] <= grids[:, 0]):
        return None
    for per_interval in (2, 4, 8, 16):
        B = per_interval * (n - 1)
        width = (grids[:, -1] - grids[:, 0]) / B
        edges = grids[:, :1] + width[:, None] * np.arange(-1, B + 2)[None, :]  # bucket b spans edges[b+1..b+2]
        count = np.stack([np.searchsorted(g, e, side="right") for g, e in zip(grids, edges)])
        start = np.clip(count[:, :B] - 1, 0, n - 2)            # span at lo of bucket b-1
        top = np.clip(count[:, 3:B + 3] - 1, 0, n - 2)          # span at hi of bucket b+1
        steps = int(np.max(top - start))
        ulp32 = np.spacing(np.maximum(np.abs(grids[:, 0]), np.abs(grids[:, -1])).astype(np.float32)).astype(np.float64)
        if np.any(width < 64 * ulp32):  # buckets must dwarf float32 rounding of x and of the knots
            return None
        if steps <= MAX_LUT_STEPS:
            return SpanTable(B, max(steps, 1), 1.0 / width, start)
    return None


def spline_block(layer: Layer, k: int, spline_eval: str = "auto") -> SplineBlock | None:
    edges = [e for e in layer.edges if isinstance(e, SplineEdge)]
    if not edges:
        return None
    inputs = tuple(sorted({e.i for e in edges}))
    row = {i: a for a, i in enumerate(inputs)}
    grids = np.asarray(layer.grids, dtype=np.float64)[list(inputs)]
    n_knots = grids.shape[1]
    n_coef = n_knots - k - 1
    coef = np.zeros((len(inputs), n_coef + 2 * k, layer.out_dim))
    sb = np.zeros((len(inputs), layer.out_dim))
    for e in edges:
        coef[row[e.i], k:k + n_coef, e.j] = np.asarray(e.coef) * e.scale_sp
        sb[row[e.i], e.j] = e.scale_base
    knots = np.stack([pad_knots(g, k) for g in grids])
    inv_dt = _inverse_differences(knots, k)
    ppoly = None
    growth = len(inputs) * n_knots * (k + 1) * layer.out_dim / (coef.size + inv_dt.size)
    if spline_eval == "ppoly" or (spline_eval == "auto" and growth <= PPOLY_MAX_GROWTH):
        ppoly = _span_polynomials(grids, coef, k)
    return SplineBlock(inputs, k, n_knots, knots, coef, sb, span_table(grids), inv_dt, ppoly)


# "auto": per-span polynomials (no basis triangle) where they at most double the tables, i.e. narrow
# layers such as hidden -> 2 logits; "ppoly": everywhere (fastest, ~3.4x the tables of a 24-wide layer);
# "basis": de Boor everywhere (smallest).
SPLINE_EVALS = ("auto", "basis", "ppoly")
PPOLY_MAX_GROWTH = 2


def _span_polynomials(grids: np.ndarray, coef: np.ndarray, k: int) -> np.ndarray:
    """grids [n_sp, n_knots], padded coef [n_sp, G+3k, out] -> [n_sp, n_knots, k+1, out]: every edge's
    per-span monomials in u = x - t_s (``bspline.spline_pieces``); the last slab stays 0 ("outside")."""
    n_sp, n_knots = grids.shape
    n_coef = n_knots - k - 1
    result = np.zeros((n_sp, n_knots, k + 1, coef.shape[2]))
    for a in range(n_sp):
        result[a, :n_knots - 1] = spline_pieces(grids[a], coef[a, k:k + n_coef], k)
    return np.where(np.isfinite(result), result, 0.0)  # zero-length spans are never selected


def _inverse_differences(knots: np.ndarray, k: int) -> np.ndarray:
    """The Cox-de Boor denominators, inverted at generation time so the C has no division."""
    n = knots.shape[1]
    out = np.zeros((knots.shape[0], k, n))
    for q in range(1, k + 1):
        diff = knots[:, q:] - knots[:, :n - q]
        with np.errstate(divide="ignore"):
            out[:, q - 1, :n - q] = np.where(diff > 0, 1.0 / np.where(diff > 0, diff, 1.0), 0.0)
    return out


def ppoly_block(layer: Layer) -> PPolyBlock | None:
    edges = [e for e in layer.edges if isinstance(e, PPolyEdge)]
    if not edges:
        return None
    pieces = tuple(len(e.coef) for e in edges)
    first = tuple(int(v) for v in np.cumsum([0] + [p + 1 for p in pieces[:-1]]))
    return PPolyBlock(tuple(e.i for e in edges), tuple(e.j for e in edges), first, pieces,
                      np.concatenate([np.asarray(e.breaks, dtype=np.float64) for e in edges]),
                      np.concatenate([np.asarray(e.coef, dtype=np.float64) for e in edges]))


class BoundedCall(sympy.Function):
    """fn(u) with |u| <= bound proven over the edge's fitted range (args: u, bound): a printer may call
    an implementation valid on that range only (the float32 C: templates/runtime/sin.c)."""

    nargs = 2
    fn = ""


class BoundedSin(BoundedCall):
    fn = "sin"


class BoundedCos(BoundedCall):
    fn = "cos"


BOUNDED_CALLS = {"sin": BoundedSin, "cos": BoundedCos}


def bounded_calls(e: SymbolicEdge) -> dict[Call, Callable[[sympy.Expr], BoundedCall]]:
    """The edge's sin/cos calls with a finite bound on |argument|, each as its BoundedCall builder.
    The formula reads its input clamped into ``domain`` (the bounds block), so the bound is the
    argument's range over the domain, by interval arithmetic on the edge's tree: for an affine
    argument a x + b exactly |a| max(|lo|, |hi|) + |b| (plus float64 rounding outwards)."""
    lo, hi = e.domain
    out = {}
    for call, arg in call_arguments(e.tree, Interval.of(lo, hi), e.params, INTERVALS).items():
        bound = float(arg.mag)
        if call.fn in BOUNDED_CALLS and np.isfinite(bound):
            out[call] = lambda u, f=BOUNDED_CALLS[call.fn], b=sympy.Float(bound): f(u, b)
    return out


def symbolic_block(layer: Layer) -> SymbolicBlock | None:
    edges = [e for e in layer.edges if isinstance(e, SymbolicEdge)]
    if not edges:
        return None
    per_node: dict[int, sympy.Expr] = {}
    for e in edges:
        symbols = {"x": input_symbol(e.i), **{p: sympy.Float(v) for p, v in e.params.items()}}  # x: clamped input
        term = to_sympy(e.tree, symbols, bounded_calls(e))
        per_node[e.j] = per_node.get(e.j, sympy.S.Zero) + term
    nodes = sorted(per_node)
    temps, reduced = sympy.cse([per_node[j] for j in nodes], symbols=sympy.numbered_symbols("t"), order="canonical")
    return SymbolicBlock(tuple(sorted({e.i for e in edges})), tuple((str(s), e) for s, e in temps),
                         tuple(zip(nodes, reduced)))


def bounds_block(layer: Layer) -> BoundsBlock | None:
    kept = [e for e in layer.edges if isinstance(e, (SymbolicEdge, PPolyEdge))]
    if not kept:
        return None
    domain = {e.i: e.domain for e in kept}
    inputs = tuple(sorted(domain))
    first, nodes, tails = [0], [], []
    for i in inputs:
        for e in sorted((e for e in kept if e.i == i and e.tail != 0.0), key=lambda e: e.j):
            nodes.append(e.j)
            tails.append(e.tail)
        first.append(len(nodes))
    return BoundsBlock(inputs, tuple(domain[i][0] for i in inputs), tuple(domain[i][1] for i in inputs),
                       tuple(first), tuple(nodes), tuple(tails))


def plan(ir: IR, spline_eval: str = "auto") -> tuple[LayerPlan, ...]:
    if spline_eval not in SPLINE_EVALS:
        raise ValueError(f"spline_eval must be one of {SPLINE_EVALS}")
    out = []
    for index, layer in enumerate(ir.layers):
        out.append(LayerPlan(index, layer.in_dim, layer.out_dim, layer.bias, spline_block(layer, ir.model.k, spline_eval),
                             symbolic_block(layer), len(layer.edges_of("pruned")), ppoly_block(layer), bounds_block(layer)))
    return tuple(out)
