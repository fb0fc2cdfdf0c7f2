"""Checked reads of flat little-endian record files, shared by the file-based readers, and the
readers' memory budget.

Every failure becomes an ``InputError`` that names the file, so a corrupt scan in a large
dataset is found without a traceback. Every reader checks a cloud's declared size against the
budget (``check_budget``) before it allocates anything for it: a 1 MB compressed file or message
may declare gigabytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ...errors import InputError
from ..scan import Scan

class CloudError(ValueError):
    """A cloud (a message, a PCD file) that is not readable: the text says what is wrong, not where, so
    the caller can name the file, or the bag, topic and timestamp."""


# The budget of one scan (README, "Memory limits"). MAX_POINTS is 32x a 128-beam sensor's frame
# (2048 x 128 = 262,144) and bounds the features stage, about 190 bytes a point: `features` peaks at
# 1.6 GB on a cloud of MAX_POINTS (scripts/measure_memory.py); MAX_CLOUD_BYTES bounds the records as
# stored or decompressed.
MAX_POINTS = 2**23
MAX_CLOUD_BYTES = 2**30
MAX_POINT_BYTES = 2**16  # one point's record (a PCD point with a 308-float VFH descriptor: 1,232)


def check_budget(points: int, point_bytes: int) -> None:
    """CloudError for a cloud beyond the budget: more than MAX_POINTS points, a point record above
    MAX_POINT_BYTES or more than MAX_CLOUD_BYTES of records."""
    if point_bytes > MAX_POINT_BYTES:
        raise CloudError(f"a point record of {point_bytes} bytes exceeds the {MAX_POINT_BYTES} a reader accepts")
    if points > MAX_POINTS:
        raise CloudError(f"{points} points exceed the {MAX_POINTS} a scan may hold (README: memory limits)")
    if points * point_bytes > MAX_CLOUD_BYTES:
        raise CloudError(f"{points} points of {point_bytes} bytes take {points * point_bytes / 2**30:.1f} GiB, more "
                         f"than the {MAX_CLOUD_BYTES >> 30} GiB a cloud may take (README: memory limits)")


def _size(path: Path, what: str) -> int:
    if not path.is_file():
        raise InputError(f"{path}: {what} file not found")
    return path.stat().st_size


def read_records(path: Path, n_fields: int, layout: str) -> np.ndarray:
    """float32 records of ``n_fields`` values -> [n, n_fields] float32; refuses empty, misaligned or
    over-budget files before reading them."""
    size = _size(path, "scan")
    record = 4 * n_fields
    if size == 0:
        raise InputError(f"{path}: empty scan (0 bytes)")
    if size % record:
        raise InputError(
            f"{path}: size {size} bytes is not a multiple of the {record}-byte record ({layout}); "
            "truncated file or wrong layout"
        )
    try:
        check_budget(size // record, record)
    except CloudError as exc:
        raise InputError(f"{path}: {exc}") from None
    return np.fromfile(path, dtype="<f4").reshape(-1, n_fields)


def read_labels(path: Path, dtype: str, n_points: int, scan_path: Path) -> np.ndarray:
    """One label per point of ``scan_path``, as uint32; refuses a count mismatch before reading."""
    size = _size(path, "label")
    itemsize = np.dtype(dtype).itemsize
    if size % itemsize:
        raise InputError(f"{path}: size {size} bytes is not a multiple of the {itemsize}-byte label")
    if size // itemsize != n_points:
        raise InputError(f"{path}: {size // itemsize} labels for {n_points} points in {scan_path.name}")
    return np.fromfile(path, dtype=dtype).astype(np.uint32)


def finite_scan(
    columns: Sequence[np.ndarray],
    source: Path | str,
    frame_id: str,
    *,
    labels: np.ndarray | None = None,
    label_scheme: str = "semantickitti",
    meta: dict | None = None,
    scales: tuple[float, float] = (1.0, 1.0),
    returns: np.ndarray | None = None,
) -> Scan:
    """A ``Scan`` from its point columns x, y, z, remission[, reflectivity] as decoded (1-D, any real
    dtype; views of the file's bytes are fine): the non-finite points are dropped and counted, then
    each column is converted to float64 once. ``returns``: the points to consider at all (an
    organised cloud's pixels with a return; the others are dropped uncounted). ``scales``: the
    declared full scale of the remission and reflectivity columns (data/intensity.py)."""
    keep = returns
    for column in columns:
        if column.dtype.kind == "f":
            finite = np.isfinite(column)
            keep = finite if keep is None else keep & finite
    considered = columns[0].shape[0] if returns is None else int(np.count_nonzero(returns))
    n_keep = columns[0].shape[0] if keep is None else int(np.count_nonzero(keep))
    n_bad = considered - n_keep
    if n_keep == 0:
        raise InputError(f"{source}: empty scan (all {n_bad} points are NaN/Inf)")
    picked = (lambda c: c) if n_keep == columns[0].shape[0] else (lambda c: c[keep])
    xyz = np.empty((n_keep, 3))
    for i in range(3):
        xyz[:, i] = picked(columns[i])
    return Scan(
        xyz=xyz,
        remission=np.array(picked(columns[3]), dtype=np.float64),
        reflectivity=np.array(picked(columns[4]), dtype=np.float64) if len(columns) > 4 else None,
        labels=picked(labels) if labels is not None else None,
        label_scheme=label_scheme,
        source=str(source),
        frame_id=frame_id,
        dropped_nonfinite=n_bad,
        meta=dict(meta or {}),
        remission_scale=scales[0],
        reflectivity_scale=scales[1],
    )
