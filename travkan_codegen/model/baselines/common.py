"""What the torch baselines share with TravKAN: the same stored input normalisation.

Every neural model sees exactly the z-scores TravKAN sees (training mean and population std,
clipped to +-clip), so the comparison is about the classifier, not the preprocessing.
"""

from __future__ import annotations

import torch
from torch import nn

from ..kan import normalization_stats


class Standardize(nn.Module):
    """z = clamp((x - mean) / std, -clip, clip); buffers travel in the checkpoint."""

    def __init__(self, d: int, clip: float = 5.0) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(d))
        self.register_buffer("std", torch.ones(d))
        self.register_buffer("clip", torch.tensor(float(clip)))

    @torch.no_grad()
    def fit(self, X: torch.Tensor) -> None:
        """Training mean and population std; a constant column gets std 1 (as TravKAN)."""
        mean, std = normalization_stats(X.to(self.mean.dtype))
        self.mean.copy_(mean)
        self.std.copy_(std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.clamp((x - self.mean) / self.std, -self.clip, self.clip)

