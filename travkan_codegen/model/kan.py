"""A B-spline KAN layer with pykan 0.2.8's exact semantics, and the TravKAN classifier.

Edge i -> j computes  phi_ij(x) = mask_ij * (scale_base_ij * silu(x) + scale_sp_ij * sum_m coef_ijm B_m(x; grid_i))
and node j sums its incoming edges. Every input i has its own knot vector of G intervals,
extended by k knots on each side; the spline part is exactly 0 outside [t_0, t_last)
(half-open order-0 support, as pykan's ``B_batch``). The forward pass uses the efficient-kan
layout (two matmuls) so the [batch, in, out] tensor is only built when asked for.
"""

from __future__ import annotations

import warnings
from typing import Sequence

import numpy as np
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


def _span_index(x: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """For x [B, in] inside each input's knots, the last knot at or below it: s [B, in] int32 in
    0 .. n_knots-2 (t_s <= x < t_s+1 on distinct knots; the largest such s at repeated ones).

    A branchless binary search over the knots padded with +inf to a power of two (the last knot counts
    as +inf, so s never passes n_knots-2): log2(G) gathers of [B, in], several times cheaper than
    torch.searchsorted on the CPU, and every index stays in range whatever the knots hold."""
    n_in, n_knots = grid.shape
    width = 1 << max(n_knots - 2, 1).bit_length()
    table = torch.full((n_in, width), float("inf"), dtype=x.dtype, device=x.device)
    table[:, : n_knots - 1] = grid[:, : n_knots - 1]
    table = table.reshape(-1)
    start = torch.arange(n_in, dtype=torch.int32, device=x.device) * width
    s = start.expand_as(x).contiguous()
    step = width // 2
    while step:
        s.add_(table.index_select(0, (s + step).reshape(-1)).view_as(x) <= x, alpha=step)
        step //= 2
    return s - start


def _local_bases(x: torch.Tensor, grid: torch.Tensor, k: int,
                 derivative: bool = False) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """The k+1 bases of each input that can be non-zero, by de Boor's triangle after a span search.

    x [B, in], grid [in, n_knots] -> (first [B, in] int32: the index of the first of them on a basis
    list padded by k per side (0 .. n_knots-2; the real bases are k .. n_knots-2), values
    [k+1, B, in], and their derivatives d/dx [k+1, B, in] when asked for, else None). Outside
    [t_0, t_last) and for NaN values and derivatives are exactly 0 (every term there is computed at
    x clamped into the knots, then masked). The derivatives are the last order's terms:
    B'_r = k (temp_{r-1} - temp_r) (de Boor; The NURBS Book, A2.3).
    """
    n_in, n_knots = grid.shape
    lo, hi = grid[:, 0], grid[:, -1]
    inside = ((x >= lo) & (x < hi)).to(x.dtype)  # half-open support; NaN is never inside
    xs = torch.fmin(torch.fmax(x, lo), hi)  # fmax/fmin take the knot for NaN
    first = _span_index(xs, grid)
    tp = extend_grid(grid, k).reshape(-1)  # [in * (n_knots + 2k)]: knots span+1-k .. span+k stay in range
    base = (first + k + torch.arange(n_in, dtype=torch.int32, device=x.device) * (n_knots + 2 * k)).reshape(-1)
    left = [None] + [xs - tp.index_select(0, base + (1 - r)).view_as(x) for r in range(1, k + 1)]
    right = [None] + [tp.index_select(0, base + r).view_as(x) - xs for r in range(1, k + 1)]
    values: list[torch.Tensor | None] = [None]  # order 0: the one non-zero basis is 1
    temps: list[torch.Tensor] = []
    for p in range(1, k + 1):
        saved = None
        nxt, temps = [], []
        for r in range(p):
            den = right[r + 1] + left[p - r]  # > 0 where x is inside: the span is non-empty
            temp = den.reciprocal() if values[r] is None else values[r] / den
            temps.append(temp)
            nxt.append(right[r + 1] * temp if saved is None else torch.addcmul(saved, right[r + 1], temp))
            saved = left[p - r] * temp
        nxt.append(saved)
        values = nxt
    # all knots equal (a hostile checkpoint) gives 0/0 outside the (empty) support: 0 there as well
    vals = torch.nan_to_num_(torch.stack(values).mul_(inside), nan=0.0, posinf=0.0, neginf=0.0)
    dvals = None
    if derivative:
        zero = torch.zeros_like(xs)
        ends = [zero] + temps + [zero]  # temp_{-1} = temp_k = 0
        dvals = torch.stack([ends[r] - ends[r + 1] for r in range(k + 1)]).mul_(k * inside)
        dvals = torch.nan_to_num_(dvals, nan=0.0, posinf=0.0, neginf=0.0)
    return first, vals, dvals


def _index_dtype(n: int) -> torch.dtype:
    return torch.int32 if n < 2**31 else torch.int64


def _key_dtype(n: int) -> torch.dtype:
    """The narrowest integer type holding 0..n-1: sorting int16 keys is several times faster on the CPU."""
    return torch.int16 if n <= 2**15 else torch.int32


def _sparse(crow: torch.Tensor, cols: torch.Tensor, values: torch.Tensor, shape: tuple[int, int]) -> torch.Tensor:
    with warnings.catch_warnings():  # "sparse CSR support is in beta" (once per process)
        warnings.simplefilter("ignore", UserWarning)
        return torch.sparse_csr_tensor(crow, cols, values, shape, device=values.device, check_invariants=False)


class _SplineProduct(torch.autograd.Function):
    """y [B, out] = sum_i sum_m B_m(x_i) W[i*nb + m, :], over the k+1 non-zero bases of each input only.

    W [in*nb + k, out] holds every input's nb = G+3k padded basis weights (k zero rows per side) and
    k zero rows at the end. Basis r of every input is one sparse [B, in*nb] matrix with one non-zero
    per input (CSR, shared columns), so the forward is k+1 sparse x dense products against W shifted
    by r rows; dL/dW is the transposed products, built once from the (input, span) keys sorted;
    dL/dx gathers the k+1 weight rows. Every cost is B x in x (k+1), whatever G.
    """

    @staticmethod
    def forward(ctx, x, weight, grid, k):
        (B, n_in), n_rows = x.shape, weight.shape[0] - k
        first, vals, dvals = _local_bases(x, grid, k, derivative=ctx.needs_input_grad[0])
        keys = first + torch.arange(n_in, dtype=torch.int32, device=x.device) * (n_rows // n_in)  # [B, in]
        itype = _index_dtype(B * n_in + 1)
        crow = torch.arange(0, B * n_in + 1, n_in, device=x.device, dtype=itype)
        cols = keys.reshape(-1).to(itype)
        out = _sparse(crow, cols, vals[0].reshape(-1), (B, n_rows)) @ weight[:n_rows]
        for r in range(1, k + 1):
            out += _sparse(crow, cols, vals[r].reshape(-1), (B, n_rows)) @ weight[r : r + n_rows]
        ctx.save_for_backward(keys, vals, dvals, weight)
        ctx.k = k
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        keys, vals, dvals, weight = ctx.saved_tensors
        k, (B, n_in) = ctx.k, keys.shape
        n_rows = weight.shape[0] - k
        grad = grad.contiguous()
        gx = gw = None
        if ctx.needs_input_grad[1]:
            flat = keys.reshape(-1)
            order = torch.argsort(flat.to(_key_dtype(n_rows)))
            itype = _index_dtype(B * n_in + 1)
            rows = torch.div(order, n_in, rounding_mode="floor").to(itype)  # the batch row of each sorted key
            counts = torch.bincount(flat, minlength=n_rows)
            crow = torch.cat([counts.new_zeros(1), torch.cumsum(counts, 0)]).to(itype)
            gw = torch.zeros_like(weight)
            for r in range(k + 1):  # row key + r of W gets basis r of every (batch row, input) with that key
                part = _sparse(crow, rows, vals[r].reshape(-1).index_select(0, order), (n_rows, B))
                gw[r : r + n_rows] += part @ grad
        if ctx.needs_input_grad[0]:
            out = weight.shape[1]
            flat = keys.reshape(-1)
            slope = torch.zeros(B, n_in, out, dtype=grad.dtype, device=grad.device)
            for r in range(k + 1):
                slope += dvals[r].unsqueeze(-1) * weight.index_select(0, flat + r).view(B, n_in, out)
            gx = (slope * grad.unsqueeze(1)).sum(-1)
        return gx, gw, None, None


def b_spline_basis(x: torch.Tensor, grid: torch.Tensor, k: int) -> torch.Tensor:
    """All G+k order-k B-spline bases of each input: x [B, in], grid [in, G+2k+1] -> [B, in, G+k].

    pykan's semantics: order-0 support is half-open (t_m <= x < t_{m+1}), so every basis is
    exactly 0 outside [t_0, t_last) and for NaN. One deliberate difference: at repeated knots
    pykan's ``nan_to_num`` after each order zeroes whole bases next to the repeated knot (a
    jump); here they take the textbook values (0/0 terms are 0), which is what de Boor's
    algorithm in the generated C computes. On distinct knots the two agree to rounding.
    """
    first, vals, _ = _local_bases(x, grid, k)
    idx = first.T.long().unsqueeze(1) + torch.arange(k + 1, device=x.device).view(1, -1, 1)  # [in, k+1, B]
    dense = torch.zeros(grid.shape[0], grid.shape[1] + k - 1, x.shape[0], dtype=x.dtype, device=x.device)
    return dense.scatter_(1, idx, vals.permute(2, 0, 1))[:, k:-k].permute(2, 0, 1)  # column-major per input


def _sorted_columns(x: torch.Tensor) -> torch.Tensor:
    """Each column of x [B, in] sorted ascending (NaN last), contiguous. On the CPU by NumPy's vectorised
    sort: the same values, some 15 times faster than torch.sort at 20,000 x 29 (the grid update's)."""
    if x.device.type == "cpu":
        return torch.from_numpy(np.ascontiguousarray(np.sort(x.detach().numpy(), axis=0)))
    return torch.sort(x, dim=0).values.contiguous()


BLOCK_ROWS = 256  # rows per block of the blocked QR behind every spline fit


def _row_blocks(x: torch.Tensor, grid: torch.Tensor, k: int, real: bool,
                dtype: torch.dtype = torch.float64) -> tuple[torch.Tensor, torch.Tensor]:
    """The basis at x [B, in] (each input's samples sorted), computed in ``dtype``, as float64 dense blocks
    of BLOCK_ROWS rows: ([in, n_blocks, BLOCK_ROWS, W] on the CPU, offsets [in, n_blocks]): block c of input i is rows
    c*BLOCK_ROWS.. of the basis at padded columns offset .. offset+W-1 (``_local_bases`` numbering).
    Sorted samples make each block's spans consecutive, so W is the widest block's span count + k
    (about k + 2 on quantile knots), whatever G. ``real`` zeroes the k pad bases on each side."""
    B, n_in = x.shape
    first, vals, _ = _local_bases(x.to(dtype), grid.to(dtype), k)
    vals = vals.double()
    cols = first.long().unsqueeze(0) + torch.arange(k + 1, device=x.device).view(-1, 1, 1)  # [k+1, B, in]
    if real:
        vals = vals * ((cols >= k) & (cols < grid.shape[1] - 1)).double()
    n_blocks = -(-B // BLOCK_ROWS)
    pad = n_blocks * BLOCK_ROWS - B  # zero rows at the last sample's span
    first = torch.cat([first, first[-1:].expand(pad, -1)]).T.reshape(n_in, n_blocks, BLOCK_ROWS).long()
    vals = F.pad(vals, (0, 0, 0, pad)).permute(2, 1, 0).reshape(n_in, n_blocks, BLOCK_ROWS, k + 1)
    lo = first[:, :, 0]
    width = int((first[:, :, -1] - lo).max()) + k + 1
    at = (first - lo.unsqueeze(-1)).unsqueeze(-1) + torch.arange(k + 1, device=x.device)
    dense = torch.zeros(n_in, n_blocks, BLOCK_ROWS, width, dtype=torch.float64, device=x.device)
    return dense.scatter_(3, at, vals).cpu(), lo.cpu()


def _blocked_least_squares(x: torch.Tensor, grid: torch.Tensor, k: int, project) -> torch.Tensor:
    """The minimum-norm least-squares solution per input of A c = target, A [B, G+k] the basis at the
    samples x [B, in] (sorted per input), in float64 on the CPU: coef [in, G+k, out].

    Blocked QR (TSQR): A's row blocks A_c = Q_c R_c, then R = the R_c stacked at their columns, and
    since diag(Q_c) has orthonormal columns, A+ = R+ diag(Q_c)^T: an SVD-based solve (gelsd) of the
    small stacked R with A's own cut-off (eps x max(B, G+k)) gives gelsd's solution and rank rule on A.
    ``project(q)`` gives every block's Q_c^T target [in, n_blocks, W, out]. SVD-based because
    repeated quantile knots make the basis rank-deficient, which float32/gels do not handle (pykan #233,
    #300); the blocks keep every cost at B x in x (k+2)^2, whatever G."""
    blocks, lo = _row_blocks(x, grid, k, real=True)
    n_in, n_blocks, _, width = blocks.shape
    q, r = torch.linalg.qr(blocks)  # [in, n_blocks, rows, m], [in, n_blocks, m, W], m = min(rows, W)
    n_pad = grid.shape[1] + k - 1  # padded basis count; the stacked R gets W spare columns at the end
    at = (lo.view(n_in, n_blocks, 1, 1) + torch.arange(width, device=lo.device)).expand(-1, -1, r.shape[2], -1)
    stacked = torch.zeros(n_in, n_blocks, r.shape[2], n_pad + width, dtype=torch.float64, device=r.device)
    stacked = stacked.scatter_(3, at, r)
    stacked = stacked.reshape(n_in, -1, n_pad + width)[:, :, k : n_pad - k]
    rhs = project(q).reshape(n_in, stacked.shape[1], -1)
    rcond = torch.finfo(torch.float64).eps * max(x.shape[0], n_pad - 2 * k)
    return torch.linalg.lstsq(stacked, rhs, rcond=rcond, driver="gelsd").solution


def fit_coefficients(x: torch.Tensor, y: torch.Tensor, grid: torch.Tensor, k: int) -> torch.Tensor:
    """Least-squares spline coefficients so that sum_m c_ijm B_m(x_i) ~ y_ij, in float64
    (``_blocked_least_squares``): x [B, in], y [B, in, out] -> coef [in, out, G+k]."""
    order = torch.argsort(x, dim=0)  # each input's samples sorted (rows are independent per input)
    xs = torch.gather(x, 0, order)
    ys = torch.gather(y, 0, order.unsqueeze(-1).expand_as(y)).double().cpu()
    n_in, out = x.shape[1], y.shape[2]
    target = F.pad(ys.permute(1, 0, 2), (0, 0, 0, -(-x.shape[0] // BLOCK_ROWS) * BLOCK_ROWS - x.shape[0]))
    target = target.reshape(n_in, -1, BLOCK_ROWS, out)  # [in, n_blocks, rows, out]
    sol = _blocked_least_squares(xs, grid, k, lambda q: q.mT @ target)
    return sol.permute(0, 2, 1).to(device=y.device, dtype=y.dtype)


def refit_coefficients(x: torch.Tensor, grid: torch.Tensor, coef: torch.Tensor, new_grid: torch.Tensor,
                       k: int) -> torch.Tensor:
    """The spline (grid, coef [in, out, G_old+k]) on new_grid, by least squares at the samples x [B, in].

    The target A_old coef is never built ([B, in, out]): per block, Q_c^T (A_old,c coef) =
    (Q_c^T A_old,c) coef rows, with the old basis in the same sorted row blocks, evaluated in the
    layer's precision as the spline it replaces; the fit itself is float64."""
    if not bool((x[1:] >= x[:-1]).all()):  # each input's samples sorted (the rows are independent per input)
        x = _sorted_columns(x)
    old, old_lo = _row_blocks(x, grid, k, real=False, dtype=coef.dtype)  # [in, n_blocks, rows, W_old]
    table = F.pad(coef.double().cpu(), (k, k + old.shape[3])).permute(0, 2, 1)  # [in, padded + W_old, out]
    rows = (old_lo.unsqueeze(-1) + torch.arange(old.shape[3], device=old_lo.device)).reshape(coef.shape[0], -1, 1)
    weights = torch.gather(table, 1, rows.expand(-1, -1, coef.shape[1])).view(*old.shape[:2], old.shape[3], -1)
    sol = _blocked_least_squares(x, new_grid, k, lambda q: (q.mT @ old) @ weights)
    return sol.permute(0, 2, 1).to(device=coef.device, dtype=coef.dtype)


FLAT_RANGE = 1e-6  # sample range below which an input counts as constant for knot placement


def normalization_stats(X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-feature mean and population std of a training table; a constant column gets std 1.
    Computed in float64: the squares of a float32 column near 1e30 overflow float32."""
    var, mean = torch.var_mean(X.double(), dim=0, unbiased=False)
    std = var.sqrt()
    std = torch.where(std > 1e-12, std, torch.ones_like(std))
    return mean.to(X.dtype), std.to(X.dtype)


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
        weights = F.pad(self.coef * (self.scale_sp * self.mask).unsqueeze(2), (self.k, self.k))
        spline_w = F.pad(weights.permute(0, 2, 1).reshape(-1, self.out_dim), (0, 0, 0, self.k))  # [in*(G+3k)+k, out]
        return F.silu(x) @ (self.scale_base * self.mask) + _SplineProduct.apply(x, spline_w, self.grid, self.k)

    def edge_values(self, x: torch.Tensor) -> torch.Tensor:
        """Every edge's phi_ij(x_i): [B, in] -> [B, in, out] (for symbolic fitting and plots)."""
        return self.mask * (self.scale_base * F.silu(x).unsqueeze(2) + self.scale_sp * self.spline_values(x))

    def spline_values(self, x: torch.Tensor) -> torch.Tensor:
        """The spline part S_ij(x_i) alone, before scale_sp and mask: [B, in, out]."""
        return torch.einsum("bim,iom->bio", b_spline_basis(x, self.grid, self.k), self.coef)

    @torch.no_grad()
    def update_grid_from_samples(self, x: torch.Tensor) -> None:
        """Move the knots to the samples' quantiles (mixed with a uniform grid by grid_eps) and
        refit the coefficients so the old spline part is kept at the samples (pykan 'sample' mode)."""
        x_sorted = _sorted_columns(x)  # each input on its own (pykan)
        n = x_sorted.shape[0]
        ids = [int(n / self.grid_size * i) for i in range(self.grid_size)] + [n - 1]
        adaptive = x_sorted[ids, :].permute(1, 0)
        # an input whose samples (nearly) coincide -- a constant feature, a single row -- keeps a unit
        # grid around its value: knots all equal would give no span at all (and carry no information)
        flat = (adaptive[:, -1:] - adaptive[:, :1]) <= FLAT_RANGE
        unit = torch.linspace(-1.0, 1.0, self.grid_size + 1, dtype=x.dtype, device=x.device)
        adaptive = torch.where(flat, 0.5 * (adaptive[:, :1] + adaptive[:, -1:]) + unit, adaptive)
        h = (adaptive[:, -1:] - adaptive[:, :1]) / self.grid_size
        uniform = adaptive[:, :1] + h * torch.arange(self.grid_size + 1, dtype=x.dtype, device=x.device)
        grid = extend_grid(self.grid_eps * uniform + (1 - self.grid_eps) * adaptive, self.k)
        self.coef.data.copy_(refit_coefficients(x_sorted, self.grid, self.coef, grid, self.k))
        self.grid.copy_(grid)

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
        child.coef.data.copy_(refit_coefficients(pts, self.grid, self.coef, child.grid, k))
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
