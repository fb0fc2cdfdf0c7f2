"""Hand-built IR fixtures (random grids and coefficients) for the emitter and parity tests."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from travkan_codegen import __version__
from travkan_codegen.ir.manifest import (IR, Layer, ModelInfo, Normalization, PPolyEdge, PrunedEdge, SplineEdge,
                                         SymbolicEdge, grid_domain)


def random_grid(rng: np.random.Generator, G: int, k: int, lo: float, hi: float, uniform: bool) -> np.ndarray:
    """pykan-style: G+1 interior knots (uniform, or quantile-like sorted samples), k extension knots per side."""
    if uniform:
        inner = np.linspace(lo, hi, G + 1)
    else:
        inner = np.sort(rng.uniform(lo, hi, G + 1))
        inner[0], inner[-1] = lo, hi
    h = (inner[-1] - inner[0]) / G
    return np.concatenate([inner[0] - h * np.arange(k, 0, -1), inner, inner[-1] + h * np.arange(1, k + 1)])


def spline_ir(widths=(5, 4, 2), G=6, k=3, seed=0, uniform=False, mask_frac=0.2, sha="0" * 64) -> IR:
    rng = np.random.default_rng(seed)
    layers = []
    for li, (n_in, n_out) in enumerate(zip(widths[:-1], widths[1:])):
        span = 2.5 if li == 0 else 1.5
        grids = tuple(tuple(random_grid(rng, G, k, -span, span, uniform)) for _ in range(n_in))
        edges = []
        for j in range(n_out):
            for i in range(n_in):
                if rng.random() < mask_frac and not (i == 0 and j == 0):
                    continue
                edges.append(SplineEdge(i, j, tuple(rng.normal(0, 0.5, G + k)), float(rng.normal(0, 0.5)),
                                        float(rng.uniform(0.3, 1.2))))
        layers.append(Layer(n_in, n_out, grids, tuple(0.0 for _ in range(n_out)), tuple(edges)))
    d = widths[0]
    norm = Normalization(tuple(rng.normal(0, 3, d)), tuple(rng.uniform(0.5, 4.0, d)), 5.0)
    info = ModelInfo(sha, tuple(f"f{i}" for i in range(d)), tuple(widths), k)
    return IR("spline", {"name": "travkan-codegen", "version": __version__}, info, norm, tuple(layers), {},
              domain=grid_domain(layers[0].grids, k))


SYMBOLIC = (
    ("linear", "p0*x", ("p0",)),
    ("quadratic", "p0*x**2 + p1*x", ("p0", "p1")),
    ("exp", "p0*exp(p1*x)", ("p0", "p1")),
    ("sin", "p0*sin(p1*x + p2)", ("p0", "p1", "p2")),
    ("rational", "p0*x/(1 + p1*x**2)", ("p0", "p1")),
    ("tanh", "p0*tanh(p1*x)", ("p0", "p1")),
    ("cubic", "p0*x**3 + p1*x", ("p0", "p1")),
)


def random_ppoly(rng: np.random.Generator, i: int, j: int, lo: float = -2.5, hi: float = 2.5) -> PPolyEdge:
    """1-5 cubic pieces on sorted random breakpoints over [lo, hi] (not continuous: parity only)."""
    n = int(rng.integers(1, 6))
    inner = np.sort(rng.uniform(lo, hi, n - 1))
    breaks = np.concatenate([[lo], inner, [hi]])
    coef = rng.normal(0, 0.6, (n, 4)) * np.array([1.0, 1.0, 0.5, 0.2])
    return PPolyEdge(i, j, tuple(float(b) for b in breaks), tuple(tuple(float(c) for c in row) for row in coef))


def lite_ir(widths=(5, 4, 2), G=6, k=3, seed=1, n_spline=2, sha="0" * 64, margin=False, ppoly=0.0) -> IR:
    """A lite manifest: mostly symbolic edges, a few spline fallbacks, a few pruned edges; with
    ``ppoly`` that share of the edges piecewise cubic; ``margin``: one margin node last."""
    base = spline_ir(widths[:-1] + (1,) if margin else widths, G, k, seed, mask_frac=0.0, sha=sha)
    rng = np.random.default_rng(seed + 100)
    tails = np.random.default_rng(seed + 200)  # each kept edge's SiLU asymptote beyond its domain (-3, 3)
    layers = []
    for li, layer in enumerate(base.layers):
        edges = []
        families = SYMBOLIC if li == 0 else [f for f in SYMBOLIC if f[0] in ("linear", "sin", "rational", "tanh")]
        spline_left = n_spline
        for e in layer.edges:
            r = rng.random()
            if r < 0.12:
                edges.append(PrunedEdge(e.i, e.j, "small", float(rng.normal(0, 0.01))))
            elif spline_left and r < 0.3:
                edges.append(e)
                spline_left -= 1
            elif rng.random() < ppoly:
                edges.append(replace(random_ppoly(rng, e.i, e.j, -3.0, 3.0), tail=float(tails.normal(0, 0.5))))
            else:
                fam, expr, names = families[int(rng.integers(len(families)))]
                params = {n: float(rng.uniform(-1.5, 1.5)) for n in names}
                if fam == "rational":  # keep the pole off the real line
                    params["p1"] = abs(params["p1"])
                edges.append(SymbolicEdge(e.i, e.j, fam, expr, params, (-3.0, 3.0),
                                          {"rms": 0.01, "linf": 0.05, "logit_rms": 0.001}, float(tails.normal(0, 0.5))))
        bias = tuple(float(b) for b in rng.normal(0, 0.3, layer.out_dim))
        grids = layer.grids if any(e.kind == "spline" for e in edges) else ()
        layers.append(Layer(layer.in_dim, layer.out_dim, grids, bias, tuple(edges)))
    info = ModelInfo(base.model.sha256, base.model.feature_names, tuple(widths), k)
    return IR("lite", base.generator, info, base.normalization, tuple(layers), {"note": "fixture"},
              output="margin" if margin else "logits", domain=base.domain)
