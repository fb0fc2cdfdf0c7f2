"""A small TravKAN trained on a synthetic table with a nonlinear boundary (shared by the
symbolic tests; cached so the few seconds of training happen once per session)."""

from __future__ import annotations

import functools

import numpy as np
import torch

from travkan_codegen.data.table import FeatureTable

NAMES = ["height_range", "slope", "density", "flag"]


def synthetic_table(n: int, seed: int) -> FeatureTable:
    rng = np.random.default_rng(seed)
    X = np.stack([rng.normal(0.0, 1.0, n), rng.uniform(-2.0, 2.0, n), rng.exponential(1.0, n),
                  rng.integers(0, 2, n).astype(float)], axis=1)
    score = 1.2 - X[:, 0] ** 2 + 0.8 * np.sin(1.5 * X[:, 1]) - 0.6 * X[:, 2] + 0.4 * X[:, 3]
    y = (score + rng.normal(0.0, 0.15, n) > 0).astype(np.int8)
    return FeatureTable(X.astype(np.float32), y, list(NAMES), np.array([f"f{i // 100}" for i in range(n)]),
                        np.arange(n, dtype=np.int32))


@functools.lru_cache(maxsize=None)
def trained(hidden: int = 5, grid: int = 8, epochs: int = 40):
    """(model, train table, test table): [4, hidden, 2], G=grid, a few seconds of AdamW."""
    from travkan_codegen.model.training import Stage, TrainConfig, build_travkan, fit

    train, val, test = synthetic_table(4000, 0), synthetic_table(1000, 1), synthetic_table(3000, 2)
    cfg = TrainConfig(hidden=hidden, lr=0.02, batch_size=500, stages=(Stage(grid, epochs),), grid_update_epochs=3,
                      grid_sample_size=4000, early_stop_patience=8, seed=0)
    torch.manual_seed(0)
    model = build_travkan(NAMES, cfg)
    fit(model, train, val, cfg, quiet=True)
    return model, train, test
