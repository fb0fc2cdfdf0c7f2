"""The feature-table format shared by every stage (features -> train -> symbolic -> export).

A table is an ``.npz`` with:
  X             float32 [n, d]   one row per valid polar-grid cell
  y             int8    [n]      1 = traversable, 0 = not
  feature_names str     [d]      names in column order (see features.FEATURE_SETS)
  frame_id      str     [n]      which scan the cell came from (integers are read as their decimal strings)
  cell_id       int32   [n]      flat cell index in the grid (sector * rings + ring)
and, where the features use an intensity channel, the full scales they were divided by
(data/intensity.py):
  intensity_channels str     [c]  channel prefixes ("rem", "refl")
  intensity_scales   float64 [c]  their full scales (a table without them: 1, raw values)
"""

from __future__ import annotations

import contextlib
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError
from ..names import MAX_FEATURES, MAX_NAME_LENGTH, check_names
from .intensity import CHANNELS, Scales, scales_for

REQUIRED = ("X", "y", "feature_names", "frame_id", "cell_id")


@dataclass
class FeatureTable:
    """Feature rows of polar-grid cells with their labels: what every stage reads (see the module doc).

    >>> table = tk.FeatureTable.load("t.npz"); table.X.shape, table.y.mean()    # doctest: +SKIP
    """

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
        """The number of columns of X."""
        return int(self.X.shape[1])

    @classmethod
    def load(cls, path: str | os.PathLike) -> "FeatureTable":
        """Read a ``.npz`` table, every array checked (``load_table``)."""
        return load_table(path)

    def save(self, path: str | os.PathLike) -> None:
        """Write the table as ``.npz``, atomically."""
        save_table(self, path)

    def subset(self, idx: np.ndarray) -> "FeatureTable":
        """The rows ``idx``, in that order."""
        return FeatureTable(self.X[idx], self.y[idx], list(self.feature_names), self.frame_id[idx], self.cell_id[idx],
                            dict(self.scales))

    @classmethod
    def concat(cls, tables: list["FeatureTable"]) -> "FeatureTable":
        """One table of several with the same columns and scales, rows in order."""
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


# What each array may hold (numpy dtype kinds): X real numbers, y integers or booleans, frame ids strings
# or integers (read as their decimal strings), names strings, scales floats.
KINDS = {"X": "fiu", "y": "biu", "feature_names": "U", "frame_id": "Uiu", "cell_id": "iu",
         "intensity_channels": "U", "intensity_scales": "f"}
OPTIONAL = ("intensity_channels", "intensity_scales")
MAX_TEXT = 1024  # characters of one frame id
MAX_BYTES = 8 * 2**30  # all arrays together, decompressed: a third of a 24 GB machine

Headers = dict[str, tuple[tuple[int, ...], np.dtype]]


def _headers(z: np.lib.npyio.NpzFile, where: str) -> Headers:
    """Shape and dtype of every array the loader reads, from its .npy header, checked before any data
    is read: a 1 KB file can declare terabytes in any member, and a string X would only fail deep
    inside training. Shapes must agree: X [n, d], y / frame_id / cell_id [n], feature_names [d] of at
    most MAX_FEATURES names of MAX_NAME_LENGTH characters, intensity_channels / _scales one per channel."""
    out: Headers = {}
    members = z.zip.namelist()
    for key in REQUIRED + OPTIONAL:
        if f"{key}.npy" not in members:
            continue
        with z.zip.open(f"{key}.npy") as fh:
            version = np.lib.format.read_magic(fh)
            read_header = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _, dtype = read_header(fh)
        if dtype.kind not in KINDS[key] or dtype.hasobject:
            raise InputError(f"{where}: {key} holds {dtype} values, expected {_kind_words(KINDS[key])}")
        out[key] = (tuple(shape), dtype)
    total = sum(int(np.prod(shape, dtype=np.float64)) * dtype.itemsize for shape, dtype in out.values())
    if total > MAX_BYTES:
        raise InputError(f"{where}: its arrays take {total / 2**30:.1f} GiB (at most {MAX_BYTES >> 30})")
    x, names = out["X"][0], out["feature_names"][0]
    if len(x) != 2 or len(names) != 1 or x[1] != names[0]:
        raise InputError(f"{where}: X has shape {x} but {names} feature names")
    if names[0] > MAX_FEATURES or out["feature_names"][1].itemsize > 4 * MAX_NAME_LENGTH:
        raise InputError(f"{where}: more than {MAX_FEATURES} feature names or names longer than {MAX_NAME_LENGTH} "
                         "characters")
    if any(out[k][0] != (x[0],) for k in ("y", "frame_id", "cell_id")):
        raise InputError(f"{where}: y/frame_id/cell_id must have {x[0]} rows")
    if out["frame_id"][1].itemsize > 4 * MAX_TEXT:
        raise InputError(f"{where}: frame ids longer than {MAX_TEXT} characters")
    if any(k in out and (len(out[k][0]) > 1 or int(np.prod(out[k][0])) > len(CHANNELS)) for k in OPTIONAL):
        raise InputError(f"{where}: intensity_channels and intensity_scales must be matching 1-D lists of at most "
                         f"{len(CHANNELS)} channels")
    return out


def _kind_words(kinds: str) -> str:
    words = {"f": "floats", "i": "integers", "u": "integers", "b": "booleans", "U": "strings"}
    return " or ".join(dict.fromkeys(words[k] for k in kinds))


@contextlib.contextmanager
def _archive(path: str | os.PathLike, arg: str) -> Iterator[tuple[np.lib.npyio.NpzFile, Headers, str]]:
    """The open table archive with its checked headers; every problem is an InputError naming the file."""
    p = Path(path)
    where = f"{arg} {p}"
    if not p.is_file():
        raise InputError(f"{where}: no such file")
    try:
        z = np.load(p, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise InputError(f"{where}: not a feature table (a single .npy array, not an .npz)")
        with z:
            missing = [k for k in REQUIRED if f"{k}.npy" not in z.zip.namelist()]
            if missing:
                raise InputError(f"{where}: not a feature table (missing {', '.join(missing)})")
            yield z, _headers(z, where), where
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, RuntimeError) as exc:
        raise InputError(f"{where}: not a readable .npz feature table ({exc.__class__.__name__})") from None


def _names_and_scales(z: np.lib.npyio.NpzFile, where: str) -> tuple[list[str], Scales]:
    names = check_names(z["feature_names"].tolist(), where)
    return names, scales_for(names, recorded_scales(z, where), where)


def peek_table(path: str | os.PathLike, arg: str = "table") -> tuple[int, list[str], Scales]:
    """(rows, feature names, intensity scales) of a table, from its headers and small members only."""
    with _archive(path, arg) as (z, headers, where):
        names, scales = _names_and_scales(z, where)
        return headers["y"][0][0], names, scales


def load_table(path: str | os.PathLike, arg: str = "table", min_rows: int = 1) -> FeatureTable:
    """Read and validate a table; every problem is an InputError naming the file. A table with
    fewer than ``min_rows`` rows is refused before any work is done on it."""
    with _archive(path, arg) as (z, headers, where):
        n = headers["X"][0][0]
        if n < min_rows:
            raise InputError(f"{where}: the table is empty" if n == 0 else f"{where}: {n} rows, fewer than {min_rows}")
        names, scales = _names_and_scales(z, where)
        X, y, frame_id, cell_id = z["X"], z["y"], z["frame_id"], z["cell_id"]
    if n and not np.isfinite(X).all():
        raise InputError(f"{where}: X contains NaN or Inf")
    if n and not np.isin(y, (0, 1)).all():
        raise InputError(f"{where}: y must be 0 or 1")
    with np.errstate(over="ignore"):
        X32 = X.astype(np.float32, copy=False)  # a float32 table (what `features` writes) is not copied
    if n and X.dtype != np.float32 and not np.isfinite(X32).all():
        raise InputError(f"{where}: X holds values beyond the float32 range")
    if np.issubdtype(cell_id.dtype, np.integer) and n and (cell_id.min() < 0 or cell_id.max() > np.iinfo(np.int32).max):
        raise InputError(f"{where}: cell_id must be in 0..{np.iinfo(np.int32).max}")
    return FeatureTable(X32, y.astype(np.int8, copy=False), names, frame_id.astype(str, copy=False),
                        cell_id.astype(np.int32, copy=False), scales)


def recorded_scales(z, where: str) -> dict[str, float]:
    """{channel: scale} from the archive's intensity_channels / intensity_scales ({} where absent)."""
    if "intensity_channels" not in z.files and "intensity_scales" not in z.files:
        return {}
    channels = np.atleast_1d(z["intensity_channels"]) if "intensity_channels" in z.files else np.empty(0)
    values = np.atleast_1d(z["intensity_scales"]) if "intensity_scales" in z.files else np.empty(0)
    if channels.shape != values.shape or channels.ndim != 1 or values.dtype.kind != "f":
        raise InputError(f"{where}: intensity_channels and intensity_scales must be matching 1-D lists")
    return {str(c): float(v) for c, v in zip(channels, values)}
