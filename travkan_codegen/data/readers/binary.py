"""Checked reads of flat little-endian record files, shared by the file-based readers.

Every failure becomes an ``InputError`` that names the file, so a corrupt scan in a large
dataset is found without a traceback.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError
from ..scan import Scan


def _size(path: Path, what: str) -> int:
    if not path.is_file():
        raise InputError(f"{path}: {what} file not found")
    return path.stat().st_size


def read_records(path: Path, n_fields: int, layout: str) -> np.ndarray:
    """float32 records of ``n_fields`` values -> [n, n_fields] float32; refuses empty or misaligned files."""
    size = _size(path, "scan")
    record = 4 * n_fields
    if size == 0:
        raise InputError(f"{path}: empty scan (0 bytes)")
    if size % record:
        raise InputError(
            f"{path}: size {size} bytes is not a multiple of the {record}-byte record ({layout}); "
            "truncated file or wrong layout"
        )
    return np.fromfile(path, dtype="<f4").reshape(-1, n_fields)


def read_labels(path: Path, dtype: str, n_points: int, scan_path: Path) -> np.ndarray:
    """One label per point of ``scan_path``, as uint32; refuses a count mismatch."""
    size = _size(path, "label")
    itemsize = np.dtype(dtype).itemsize
    if size % itemsize:
        raise InputError(f"{path}: size {size} bytes is not a multiple of the {itemsize}-byte label")
    labels = np.fromfile(path, dtype=dtype)
    if labels.shape[0] != n_points:
        raise InputError(f"{path}: {labels.shape[0]} labels for {n_points} points in {scan_path.name}")
    return labels.astype(np.uint32)


def finite_scan(
    points: np.ndarray,
    source: Path,
    frame_id: str,
    *,
    reflectivity_column: int | None = None,
    labels: np.ndarray | None = None,
    label_scheme: str = "semantickitti",
    meta: dict | None = None,
    scales: tuple[float, float] = (1.0, 1.0),
) -> Scan:
    """Build a ``Scan`` from [n, >=4] records (x, y, z, remission[, ...]); drop and count non-finite points.
    ``scales``: the declared full scale of the remission and reflectivity columns (data/intensity.py)."""
    columns = [0, 1, 2, 3] + ([reflectivity_column] if reflectivity_column is not None else [])
    keep = np.isfinite(points[:, columns]).all(axis=1)
    n_bad = int(points.shape[0] - np.count_nonzero(keep))
    if n_bad == points.shape[0]:
        raise InputError(f"{source}: empty scan (all {n_bad} points are NaN/Inf)")
    if n_bad:
        points = points[keep]
        labels = labels[keep] if labels is not None else None
    kept = points.astype(np.float64)
    return Scan(
        xyz=np.ascontiguousarray(kept[:, :3]),
        remission=np.ascontiguousarray(kept[:, 3]),
        reflectivity=np.ascontiguousarray(kept[:, reflectivity_column]) if reflectivity_column is not None else None,
        labels=labels,
        label_scheme=label_scheme,
        source=str(source),
        frame_id=frame_id,
        dropped_nonfinite=n_bad,
        meta=dict(meta or {}),
        remission_scale=scales[0],
        reflectivity_scale=scales[1],
    )
