"""The KAN layer: B-spline basis, grid update and refinement, and parity with pykan itself."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from torch.nn import functional as F

from travkan_codegen.model.kan import (KANLayer, TravKAN, _SplineProduct, b_spline_basis, extend_grid, fit_coefficients,
                                      refit_coefficients)


def cox_de_boor(x: float, t: list[float], m: int, p: int) -> float:
    """Independent scalar recursion (textbook form, 0/0 := 0, half-open order 0)."""
    if p == 0:
        return 1.0 if t[m] <= x < t[m + 1] else 0.0
    out = 0.0
    if t[m + p] != t[m]:
        out += (x - t[m]) / (t[m + p] - t[m]) * cox_de_boor(x, t, m, p - 1)
    if t[m + p + 1] != t[m + 1]:
        out += (t[m + p + 1] - x) / (t[m + p + 1] - t[m + 1]) * cox_de_boor(x, t, m + 1, p - 1)
    return out


def nonuniform_grid(G: int, k: int, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    inner = np.sort(np.concatenate([[-1.0, 1.0], rng.uniform(-1, 1, G - 1)]))
    return extend_grid(torch.tensor(inner[None, :], dtype=torch.float64), k)


def test_basis_matches_independent_cox_de_boor_on_nonuniform_grid():
    k, G = 3, 7
    grid = nonuniform_grid(G, k)
    t = grid[0].tolist()
    xs = np.concatenate([np.linspace(t[0] - 0.3, t[-1] + 0.3, 301), t])  # includes every knot
    basis = b_spline_basis(torch.tensor(xs[:, None]), grid, k)[:, 0, :].numpy()
    ref = np.array([[cox_de_boor(x, t, m, k) for m in range(G + k)] for x in xs])
    assert np.abs(basis - ref).max() <= 1e-12


def test_basis_at_repeated_knots_takes_textbook_values():
    """Quantile knots repeat for discrete features; the basis must stay the textbook one there
    (pykan's per-order nan_to_num would zero B_4 just left of this triple knot)."""
    k = 3
    grid = extend_grid(torch.tensor([[-1.0, -0.5, 0.0, 0.0, 0.0, 0.5, 1.0]], dtype=torch.float64), k)
    t = grid[0].tolist()
    xs = np.concatenate([np.linspace(-2, 2, 801), [-1e-17, 0.0, 1e-17]])
    basis = b_spline_basis(torch.tensor(xs[:, None]), grid, k)[:, 0, :].numpy()
    ref = np.array([[cox_de_boor(x, t, m, k) for m in range(len(t) - k - 1)] for x in xs])
    assert np.abs(basis - ref).max() <= 1e-12
    assert basis[-3, 4] == pytest.approx(1.0)


def test_basis_partition_of_unity_inside_and_zero_outside():
    k, G = 3, 9
    grid = nonuniform_grid(G, k, seed=3)
    t = grid[0]
    inside = torch.linspace(float(t[k]), float(t[G + k]), 500, dtype=torch.float64)[:-1]
    s = b_spline_basis(inside[:, None], grid, k).sum(-1)
    assert torch.allclose(s, torch.ones_like(s), atol=1e-13, rtol=0)
    outside = torch.tensor([float(t[0]) - 1e-9, float(t[-1]), float(t[-1]) + 1.0, -1e6, 1e6], dtype=torch.float64)
    assert torch.all(b_spline_basis(outside[:, None], grid, k) == 0)
    nonfinite = torch.tensor([[float("nan")], [float("inf")], [-float("inf")]], dtype=torch.float64)
    assert torch.all(b_spline_basis(nonfinite, grid, k) == 0)


def random_layer(in_dim: int, out_dim: int, G: int, seed: int) -> KANLayer:
    torch.manual_seed(seed)
    layer = KANLayer(in_dim, out_dim, G).double()
    with torch.no_grad():
        layer.coef.normal_()
        layer.scale_base.normal_()
        layer.scale_sp.normal_()
    return layer


def test_refine_nested_8_to_24_reproduces_edges():
    layer = random_layer(3, 4, 8, seed=1)
    x = torch.rand(4000, 3, dtype=torch.float64) * 2 - 1
    child = layer.refined(24, x)
    assert child.grid.shape == (3, 24 + 7) and child.coef.shape == (3, 4, 27)
    err = (child.edge_values(x) - layer.edge_values(x)).abs().max().item()
    assert err <= 1e-6, err


def test_refine_40_to_48_is_lossy_and_measured(capsys):
    layer = random_layer(3, 4, 40, seed=2)
    x = torch.rand(4000, 3, dtype=torch.float64) * 2 - 1
    child = layer.refined(48, x)
    err = (child.edge_values(x) - layer.edge_values(x)).abs().max().item()
    peak = layer.edge_values(x).abs().max().item()
    nested = layer.refined(80, x)
    err80 = (nested.edge_values(x) - layer.edge_values(x)).abs().max().item()
    with capsys.disabled():
        print(f"\n[refine] 40->48 max edge error {err:.3e} ({100 * err / peak:.2f} % of peak {peak:.2f}); "
              f"40->80 (nested) {err80:.1e}")
    assert err80 <= 1e-6
    assert err > 1e3 * err80  # 40 -> 48 really is not nested


def test_update_grid_from_samples_moves_knots_to_quantiles_and_keeps_spline():
    layer = KANLayer(2, 3, 8).double()
    torch.manual_seed(0)
    x = torch.cat([(torch.randn(3000, 1) * 0.4).clamp(-1, 1), torch.rand(3000, 1) ** 2 * 2 - 1], 1).double()
    smooth = torch.stack([torch.sin(2 * x + j) for j in range(3)], dim=2)  # [B, in, out]
    layer.coef.data = fit_coefficients(x, smooth, layer.grid, 3)
    before = layer.spline_values(x)
    layer.update_grid_from_samples(x)
    inner = layer.grid[:, 3:-3]
    xs = torch.sort(x, 0).values
    expected = 0.98 * xs[[int(3000 / 8 * i) for i in range(8)] + [-1]].T + 0.02 * torch.stack(
        [torch.linspace(float(xs[0, d]), float(xs[-1, d]), 9, dtype=torch.float64) for d in range(2)])
    assert torch.allclose(inner, expected, atol=1e-12)
    assert float(layer.grid[0, 3]) == pytest.approx(float(x[:, 0].min()))
    assert float(layer.grid[1, -4]) == pytest.approx(float(x[:, 1].max()))
    # the old spline part is refitted onto the new knots, not reset
    after = layer.spline_values(x)
    assert (after - before).abs().max() < 5e-3  # cubic-spline approximation error of sin on 8 cells


def test_forward_equals_sum_of_edge_values():
    layer = random_layer(5, 3, 6, seed=4)
    x = torch.randn(200, 5, dtype=torch.float64) * 1.5
    assert torch.allclose(layer(x), layer.edge_values(x).sum(1), atol=1e-12, rtol=0)


def test_travkan_normalizes_and_clips_inside_forward():
    model = TravKAN(["a", "b"], hidden=3, grid_size=5).double()
    X = torch.tensor([[1.0, 10.0], [3.0, 30.0], [5.0, 50.0]], dtype=torch.float64)
    model.set_normalization(X)
    z = model.normalize(torch.tensor([[3.0, 30.0], [1e9, -1e9]], dtype=torch.float64))
    assert torch.allclose(z[0], torch.zeros(2, dtype=torch.float64))
    assert z[1].tolist() == [5.0, -5.0]
    assert torch.equal(model(X), model.forward_normalized(model.normalize(X)))


@pytest.fixture(scope="module")
def pykan():
    kan = pytest.importorskip("kan", reason="pykan (optional 'peers' extra) is not installed")
    return kan


@pytest.mark.parametrize("dtype,tol", [(torch.float32, 1e-5), (torch.float64, 1e-12)])
def test_layer_equals_pykan_kanlayer(pykan, dtype, tol):
    from kan.KANLayer import KANLayer as PyKANLayer

    ours = random_layer(4, 3, 8, seed=5)
    x = torch.randn(500, 4, dtype=torch.float64) * 1.2
    ours.update_grid_from_samples(x)
    theirs = PyKANLayer(in_dim=4, out_dim=3, num=8, k=3)
    with torch.no_grad():
        theirs.grid.data = ours.grid.clone()
        theirs.coef.data = ours.coef.clone()
        theirs.scale_base.data = ours.scale_base.clone()
        theirs.scale_sp.data = ours.scale_sp.clone()
        theirs.mask.data = ours.mask.clone()
    ours, theirs = ours.to(dtype), theirs.to(dtype)
    xt = torch.cat([x, torch.tensor([[-9.0, 9.0, 0.0, 1e3]], dtype=torch.float64)]).to(dtype)
    y_theirs = theirs(xt)[0]
    y_ours = ours(xt)
    err = ((y_ours - y_theirs).abs() / y_theirs.abs().clamp(min=1.0)).max().item()
    assert err <= tol, err


def test_spline_product_gradients_pass_gradcheck():
    """The custom backward (sparse transposed product for the weights, de Boor derivatives for x)
    against finite differences in float64, on quantile knots, with points outside the grid and NaN-free."""
    layer = random_layer(3, 4, 6, seed=7)
    layer.update_grid_from_samples(torch.randn(500, 3, dtype=torch.float64))
    x = (torch.randn(40, 3, dtype=torch.float64) * 1.5).requires_grad_()
    w = torch.randn(3 * (6 + 9) + 3, 5, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x, w: _SplineProduct.apply(x, w, layer.grid, 3), (x, w))


@pytest.mark.parametrize("G", [5, 48])
def test_layer_gradients_equal_autograd_through_the_dense_basis(G):
    """The same forward and the same gradients (x and every parameter) as autograd through the dense
    [B, in, G+k] basis: the layer is today's layer, only cheaper."""
    layer = random_layer(4, 3, G, seed=8)
    layer.update_grid_from_samples(torch.randn(800, 4, dtype=torch.float64))
    x = torch.cat([torch.randn(300, 4, dtype=torch.float64) * 1.3, torch.tensor([[-9.0, 9.0, 0.0, 1e3]])]).requires_grad_()
    dense = F.silu(x) @ (layer.scale_base * layer.mask) + torch.einsum(
        "bim,iom->bo", b_spline_basis(x, layer.grid, 3), layer.coef * (layer.scale_sp * layer.mask).unsqueeze(2))
    ours = layer(x)
    assert (ours - dense).abs().max() <= 1e-12
    g = torch.randn_like(ours)
    params = [x, layer.coef, layer.scale_base, layer.scale_sp]
    for a, b in zip(torch.autograd.grad((ours * g).sum(), params), torch.autograd.grad((dense * g).sum(), params)):
        assert (a - b).abs().max() <= 1e-11


@pytest.mark.parametrize("G,B", [(8, 20000), (48, 3000), (5, 7)])
def test_blocked_fits_equal_gelsd_on_the_dense_basis(G, B):
    """fit_coefficients / refit_coefficients (blocked QR, gelsd on the stacked R) give gelsd's
    minimum-norm solution on the whole basis, with repeated knots, samples in a few spans (empty
    bases: rank-deficient) and fewer samples than bases."""
    torch.manual_seed(G)
    inner = torch.sort(torch.randn(6, G + 1, dtype=torch.float64), 1).values
    inner[0, 2:5] = inner[0, 2]
    grid = extend_grid(inner, 3)
    x = torch.randn(B, 6, dtype=torch.float64) * 1.3
    x[:, 1] = x[:, 1].clamp(-0.2, 0.2)

    def gelsd(y, g):
        basis = b_spline_basis(x, g, 3).permute(1, 0, 2)
        return torch.linalg.lstsq(basis, y.permute(1, 0, 2), driver="gelsd").solution.permute(0, 2, 1)

    y = torch.randn(B, 6, 4, dtype=torch.float64)
    want = gelsd(y, grid)
    assert ((fit_coefficients(x, y, grid, 3) - want).abs().max() / want.abs().max()) <= 1e-10
    coef = torch.randn(6, 4, G + 3, dtype=torch.float64)
    new_grid = extend_grid(torch.sort(torch.randn(6, G + 1, dtype=torch.float64), 1).values, 3)
    want = gelsd(torch.einsum("bim,iom->bio", b_spline_basis(x, grid, 3), coef), new_grid)
    assert ((refit_coefficients(x, grid, coef, new_grid, 3) - want).abs().max() / want.abs().max()) <= 1e-10
