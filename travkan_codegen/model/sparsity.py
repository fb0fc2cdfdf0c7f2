"""Training-time sparsity: pykan's L1 + entropy regulariser on edge activation scales.

pykan (``MultKAN.forward`` / ``MultKAN.reg`` with reg_metric 'edge_forward_spline_n') scores every
edge by a_ij = std_batch(phi_ij(x_i)) / (std_batch(x_i) + 0.1) and adds, per layer,
l1 * sum(a) + entropy * (row entropy + column entropy) of a, where a row is one output node's
incoming edges and a column one input node's outgoing edges, each normalised by (its sum + 1).
The training loss is then CE + weight * that sum (``fit(lamb=weight, lamb_l1=l1,
lamb_entropy=entropy)``). Weight 0 is never evaluated, so the paper's protocol is unchanged.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from .kan import KANLayer, TravKAN, b_spline_basis

INPUT_RANGE_FLOOR = 0.1  # pykan: std(x) + 0.1
ENTROPY_EPS = 1e-4  # pykan: log2(p + 1e-4)
VAR_EPS = 1e-30  # keeps d std / d phi finite for a constant edge (pykan's torch.std gives NaN there)


def edge_spread(layer: KANLayer, x: torch.Tensor) -> torch.Tensor:
    """std over the batch of every edge phi_ij(x_i) [in, out], without building [B, in, out].

    phi_ij = w_ij . f_i(x_i) with f_i = (silu, B_0 .. B_{G+k-1}) and w_ij = mask * (scale_base,
    scale_sp * coef), so Var(phi_ij) = w_ij^T Cov(f_i) w_ij; one [P, P] covariance per input.
    Float64 keeps a flat edge's variance at ~0 (its weights cancel against the partition of unity).
    """
    feats = torch.cat([F.silu(x).unsqueeze(2), b_spline_basis(x, layer.grid, layer.k)], dim=2).double()
    feats = feats - feats.mean(dim=0)
    cov = torch.einsum("bip,biq->ipq", feats, feats) / (x.shape[0] - 1)  # unbiased, as torch.std in pykan
    w = (torch.cat([layer.scale_base.unsqueeze(2), layer.scale_sp.unsqueeze(2) * layer.coef], dim=2)
         * layer.mask.unsqueeze(2)).double()  # [in, out, P]
    var = torch.einsum("iop,ipq,ioq->io", w, cov, w)
    return torch.sqrt(var.clamp(min=0) + VAR_EPS).to(x.dtype)


def forward_with_scales(model: TravKAN, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """Logits (exactly ``model(x)``) and every layer's activation scales a [in, out] on the batch x."""
    z = model.normalize(x)
    scales = []
    for layer in model.layers:
        scales.append(edge_spread(layer, z) / (z.std(dim=0).unsqueeze(1) + INPUT_RANGE_FLOOR))
        z = layer(z)
    return z, scales


def penalty(scales: list[torch.Tensor], l1: float, entropy: float) -> torch.Tensor:
    """pykan's regulariser: sum over layers of l1 * sum(a) + entropy * (H_row + H_col).

    a is [in, out] here (pykan stores [out, in]): pykan's rows (one output node, normalised
    over its inputs) are our columns, and the other way round.
    """
    total = torch.zeros(())
    for a in scales:
        per_out = a / (a.sum(dim=0, keepdim=True) + 1)  # pykan's p_row
        per_in = a / (a.sum(dim=1, keepdim=True) + 1)  # pykan's p_col
        h_row = -torch.mean(torch.sum(per_out * torch.log2(per_out + ENTROPY_EPS), dim=0))
        h_col = -torch.mean(torch.sum(per_in * torch.log2(per_in + ENTROPY_EPS), dim=1))
        total = total + l1 * a.sum() + entropy * (h_row + h_col)
    return total


def regularized_logits(model: nn.Module, x: torch.Tensor, weight: float, l1: float,
                       entropy: float) -> tuple[torch.Tensor, torch.Tensor | None]:
    """(logits, weight * penalty), or (model(x), None) when weight is 0 or the model is no KAN."""
    if weight == 0 or not isinstance(model, TravKAN):
        return model(x), None
    logits, scales = forward_with_scales(model, x)
    return logits, weight * penalty(scales, l1, entropy)
