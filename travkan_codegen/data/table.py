"""The feature-table format shared by every stage (features -> train -> symbolic -> export).

A table is an ``.npz`` with:
  X             float32 [n, d]   one row per valid polar-grid cell
  y             int8    [n]      1 = traversable, 0 = not
  feature_names str     [d]      names in column order (see features.FEATURE_SETS)
  frame_id      str     [n]      which scan the cell came from
  cell_id       int32   [n]      flat cell index in the grid (sector * rings + ring)
and, where the features use an intensity channel, the full scales they were divided by
(data/intensity.py):
  intensity_channels str     [c]  channel prefixes ("rem", "refl")
  intensity_scales   float64 [c]  their full scales (a table without them: 1, raw values)
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from .intensity import Scales, scales_for

REQUIRED = ("X", "y", "feature_names", "frame_id", "cell_id")


@dataclass
class FeatureTable:
    X: np.ndarray
    y: np.ndarray
    feature_names: list[str]
    frame_id: np.ndarray
    cell_id: np.ndarray
    scales: Scales = field(default_factory=dict)  # intensity channel -> full scale; filled in for every used channel

    def __post_init__(self) -> None:
        self.scales = scales_for(self.feature_names, self.scales, "feature table")

    def __len__(self) -> int:
        return int(self.X.shape[0])

    @property
    def n_features(self) -> int:
        return int(self.X.shape[1])

    def subset(self, idx: np.ndarray) -> "FeatureTable":
        return FeatureTable(self.X[idx], self.y[idx], list(self.feature_names), self.frame_id[idx], self.cell_id[idx],
                            dict(self.scales))

    @classmethod
    def concat(cls, tables: list["FeatureTable"]) -> "FeatureTable":
        if not tables:
            raise ValueError("concat needs at least one table")
        names, scales = tables[0].feature_names, tables[0].scales
        for t in tables[1:]:
            if t.feature_names != names:
                raise ValueError("cannot concatenate tables with different feature sets")
            if t.scales != scales:
                raise ValueError("cannot concatenate tables with different intensity scales")
        return cls(
            np.concatenate([t.X for t in tables]).astype(np.float32),
            np.concatenate([t.y for t in tables]).astype(np.int8),
            list(names),
            np.concatenate([t.frame_id for t in tables]).astype(str),
            np.concatenate([t.cell_id for t in tables]).astype(np.int32),
            dict(scales),
        )


def check_feature_names(expected: Sequence[str], names: Sequence[str], where: str) -> None:
    """Refuse data whose feature set differs from a model's (count first, then the first differing name):
    a model scores columns by position, so a reordered or foreign table would be silently wrong."""
    expected, names = list(expected), list(names)
    if len(names) != len(expected):
        raise InputError(f"{where}: model expects {len(expected)} features, table has {len(names)}")
    if names != expected:
        bad = next(i for i, (a, b) in enumerate(zip(names, expected)) if a != b)
        raise InputError(f"{where}: feature {bad} is {names[bad]!r}, the model expects {expected[bad]!r}")


def save_table(table: FeatureTable, path: str | os.PathLike) -> None:
    """Write atomically: a failure leaves no partial file."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                X=np.ascontiguousarray(table.X, dtype=np.float32),
                y=np.asarray(table.y, dtype=np.int8),
                feature_names=np.asarray(table.feature_names, dtype=str),
                frame_id=np.asarray(table.frame_id, dtype=str),
                cell_id=np.asarray(table.cell_id, dtype=np.int32),
                intensity_channels=np.asarray(list(table.scales), dtype=str),
                intensity_scales=np.asarray(list(table.scales.values()), dtype=np.float64),
            )


def load_table(path: str | os.PathLike, arg: str = "table") -> FeatureTable:
    """Read and validate a table; every problem is an InputError naming the file."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{arg} {p}: no such file")
    try:
        with np.load(p, allow_pickle=False) as z:
            missing = [k for k in REQUIRED if k not in z.files]
            if missing:
                raise InputError(f"{arg} {p}: not a feature table (missing {', '.join(missing)})")
            X, y = z["X"], z["y"]
            names = [str(s) for s in z["feature_names"]]
            frame_id, cell_id = z["frame_id"], z["cell_id"]
            recorded = recorded_scales(z, f"{arg} {p}")
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{arg} {p}: not a readable .npz feature table ({exc.__class__.__name__})") from None
    if X.ndim != 2 or X.shape[1] != len(names):
        raise InputError(f"{arg} {p}: X has shape {X.shape} but {len(names)} feature names")
    n = X.shape[0]
    if y.shape != (n,) or frame_id.shape != (n,) or cell_id.shape != (n,):
        raise InputError(f"{arg} {p}: y/frame_id/cell_id must have {n} rows")
    if n and not np.isfinite(X).all():
        raise InputError(f"{arg} {p}: X contains NaN or Inf")
    if n and not np.isin(y, (0, 1)).all():
        raise InputError(f"{arg} {p}: y must be 0 or 1")
    return FeatureTable(X.astype(np.float32), y.astype(np.int8), names, frame_id.astype(str), cell_id.astype(np.int32),
                        scales_for(names, recorded, f"{arg} {p}"))


def recorded_scales(z, where: str) -> dict[str, float]:
    """{channel: scale} from the archive's intensity_channels / intensity_scales ({} where absent)."""
    if "intensity_channels" not in z.files and "intensity_scales" not in z.files:
        return {}
    channels = np.atleast_1d(z["intensity_channels"]) if "intensity_channels" in z.files else np.empty(0)
    values = np.atleast_1d(z["intensity_scales"]) if "intensity_scales" in z.files else np.empty(0)
    if channels.shape != values.shape or channels.ndim != 1 or values.dtype.kind != "f":
        raise InputError(f"{where}: intensity_channels and intensity_scales must be matching 1-D lists")
    return {str(c): float(v) for c, v in zip(channels, values)}
