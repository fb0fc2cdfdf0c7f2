"""The paper's TransformerEncoder baseline: 6 layers, 4 heads, feed-forward 1024, no positional encoding.

How features become tokens: each of the d standardised features is one token,
token_i = z_i * w_i + b_i with a learned w_i, b_i in R^d_model per feature (a per-feature
"input Linear", as in FT-Transformer's numerical embedding). The per-feature bias b_i is what
tells the encoder which feature a token is; no positional encoding is added. After the encoder
the d tokens are mean-pooled and a Linear maps d_model -> 2 logits.

With d_model = 128 this has ~1.99 M parameters (6 x 329 856 in the encoder), matching the
paper's "2M"; a d_model of 1024 would give ~50 M. (The alternative reading, the whole feature
vector as a single token, has the same count but makes attention a no-op over one token.)
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from ..meta import check_parameters, meta_float, meta_int
from .common import Standardize


class FeatureTokenTransformer(nn.Module):
    def __init__(self, feature_names: Sequence[str], d_model: int = 128, n_layers: int = 6, n_heads: int = 4,
                 ff: int = 1024, dropout: float = 0.1, norm_clip: float = 5.0, seed: int = 0) -> None:
        super().__init__()
        self.feature_names = list(feature_names)
        d = len(self.feature_names)
        self.d_model, self.n_layers, self.n_heads, self.ff, self.dropout = d_model, n_layers, n_heads, ff, dropout
        torch.manual_seed(seed)
        self.norm = Standardize(d, norm_clip)
        self.token_weight = nn.Parameter(torch.randn(d, d_model) / d_model**0.5)
        self.token_bias = nn.Parameter(torch.randn(d, d_model) / d_model**0.5)
        layer = nn.TransformerEncoderLayer(d_model, n_heads, ff, dropout, batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
        self.head = nn.Linear(d_model, 2)

    def meta(self) -> dict:
        return {"model_type": "transformer", "feature_names": self.feature_names, "d_model": self.d_model,
                "n_layers": self.n_layers, "n_heads": self.n_heads, "ff": self.ff, "dropout": self.dropout}

    @classmethod
    def from_meta(cls, meta: dict) -> "FeatureTokenTransformer":
        d_model, n_layers, n_heads = meta_int(meta, "d_model"), meta_int(meta, "n_layers", 1, 64), meta_int(meta, "n_heads")
        ff = meta_int(meta, "ff")
        if d_model % n_heads:
            raise ValueError(f"metadata d_model {d_model} is not a multiple of n_heads {n_heads}")
        check_parameters(n_layers * (4 * d_model * d_model + 2 * d_model * ff) + 2 * len(meta["feature_names"]) * d_model)
        return cls(meta["feature_names"], d_model, n_layers, n_heads, ff, meta_float(meta, "dropout", 0.0, 1.0))

    def set_normalization(self, X: torch.Tensor) -> None:
        self.norm.fit(X)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        tokens = self.norm(x).unsqueeze(-1) * self.token_weight + self.token_bias  # [B, d, d_model]
        return self.head(self.encoder(tokens).mean(dim=1))
