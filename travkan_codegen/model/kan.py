"""A B-spline KAN layer with pykan 0.2.8's exact semantics, and the TravKAN classifier.

Edge i -> j computes  phi_ij(x) = mask_ij * (scale_base_ij * silu(x) + scale_sp_ij * sum_m coef_ijm B_m(x; grid_i))
and node j sums its incoming edges. Every input i has its own knot vector of G intervals,
extended by k knots on each side; the spline part is exactly 0 outside [t_0, t_last)
(half-open order-0 support, as pykan's ``B_batch``). The forward pass uses the efficient-kan
layout (two matmuls) so the [batch, in, out] tensor is only built when asked for.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn
from torch.nn import functional as F

from .meta import check_parameters, meta_float, meta_int, meta_ints


def extend_grid(grid: torch.Tensor, k: int) -> torch.Tensor:
    """Add k knots on each side of ``grid`` [in, G+1] with the mean interior spacing (pykan)."""
    h = (grid[:, -1:] - grid[:, :1]) / (grid.shape[1] - 1)
    steps = torch.arange(1, k + 1, dtype=grid.dtype, device=grid.device)
    left = grid[:, :1] - h * steps.flip(0)
    right = grid[:, -1:] + h * steps
    return torch.cat([left, grid, right], dim=1)


def _padded_basis(x: torch.Tensor, grid: torch.Tensor, k: int) -> torch.Tensor:
    """The bases on a knot vector padded by k knots per side: [B, in, G+3k] (the G+k real bases
    sit at k..G+2k-1). Only the k+1 nonzero values per input are computed, by de Boor's triangle
    after a span search, then scattered; the padding keeps every index in range at the ends."""
    n_in, n_knots = grid.shape
    tp = extend_grid(grid, k)  # [in, n_knots + 2k]
    xt = x.T.contiguous()  # [in, B]
    valid = (xt >= grid[:, :1]) & (xt < grid[:, -1:])  # half-open support; NaN is never valid
    xs = torch.where(valid, xt, grid[:, :1].expand_as(xt))
    span = torch.searchsorted(grid.contiguous(), xs.detach().contiguous(), right=True) - 1 + k  # t_span <= x < t_span+1
    span = span.clamp(k, n_knots - 2 + k)  # all knots equal (a hostile checkpoint): no span holds x; stay in range
    left = [None] + [xs - torch.gather(tp, 1, span + 1 - r) for r in range(1, k + 1)]
    right = [None] + [torch.gather(tp, 1, span + r) - xs for r in range(1, k + 1)]
    values = [torch.ones_like(xs)]
    for p in range(1, k + 1):
        saved = torch.zeros_like(xs)
        nxt = []
        for r in range(p):
            temp = values[r] / (right[r + 1] + left[p - r])  # > 0: the span itself is non-empty
            nxt.append(saved + right[r + 1] * temp)
            saved = left[p - r] * temp
        nxt.append(saved)
        values = nxt
    vals = torch.where(valid.unsqueeze(-1), torch.stack(values, dim=-1), torch.zeros((), dtype=x.dtype))
    idx = (span - k).unsqueeze(-1) + torch.arange(k + 1, device=x.device)
    dense = torch.zeros(x.shape[0], n_in, n_knots + k - 1, dtype=x.dtype, device=x.device)
    return dense.scatter(2, idx.permute(1, 0, 2), vals.permute(1, 0, 2))


def b_spline_basis(x: torch.Tensor, grid: torch.Tensor, k: int) -> torch.Tensor:
    """All G+k order-k B-spline bases of each input: x [B, in], grid [in, G+2k+1] -> [B, in, G+k].

    pykan's semantics: order-0 support is half-open (t_m <= x < t_{m+1}), so every basis is
    exactly 0 outside [t_0, t_last) and for NaN. One deliberate difference: at repeated knots
    pykan's ``nan_to_num`` after each order zeroes whole bases next to the repeated knot (a
    jump); here they take the textbook values (0/0 terms are 0), which is what de Boor's
    algorithm in the generated C computes. On distinct knots the two agree to rounding.
    """
    return _padded_basis(x, grid, k)[:, :, k:-k]


def fit_coefficients(x: torch.Tensor, y: torch.Tensor, grid: torch.Tensor, k: int) -> torch.Tensor:
    """Least-squares spline coefficients so that sum_m c_ijm B_m(x_i) ~ y_ij.

    x [B, in], y [B, in, out] -> coef [in, out, G+k]. Solved per input with one SVD-based
    factorisation for all outputs (gelsd, minimum norm), in float64: repeated quantile knots make
    the basis rank-deficient, which gelsd handles and float32/gels do not (pykan #233, #300). The
    basis is built on the inputs' device; the solve runs on the CPU (CUDA has only gels).
    """
    basis = b_spline_basis(x.double(), grid.double(), k).permute(1, 0, 2)  # [in, B, nb]
    target = y.double().permute(1, 0, 2)  # [in, B, out]
    sol = torch.linalg.lstsq(basis.cpu(), target.cpu(), driver="gelsd").solution  # [in, nb, out]
    return sol.permute(0, 2, 1).to(device=y.device, dtype=y.dtype)


FLAT_RANGE = 1e-6  # sample range below which an input counts as constant for knot placement


def normalization_stats(X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-feature mean and population std of a training table; a constant column gets std 1.
    Computed in float64: the squares of a float32 column near 1e30 overflow float32."""
    X64 = X.double()
    std = X64.std(dim=0, unbiased=False)
    std = torch.where(std > 1e-12, std, torch.ones_like(std))
    return X64.mean(dim=0).to(X.dtype), std.to(X.dtype)


class KANLayer(nn.Module):
    """One KAN layer; tensor names, shapes and initialisation follow pykan's ``KANLayer``."""

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        grid_size: int = 8,
        k: int = 3,
        grid_range: tuple[float, float] = (-1.0, 1.0),
        grid_eps: float = 0.02,
        noise_scale: float = 0.3,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.in_dim, self.out_dim, self.grid_size, self.k = in_dim, out_dim, grid_size, k
        self.grid_eps = grid_eps
        base = torch.linspace(grid_range[0], grid_range[1], grid_size + 1).expand(in_dim, -1)
        self.register_buffer("grid", extend_grid(base.contiguous(), k))
        self.register_buffer("mask", torch.ones(in_dim, out_dim))
        noise = (torch.rand(grid_size + 1, in_dim, out_dim, generator=generator) - 0.5) * noise_scale / grid_size
        knots = self.grid[:, k:-k].permute(1, 0)
        self.coef = nn.Parameter(fit_coefficients(knots, noise, self.grid, k))
        scale = 1.0 / in_dim**0.5
        self.scale_base = nn.Parameter(scale * (torch.rand(in_dim, out_dim, generator=generator) * 2 - 1))
        self.scale_sp = nn.Parameter(torch.full((in_dim, out_dim), scale))

    @property
    def n_basis(self) -> int:
        return self.grid_size + self.k

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x [B, in] -> [B, out], without materialising per-edge values."""
        basis = _padded_basis(x, self.grid, self.k).reshape(x.shape[0], -1)
        weights = F.pad(self.coef * (self.scale_sp * self.mask).unsqueeze(2), (self.k, self.k))
        spline_w = weights.permute(0, 2, 1).reshape(-1, self.out_dim)
        return F.silu(x) @ (self.scale_base * self.mask) + basis @ spline_w

    def edge_values(self, x: torch.Tensor) -> torch.Tensor:
        """Every edge's phi_ij(x_i): [B, in] -> [B, in, out] (for symbolic fitting and plots)."""
        spline = torch.einsum("bim,iom->bio", b_spline_basis(x, self.grid, self.k), self.coef)
        return self.mask * (self.scale_base * F.silu(x).unsqueeze(2) + self.scale_sp * spline)

    def spline_values(self, x: torch.Tensor) -> torch.Tensor:
        """The spline part S_ij(x_i) alone, before scale_sp and mask: [B, in, out]."""
        return torch.einsum("bim,iom->bio", b_spline_basis(x, self.grid, self.k), self.coef)

    @torch.no_grad()
    def update_grid_from_samples(self, x: torch.Tensor) -> None:
        """Move the knots to the samples' quantiles (mixed with a uniform grid by grid_eps) and
        refit the coefficients so the old spline part is kept at the samples (pykan 'sample' mode)."""
        x_sorted = torch.sort(x, dim=0).values
        y_old = self.spline_values(x_sorted)
        n = x_sorted.shape[0]
        ids = [int(n / self.grid_size * i) for i in range(self.grid_size)] + [n - 1]
        adaptive = x_sorted[ids, :].permute(1, 0)
        # an input whose samples (nearly) coincide -- a constant feature, a single row -- keeps a unit
        # grid around its value: knots all equal would give no span at all (and carry no information)
        flat = (adaptive[:, -1:] - adaptive[:, :1]) <= FLAT_RANGE
        unit = torch.linspace(-1.0, 1.0, self.grid_size + 1, dtype=x.dtype)
        adaptive = torch.where(flat, 0.5 * (adaptive[:, :1] + adaptive[:, -1:]) + unit, adaptive)
        h = (adaptive[:, -1:] - adaptive[:, :1]) / self.grid_size
        uniform = adaptive[:, :1] + h * torch.arange(self.grid_size + 1, dtype=x.dtype, device=x.device)
        grid = self.grid_eps * uniform + (1 - self.grid_eps) * adaptive
        self.grid.copy_(extend_grid(grid, self.k))
        self.coef.data.copy_(fit_coefficients(x_sorted, y_old, self.grid, self.k))

    @torch.no_grad()
    def refined(self, new_grid_size: int, x: torch.Tensor | None = None, n_dense: int = 2048) -> "KANLayer":
        """A copy on G' intervals: interior knots by piecewise-linear interpolation of the old
        knots (so 8 -> 24 keeps every old knot), coefficients by least squares on dense points of
        the old interior range plus the given samples that fall inside it."""
        k = self.k
        device = self.coef.device
        old_inner = self.grid[:, k:-k].double()  # [in, G+1]
        pos = torch.linspace(0, 1, new_grid_size + 1, dtype=torch.float64, device=device) * self.grid_size
        lo = pos.floor().clamp(max=self.grid_size - 1).long()
        w = (pos - lo.double()).unsqueeze(0)
        new_inner = old_inner[:, lo] * (1 - w) + old_inner[:, lo + 1] * w
        child = KANLayer(self.in_dim, self.out_dim, new_grid_size, k, grid_eps=self.grid_eps)
        child = child.to(device=device, dtype=self.coef.dtype)
        child.grid.copy_(extend_grid(new_inner, k).to(self.grid.dtype))
        t = torch.linspace(0, 1, n_dense, dtype=torch.float64, device=device).unsqueeze(1)
        pts = old_inner[:, :1].T + t * (old_inner[:, -1:] - old_inner[:, :1]).T  # [n_dense, in]
        if x is not None:
            pts = torch.cat([pts, torch.minimum(torch.maximum(x.double(), old_inner[:, 0]), old_inner[:, -1])])
        pts = pts.to(self.coef.dtype)
        child.coef.data.copy_(fit_coefficients(pts, self.spline_values(pts), child.grid, k))
        child.scale_base.data.copy_(self.scale_base)
        child.scale_sp.data.copy_(self.scale_sp)
        child.mask.copy_(self.mask)
        return child


class TravKAN(nn.Module):
    """[d, hidden, 2] KAN with the input normalisation stored in the model and applied in forward.

    z = clamp((x - norm_mean) / norm_std, -norm_clip, norm_clip); logit 1 = traversable.
    """

    def __init__(
        self,
        feature_names: Sequence[str],
        hidden: int = 24,
        grid_size: int = 8,
        k: int = 3,
        norm_clip: float = 5.0,
        grid_eps: float = 0.02,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.feature_names = list(feature_names)
        d = len(self.feature_names)
        self.widths = [d, hidden, 2]
        self.k, self.grid_size, self.grid_eps = k, grid_size, grid_eps
        gen = torch.Generator().manual_seed(seed)
        self.layers = nn.ModuleList(
            KANLayer(a, b, grid_size, k, grid_eps=grid_eps, generator=gen) for a, b in zip(self.widths, self.widths[1:])
        )
        self.register_buffer("norm_mean", torch.zeros(d))
        self.register_buffer("norm_std", torch.ones(d))
        self.register_buffer("norm_clip", torch.tensor(float(norm_clip)))

    def meta(self) -> dict:
        """JSON-serialisable description from which ``from_meta`` rebuilds the architecture."""
        return {
            "model_type": "travkan",
            "feature_names": self.feature_names,
            "widths": self.widths,
            "grid_size": self.grid_size,
            "k": self.k,
            "grid_eps": self.grid_eps,
        }

    @staticmethod
    def n_weights(d: int, hidden: int, grid_size: int, k: int) -> int:
        """An upper bound of the numbers a [d, hidden, 2] TravKAN stores (coefficients, scales, knots)."""
        return (d + 2) * hidden * (grid_size + k + 3) + (d + hidden) * (grid_size + 2 * k + 1)

    @classmethod
    def from_meta(cls, meta: dict) -> "TravKAN":
        widths = meta_ints(meta, "widths", max_len=3)
        grid_size, k = meta_int(meta, "grid_size"), meta_int(meta, "k", 1, 5)
        if len(widths) != 3 or widths[0] != len(meta["feature_names"]) or widths[2] != 2:
            raise ValueError(f"metadata widths {widths} must be [n features, hidden, 2]")
        check_parameters(cls.n_weights(widths[0], widths[1], grid_size, k))
        return cls(meta["feature_names"], widths[1], grid_size, k, grid_eps=meta_float(meta, "grid_eps", 0.0, 1.0))

    @torch.no_grad()
    def set_normalization(self, X: torch.Tensor) -> None:
        """Stored so ``forward`` normalises exactly as in training (see ``normalization_stats``)."""
        mean, std = normalization_stats(X.to(self.norm_mean.dtype))
        self.norm_mean.copy_(mean)
        self.norm_std.copy_(std)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        z = (x - self.norm_mean) / self.norm_std
        return torch.clamp(z, -self.norm_clip, self.norm_clip)

    def forward_normalized(self, z: torch.Tensor) -> torch.Tensor:
        for layer in self.layers:
            z = layer(z)
        return z

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_normalized(self.normalize(x))

    def layer_inputs(self, x: torch.Tensor) -> list[torch.Tensor]:
        """The input of every layer for raw features x (layer 0 gets the normalised z)."""
        acts = [self.normalize(x)]
        for layer in self.layers[:-1]:
            acts.append(layer(acts[-1]))
        return acts

    @torch.no_grad()
    def update_grids(self, x: torch.Tensor) -> None:
        """Adapt every layer's knots to the activations that x produces (pykan ``update_grid``)."""
        z = self.normalize(x)
        for layer in self.layers:
            layer.update_grid_from_samples(z)
            z = layer(z)

    @torch.no_grad()
    def refine(self, new_grid_size: int, x: torch.Tensor | None = None) -> None:
        """Replace every layer by its G' refinement in place (new Parameters: rebuild the optimizer)."""
        acts = self.layer_inputs(x) if x is not None else [None] * len(self.layers)
        self.layers = nn.ModuleList(layer.refined(new_grid_size, a) for layer, a in zip(self.layers, acts))
        self.grid_size = new_grid_size
