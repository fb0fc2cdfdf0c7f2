"""Every model's score on a feature table: one float64 per row, > 0 predicts traversable.

Torch models score as logit(traversable) - logit(not); P-SVM and XGBoost return their decision
value and margin, so every metric and table treats all families alike.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..data.shards import AnyTable, chunks
from ..data.table import FeatureTable
from .baselines.psvm import PSVM
from .registry import Model


@torch.no_grad()
def torch_scores(model: nn.Module, X: np.ndarray, batch_size: int = 65536, device: torch.device | None = None) -> np.ndarray:
    """logit(traversable) - logit(not): > 0 predicts traversable; float64 [n]. On ``device`` (default
    the model's); the model is left where it was."""
    model.eval()
    home = next(model.parameters()).device
    device = device or home
    out = []
    x = torch.from_numpy(np.ascontiguousarray(X, dtype=np.float32))
    try:
        model.to(device)
        for start in range(0, x.shape[0], batch_size):
            logits = model(x[start : start + batch_size].to(device))
            out.append((logits[:, 1] - logits[:, 0]).double().cpu().numpy())
    finally:
        model.to(home)
    return np.concatenate(out) if out else np.zeros(0)


def model_scores(model: Model, table: FeatureTable, device: torch.device | None = None) -> np.ndarray:
    """Score per row, float64; > 0 predicts traversable (torch families on ``device``, default the CPU)."""
    if isinstance(model, nn.Module):
        return torch_scores(model, table.X, device=device)
    if isinstance(model, PSVM):
        return model.scores(table)  # the pyramid pools cells per frame: it needs the whole table
    return model.scores(table.X)


def table_scores(model: Model, table: AnyTable, device: torch.device | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(score per row, label per row) of a table or, shard by shard, a table folder (a shard holds
    whole scans, so P-SVM's per-frame pyramid sees every frame whole)."""
    scores, labels = [], []
    for part in chunks(table):
        scores.append(model_scores(model, part, device))
        labels.append(part.y)
    return np.concatenate(scores), np.concatenate(labels)
