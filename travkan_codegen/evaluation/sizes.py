"""How big each model is: learned numbers.

Parameter counts count learned numbers only (torch parameters, not buffers such as the
normaliser; XGBoost tree nodes; P-SVM support vectors, duals, normaliser and PCA).
"""

from __future__ import annotations

from torch import nn

from ..model.registry import Model


def n_parameters(model: Model) -> int:
    if isinstance(model, nn.Module):
        return int(sum(p.numel() for p in model.parameters()))
    return model.n_parameters()
