"""A small synthetic feature table with spatial structure (for tests that need no simulator)."""

from __future__ import annotations

import numpy as np

from travkan_codegen.data.features import feature_names
from travkan_codegen.data.table import FeatureTable


def synthetic_table(n_frames: int = 3, cells: int = 400, seed: int = 0, names: list[str] | None = None,
                    noise: float = 0.7) -> FeatureTable:
    """Labels follow a smooth polar pattern plus noise; a few columns carry the signal non-linearly."""
    names = list(names or feature_names())
    d = len(names)
    rng = np.random.default_rng(seed)
    X, y, fid, cid = [], [], [], []
    for f in range(n_frames):
        c = np.sort(rng.choice(64 * 128, size=cells, replace=False))
        ring, sector = c % 64, c // 64
        latent = 1.5 * np.sin(sector * 2 * np.pi / 64 + f) + 1.2 * (ring < 24) - 0.6
        lab = latent + rng.normal(0, noise, cells) > 0
        feats = rng.normal(size=(cells, d))
        feats[:, 0] += 1.5 * lab
        feats[:, 1] = np.abs(feats[:, 1]) * (1.0 + lab) + 0.1 * rng.normal(size=cells)
        feats[:, 2] = latent + rng.normal(0, 0.5, cells)
        feats[:, 3] = ring / 64.0
        X.append(feats)
        y.append(lab)
        fid.append(np.full(cells, f"sim{seed}_{f:03d}"))
        cid.append(c)
    return FeatureTable(np.concatenate(X).astype(np.float32), np.concatenate(y).astype(np.int8), names,
                        np.concatenate(fid), np.concatenate(cid).astype(np.int32))
