"""Precision-independent evaluation plan of an IR, shared by the C and NumPy emitters.

Per layer: the spline block (inputs that own spline edges; knots padded by k on each side and
coefficients padded by k zeros, so the k+1 nonzero bases of any span index one contiguous
[k+1][out] slab; scale_sp folded into the coefficients) and the symbolic block (one sympy
expression per output node, common subexpressions eliminated over the layer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy

from ..ir import IR, Layer, SplineEdge, SymbolicEdge, parse_expr

UNIFORM_RTOL = 1e-9


@dataclass(frozen=True)
class SplineBlock:
    inputs: tuple[int, ...]      # layer inputs that own >= 1 spline edge
    k: int
    n_knots: int                 # G + 2k + 1 (original knots per input)
    knots: np.ndarray            # [n_sp, n_knots + 2k], padded
    coef: np.ndarray             # [n_sp, G + 3k, out], scale_sp folded, zero-padded
    scale_base: np.ndarray       # [n_sp, out]
    uniform: bool                # every grid uniform: O(1) span estimate + one correction
    inv_h: np.ndarray            # [n_sp] 1/spacing (used when uniform)
    inv_dt: np.ndarray           # [n_sp, k, n_padded_knots]: 1/(t[p+q] - t[p]), q = 1..k; 0 if empty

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
class SymbolicBlock:
    inputs: tuple[int, ...]      # inputs feeding >= 1 symbolic edge
    lo: tuple[float, ...]        # union of those edges' fit domains, per input
    hi: tuple[float, ...]
    temps: tuple[tuple[str, sympy.Expr], ...]      # cse temporaries in evaluation order
    outputs: tuple[tuple[int, sympy.Expr], ...]    # (node j, expression added to node j)


@dataclass(frozen=True)
class LayerPlan:
    index: int
    in_dim: int
    out_dim: int
    bias: tuple[float, ...]
    spline: SplineBlock | None
    symbolic: SymbolicBlock | None
    n_pruned: int

    @property
    def has_bias(self) -> bool:
        return any(b != 0.0 for b in self.bias)


def input_symbol(i: int) -> sympy.Symbol:
    return sympy.Symbol(f"in_{i}", real=True)


def _pad_knots(grid: np.ndarray, k: int) -> np.ndarray:
    """k extra knots per side; any strictly increasing values work (their bases get 0 weight)."""
    span = grid[-1] - grid[0]
    h = span / (len(grid) - 1) if span > 0 else 1.0
    left = grid[0] - h * np.arange(k, 0, -1)
    right = grid[-1] + h * np.arange(1, k + 1)
    return np.concatenate([left, grid, right])


def _is_uniform(grid: np.ndarray) -> bool:
    h = (grid[-1] - grid[0]) / (len(grid) - 1)
    if not h > 0:
        return False
    ideal = grid[0] + h * np.arange(len(grid))
    return bool(np.max(np.abs(grid - ideal)) <= UNIFORM_RTOL * h)


def spline_block(layer: Layer, k: int) -> SplineBlock | None:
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
    uniform = all(_is_uniform(g) for g in grids)
    spacing = (grids[:, -1] - grids[:, 0]) / (n_knots - 1)
    inv_h = np.where(spacing > 0, 1.0 / np.where(spacing > 0, spacing, 1.0), 0.0)
    knots = np.stack([_pad_knots(g, k) for g in grids])
    return SplineBlock(inputs, k, n_knots, knots, coef, sb, uniform, inv_h, _inverse_differences(knots, k))


def _inverse_differences(knots: np.ndarray, k: int) -> np.ndarray:
    """The Cox-de Boor denominators, inverted at generation time so the C has no division."""
    n = knots.shape[1]
    out = np.zeros((knots.shape[0], k, n))
    for q in range(1, k + 1):
        diff = knots[:, q:] - knots[:, :n - q]
        with np.errstate(divide="ignore"):
            out[:, q - 1, :n - q] = np.where(diff > 0, 1.0 / np.where(diff > 0, diff, 1.0), 0.0)
    return out


def symbolic_block(layer: Layer) -> SymbolicBlock | None:
    edges = [e for e in layer.edges if isinstance(e, SymbolicEdge)]
    if not edges:
        return None
    x = sympy.Symbol("x")
    per_node: dict[int, sympy.Expr] = {}
    lo: dict[int, float] = {}
    hi: dict[int, float] = {}
    for e in edges:
        parsed = parse_expr(e.expr, e.params)
        subs = {sympy.Symbol(p): sympy.Float(v) for p, v in e.params.items()}
        subs[x] = input_symbol(e.i)
        term = parsed.xreplace(subs)
        per_node[e.j] = per_node.get(e.j, sympy.S.Zero) + term
        lo[e.i] = min(lo.get(e.i, e.domain[0]), e.domain[0])
        hi[e.i] = max(hi.get(e.i, e.domain[1]), e.domain[1])
    nodes = sorted(per_node)
    temps, reduced = sympy.cse([per_node[j] for j in nodes], symbols=sympy.numbered_symbols("t"), order="canonical")
    inputs = tuple(sorted(lo))
    return SymbolicBlock(inputs, tuple(lo[i] for i in inputs), tuple(hi[i] for i in inputs),
                         tuple((str(s), e) for s, e in temps), tuple(zip(nodes, reduced)))


def plan(ir: IR) -> tuple[LayerPlan, ...]:
    out = []
    for index, layer in enumerate(ir.layers):
        out.append(LayerPlan(index, layer.in_dim, layer.out_dim, layer.bias, spline_block(layer, ir.model.k),
                             symbolic_block(layer), len(layer.edges_of("pruned"))))
    return tuple(out)
