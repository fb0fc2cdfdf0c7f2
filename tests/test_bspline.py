"""The one float64 NumPy B-spline basis and piecewise-polynomial form (ir/bspline.py) against the
torch basis, an independent scalar recursion and each other, on non-uniform and repeated knots:
one shared implementation must not hide a divergence from the model it stands for."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_kan import cox_de_boor

from travkan_codegen.ir.bspline import bspline_basis, pad_knots, spline_pieces
from travkan_codegen.model.kan import b_spline_basis, extend_grid
from travkan_codegen.symbolic.model_arrays import LayerArrays

K = 3


def grids(seed: int = 0, n_in: int = 4, G: int = 7) -> np.ndarray:
    """[n_in, G+2k+1]: quantile-like non-uniform knots per input; input 0 has a triple knot."""
    rng = np.random.default_rng(seed)
    inner = np.sort(rng.uniform(-2.0, 2.0, (n_in, G + 1)), axis=1)
    inner[0, 3:6] = inner[0, 3]
    return extend_grid(torch.from_numpy(inner), K).numpy()


def probes(g: np.ndarray, n: int = 401) -> np.ndarray:
    """[N, in]: a sweep past both ends plus every knot and its float neighbours, per input."""
    sweep = np.linspace(g.min() - 0.5, g.max() + 0.5, n)[:, None].repeat(g.shape[0], 1)
    knots = g.T
    return np.concatenate([sweep, knots, np.nextafter(knots, -np.inf), np.nextafter(knots, np.inf)])


def test_numpy_basis_equals_torch_basis_float64():
    g = grids()
    x = probes(g)
    got = bspline_basis(x, g, K)
    want = b_spline_basis(torch.from_numpy(x), torch.from_numpy(g), K).numpy()
    assert got.shape == want.shape == (x.shape[0], g.shape[0], g.shape[1] - K - 1)
    assert np.abs(got - want).max() <= 1e-14
    assert np.all(got[x < g[:, 0]] == 0) and np.all(got[x >= g[:, -1]] == 0)  # half-open support, exactly 0


def test_numpy_basis_equals_scalar_recursion_at_repeated_knots():
    g = grids(1)[:1]
    t = g[0].tolist()
    x = probes(g, 201)
    want = np.array([[cox_de_boor(v, t, m, K) for m in range(len(t) - K - 1)] for v in x[:, 0]])
    assert np.abs(bspline_basis(x, g, K)[:, 0] - want).max() <= 1e-13


@pytest.mark.parametrize("seed", [0, 2])
def test_pieces_reproduce_the_basis_sum(seed):
    """Horner on spline_pieces equals sum_m coef_m B_m on every non-empty interval, 0 outside."""
    g = grids(seed)
    coef = np.random.default_rng(seed + 10).normal(0.0, 1.0, (g.shape[0], g.shape[1] - K - 1, 3))
    x = probes(g)
    for i in range(g.shape[0]):
        c = spline_pieces(g[i], coef[i], K)  # [n_knots-1, k+1, 3]
        m = np.searchsorted(g[i], x[:, i], side="right") - 1
        inside = (m >= 0) & (m < c.shape[0])
        mm = np.clip(m, 0, c.shape[0] - 1)
        u = x[:, i] - g[i][mm]
        horner = sum(c[mm, q] * u[:, None] ** q for q in range(K + 1))
        want = bspline_basis(x[:, i:i + 1], g[i:i + 1], K)[:, 0] @ coef[i]
        assert np.abs(np.where(inside[:, None], horner, 0.0) - want).max() <= 1e-12 * max(1.0, np.abs(want).max())


def test_pieces_ignore_the_padding_knots():
    """The padding only carries zero coefficients: the mean-spacing pad and any other strictly
    increasing pad give bit-identical pieces (the C tables and the symbolic stage rely on one form)."""
    g = grids(3)[1]
    coef = np.random.default_rng(4).normal(0.0, 1.0, g.size - K - 1)
    assert np.all(np.diff(pad_knots(g, K)) > 0)
    from scipy.interpolate import BSpline, PPoly

    other = np.concatenate([g[0] - 0.1 * np.arange(K, 0, -1) ** 2, g, g[-1] + 7.0 * np.arange(1, K + 1)])
    c = PPoly.from_spline(BSpline(other, np.concatenate([np.zeros(K), coef, np.zeros(K)]), K, extrapolate=False)).c
    assert np.array_equal(spline_pieces(g, coef, K), c[::-1, K:K + g.size - 1].T)


def test_symbolic_sampler_equals_the_basis():
    """LayerArrays.edges_from (fast piecewise path of the symbolic stage) vs the full basis."""
    g = grids(5)
    rng = np.random.default_rng(6)
    n_in, out = g.shape[0], 3
    a = LayerArrays(g, rng.normal(0, 1, (n_in, out, g.shape[1] - K - 1)), rng.normal(0, 1, (n_in, out)),
                    rng.uniform(0.5, 1.5, (n_in, out)), (rng.random((n_in, out)) > 0.2).astype(float))
    x = probes(g)
    basis = bspline_basis(x, g, K)
    for i in range(n_in):
        xi = x[:, i]
        want = a.mask[i] * (a.scale_base[i] * xi[:, None] / (1 + np.exp(-xi[:, None]))
                            + a.scale_sp[i] * np.einsum("nm,om->no", basis[:, i], a.coef[i]))
        assert np.abs(a.edges_from(i, xi) - want).max() <= 1e-12 * max(1.0, np.abs(want).max())
