"""The IR's semantics in float64 NumPy: the one evaluator of a manifest, independent of the generated code.

It follows the KAN's semantics (full Cox-de Boor over every basis, ``bspline``), evaluates symbolic
edges through sympy's own lambdify and normalises as the generated code does. The emitters embed
its golden vectors, the parity tests use it as the second reference besides torch, and the
symbolic stage checks and explains its manifests with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy

from .bspline import bspline_basis, silu
from .manifest import DEFAULT_OOD, IR, Domain, Layer, Normalization, PPolyEdge, SplineEdge, SymbolicEdge, parse_expr

FLAG_NONFINITE = 1
FLAG_OUT_OF_GRID = 2
FLAG_CLIPPED = 4
FLAG_OUT_OF_DOMAIN = 8


@lru_cache(maxsize=4096)
def _edge_function(expr: str, names: tuple[str, ...]):
    parsed = parse_expr(expr, dict.fromkeys(names, 0.0))
    return sympy.lambdify([sympy.Symbol("x"), *map(sympy.Symbol, names)], parsed, modules="numpy")


def formula(e: SymbolicEdge, x: np.ndarray) -> np.ndarray:
    """expr(x; params) for x [B] -> [B], without the clamp: the fitted formula itself."""
    names = tuple(sorted(e.params))
    fn = _edge_function(e.expr, names)
    out = fn(x, *(e.params[n] for n in names))
    return np.broadcast_to(np.asarray(out, dtype=np.float64), x.shape)


def symbolic_edge(e: SymbolicEdge, x: np.ndarray) -> np.ndarray:
    """phi(x) for x [B] -> [B]: the formula on x clamped into the domain, then the tail beyond it."""
    c = np.clip(x, *e.domain)
    return extrapolated(formula(e, c), x, c, e.tail)


def extrapolated(inside: np.ndarray, x: np.ndarray, c: np.ndarray, tail: float) -> np.ndarray:
    """A kept edge's value from its value at c = clamp(x) (``inside``): + tail * (silu(x) - silu(c)),
    exactly 0 where x is inside (x == c); the parent edge's SiLU asymptote beyond its range."""
    if tail == 0.0:
        return inside
    with np.errstate(over="ignore", invalid="ignore"):
        return inside + np.where(x == c, 0.0, tail * (silu(x) - silu(c)))


def spline_edge(e: SplineEdge, basis: np.ndarray, base: np.ndarray) -> np.ndarray:
    """phi(x) = scale_base*silu(x) + scale_sp*sum_m coef[m]*B_m(x) from the input's bases [B, G+k] and silu [B]."""
    return e.scale_base * base + e.scale_sp * (basis @ np.asarray(e.coef))


def ppoly_edge(e: PPolyEdge, x: np.ndarray) -> np.ndarray:
    """phi(x) for x [B] -> [B]: x clamped into [breaks[0], breaks[-1]], Horner on its piece, the tail beyond."""
    return extrapolated(ppoly_values(np.asarray(e.breaks), np.asarray(e.coef), x), x, np.clip(x, *e.domain), e.tail)


def ppoly_values(b: np.ndarray, c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Breakpoints b [P+1], pieces c [P, degree+1] (lowest power first), x [B] -> [B]."""
    xc = np.clip(x, b[0], b[-1])
    m = np.searchsorted(b[1:-1], xc, side="right")
    u = xc - b[m]
    acc = c[m, -1]
    for q in range(c.shape[1] - 2, -1, -1):
        acc = acc * u + c[m, q]
    return acc


@dataclass(frozen=True)
class PPolyTables:
    """Many piecewise cubics padded to one shape, for one vectorised evaluation: interior breakpoints
    [n, max(P_max - 1, 1)] padded with +inf (never passed), piece starts [n, P_max], pieces
    [n, P_max, degree + 1] (0 beyond an edge's own), domain ends lo, hi [n]."""

    lo: np.ndarray
    hi: np.ndarray
    inner: np.ndarray
    start: np.ndarray
    coef: np.ndarray


def ppoly_tables(edges: list[tuple[np.ndarray, np.ndarray]]) -> PPolyTables:
    """From (breaks [P+1], pieces [P, degree+1]) per edge."""
    n, width = len(edges), max(len(c) for _, c in edges)
    inner = np.full((n, max(width - 1, 1)), np.inf)
    start = np.zeros((n, width))
    coef = np.zeros((n, width, np.asarray(edges[0][1]).shape[1]))
    lo, hi = np.empty(n), np.empty(n)
    for e, (b, c) in enumerate(edges):
        b = np.asarray(b, dtype=np.float64)
        inner[e, :b.size - 2] = b[1:-1]
        start[e, :b.size - 1] = b[:-1]
        coef[e, :b.size - 1] = c
        lo[e], hi[e] = b[0], b[-1]
    return PPolyTables(lo, hi, inner, start, coef)


def ppoly_batch(t: PPolyTables, X: np.ndarray) -> np.ndarray:
    """Every edge at once: X [B, n] (column e is edge e's input) -> [B, n]; the same operations as
    ``ppoly_values``, so the same bits."""
    xc = np.clip(X, t.lo, t.hi)
    m = (xc[:, :, None] >= t.inner[None, :, :]).sum(axis=2)
    rows = np.arange(X.shape[1])[None, :]
    u = xc - t.start[rows, m]
    c = t.coef[rows, m]
    acc = c[:, :, -1]
    for q in range(c.shape[2] - 2, -1, -1):
        acc = acc * u + c[:, :, q]
    return acc


def margin_logits(m: np.ndarray) -> np.ndarray:
    """The margin node [B, 1] as the two logits (-m/2, m/2): same softmax, argmax and m."""
    half = 0.5 * m[:, 0]
    return np.stack([-half, half], axis=1)


def layer_forward(layer: Layer, k: int, v: np.ndarray, magnitude: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """v [B, in] -> (node values [B, out], out-of-grid flag per row). If ``magnitude`` [B] is
    given, the absolute value of every term summed (bias and edges) is added to it: the scale
    that floating-point rounding error is proportional to."""
    out = np.broadcast_to(np.asarray(layer.bias), (v.shape[0], layer.out_dim)).copy()
    terms = [] if magnitude is None else [np.abs(out).sum(axis=1)]
    off = np.zeros(v.shape[0], dtype=bool)
    grids = np.asarray(layer.grids)
    splines = layer.edges_of("spline")
    if splines:
        basis = bspline_basis(v, grids, k)
        base = silu(v)
        used = sorted({e.i for e in splines})
        off |= ((v[:, used] < grids[used, 0]) | (v[:, used] >= grids[used, -1])).any(axis=1)
        for e in splines:
            assert isinstance(e, SplineEdge)
            term = spline_edge(e, basis[:, e.i], base[:, e.i])
            out[:, e.j] += term
            if magnitude is not None:
                terms.append(np.abs(term))
    for e in layer.edges:
        if not isinstance(e, (SymbolicEdge, PPolyEdge)):
            continue
        x = v[:, e.i]
        term = symbolic_edge(e, x) if isinstance(e, SymbolicEdge) else ppoly_edge(e, x)
        out[:, e.j] += term
        if magnitude is not None:
            terms.append(np.abs(term))
        off |= (x < e.domain[0]) | (x > e.domain[1])
    if magnitude is not None:
        magnitude += np.sum(terms, axis=0)
    return out, off


def normalize(nrm: Normalization, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The generated code's normalisation, z = clip((x - mean) * (1/std), -clip, clip): a product by
    the reciprocal the code stores, not a division (they differ by an ulp). X [B, d] -> (z, flags)."""
    X = np.asarray(X, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        z = (X - np.asarray(nrm.mean)) * np.asarray(nrm.inv_std)
        clipped = (np.abs(z) > nrm.clip).any(axis=1)
    z = np.clip(z, -nrm.clip, nrm.clip)
    flags = np.where(~np.isfinite(X).all(axis=1), FLAG_NONFINITE, 0) | np.where(clipped, FLAG_CLIPPED, 0)
    return z, flags


def traversable(margin: np.ndarray, flags: np.ndarray, threshold: float, ood: str = DEFAULT_OOD) -> np.ndarray:
    """The decision of NAME_classify_f32_batch and NAME.predict: margin > threshold, never for a cell
    with a non-finite input, and under the "unknown" policy never for a cell out of the model's domain."""
    undecided = FLAG_NONFINITE | (FLAG_OUT_OF_DOMAIN if ood == "unknown" else 0)
    return ((np.asarray(flags) & undecided) == 0) & (np.asarray(margin) > threshold)


def domain_bounds(domain: Domain) -> tuple[np.ndarray, np.ndarray]:
    """The bounds a cell's normalised inputs must stay within, [lo - margin], [hi + margin]."""
    return np.asarray(domain.lo) - domain.margin, np.asarray(domain.hi) + domain.margin


def out_of_domain(domain: Domain, z: np.ndarray) -> np.ndarray:
    """Rows [B] of the normalised (clipped) inputs z [B, d] with some input beyond the domain bounds."""
    lo, hi = domain_bounds(domain)
    with np.errstate(invalid="ignore"):
        return ~((z >= lo) & (z <= hi)).all(axis=1)


def forward_normalized(ir: IR, Z: np.ndarray, magnitude: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Normalised inputs [B, d] -> (logits, flags); a row with any NaN/Inf gives zeros + the flag; a
    row outside the domain (``out_of_domain``) FLAG_OUT_OF_DOMAIN. ``magnitude``: see ``layer_forward``."""
    v = np.asarray(Z, dtype=np.float64)
    nan_rows = ~np.isfinite(v).all(axis=1)
    v = np.where(nan_rows[:, None], 0.0, v)
    flags = np.zeros(v.shape[0], dtype=np.int64)
    if ir.domain is not None:
        flags |= np.where(out_of_domain(ir.domain, v), FLAG_OUT_OF_DOMAIN, 0)
    for layer in ir.layers:
        v, off = layer_forward(layer, ir.model.k, v, magnitude)
        flags |= np.where(off, FLAG_OUT_OF_GRID, 0)
    if ir.margin:
        v = margin_logits(v)
    v[nan_rows] = 0.0
    flags[nan_rows] = FLAG_NONFINITE
    return v, flags


def forward(ir: IR, X: np.ndarray, magnitude: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Raw features [B, d] -> (logits [B, n_out], flags [B]) under the generated code's policy:
    NaN anywhere in a row gives logits 0 and only the non-finite flag; +-Inf clips to +-clip."""
    z, flags = normalize(ir.normalization, X)
    y, f2 = forward_normalized(ir, z, magnitude)
    nan_rows = np.isnan(np.asarray(X, dtype=np.float64)).any(axis=1)
    return y, np.where(nan_rows, FLAG_NONFINITE, flags | f2)
