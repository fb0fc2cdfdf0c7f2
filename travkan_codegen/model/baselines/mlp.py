"""The paper's MLP and MLP++ baselines, widths [d, 32, 64, 128, 256, 64, 2].

Reading of the paper: "MLP" is *stacked linear layers* and nothing else. Taken literally a
stack of affine maps is one affine map, so MLP is a (heavily over-parameterised) linear
classifier, logistic regression in disguise; we build it literally, with no activation, and say
so in the results. MLP++ is the same widths with BatchNorm and LeakyReLU after every layer but
the last (Linear -> BatchNorm1d -> LeakyReLU(0.01)), which makes it a real non-linear MLP.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from ..meta import check_parameters, meta_ints
from .common import Standardize

HIDDEN = (32, 64, 128, 256, 64)


class MLP(nn.Module):
    """Standardize -> Linear stack; ``plus`` adds BatchNorm + LeakyReLU between layers."""

    def __init__(self, feature_names: Sequence[str], hidden: Sequence[int] = HIDDEN, plus: bool = False,
                 norm_clip: float = 5.0, seed: int = 0) -> None:
        super().__init__()
        self.feature_names = list(feature_names)
        self.hidden = [int(h) for h in hidden]
        self.plus = bool(plus)
        widths = [len(self.feature_names), *self.hidden, 2]
        torch.manual_seed(seed)
        layers: list[nn.Module] = []
        for i, (a, b) in enumerate(zip(widths, widths[1:])):
            layers.append(nn.Linear(a, b))
            if self.plus and i < len(widths) - 2:
                layers += [nn.BatchNorm1d(b), nn.LeakyReLU(0.01)]
        self.norm = Standardize(len(self.feature_names), norm_clip)
        self.net = nn.Sequential(*layers)

    @property
    def model_type(self) -> str:
        return "mlp++" if self.plus else "mlp"

    def meta(self) -> dict:
        return {"model_type": self.model_type, "feature_names": self.feature_names, "hidden": self.hidden}

    @classmethod
    def from_meta(cls, meta: dict) -> "MLP":
        hidden = meta_ints(meta, "hidden")
        widths = [len(meta["feature_names"]), *hidden, 2]
        check_parameters(sum((a + 1) * b for a, b in zip(widths, widths[1:])))
        return cls(meta["feature_names"], hidden, plus=meta["model_type"] == "mlp++")

    def set_normalization(self, X: torch.Tensor) -> None:
        self.norm.fit(X)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(self.norm(x))
