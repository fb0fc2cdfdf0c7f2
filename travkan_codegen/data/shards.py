"""Feature tables larger than memory: a folder of ``.npz`` shards with the same columns and scales.

``features`` with ``out`` a folder writes one shard per sequence (a sequence larger than ``max_rows`` cells
is cut into parts at scan boundaries, ``SS-000.npz``, ``SS-001.npz``, ...), each atomically, and
after every sequence the folder's ``manifest.json`` (atomically too) listing the complete
sequences with each shard's rows and bytes. A rerun with the same settings keeps the sequences
the manifest lists whose shards are intact and rebuilds the rest: an interrupted run resumes.

``open_table(path)`` reads a file as a ``FeatureTable`` or a folder as a ``ShardedTable`` (with a
manifest: its shards, checked for presence and size; without: every ``*.npz`` in it, sorted). Every
shard must have the folder's columns and intensity scales; a stage streams a folder shard by shard
(``chunks``) or draws a uniform sample of its rows (``sample``), so memory stays bounded by a shard.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator, Union

import numpy as np

from ..atomic import write_text_atomic
from ..errors import InputError, param
from ..names import check_names
from .intensity import Scales, check_same, scales_for
from .table import FeatureTable, check_feature_names, load_table, recorded_scales, save_table

FORMAT = "travkan-codegen/table-shards/1"
MANIFEST = "manifest.json"
DEFAULT_MAX_ROWS = 500_000  # ~58 MB of float32 features at d = 29: the unit of memory when streaming


@dataclass(frozen=True)
class Shard:
    path: Path
    rows: int


class ShardedTable:
    """A table folder: the shards in order, their common columns and scales (nothing loaded yet)."""

    def __init__(self, folder: Path, shards: list[Shard], feature_names: list[str], scales: Scales, arg: str):
        self.folder, self.shards, self.feature_names, self.scales, self.arg = folder, shards, feature_names, scales, arg

    def __len__(self) -> int:
        return sum(s.rows for s in self.shards)

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    def load(self, shard: Shard) -> FeatureTable:
        """One shard, checked against the folder's columns and scales."""
        table = load_table(shard.path, self.arg)
        where = f"{self.arg} {shard.path}"
        if table.feature_names != self.feature_names:
            check_feature_names(self.feature_names, table.feature_names, where)
        check_same(self.scales, table.scales, where, f"the other shards of {self.folder}")
        if len(table) != shard.rows:
            raise InputError(f"{where}: {len(table)} rows, the folder's manifest says {shard.rows}")
        return table

    def chunks(self) -> Iterator[FeatureTable]:
        for shard in self.shards:
            yield self.load(shard)

    def labels(self) -> np.ndarray:
        """Every row's label, in order (int8: 1 byte a row)."""
        return np.concatenate([t.y for t in self.chunks()]) if self.shards else np.empty(0, dtype=np.int8)


AnyTable = Union[FeatureTable, ShardedTable]


def chunks(table: AnyTable) -> Iterator[FeatureTable]:
    """The table in memory-sized pieces: a FeatureTable whole, a folder shard by shard."""
    if isinstance(table, FeatureTable):
        yield table
    else:
        yield from table.chunks()


def labels(table: AnyTable) -> np.ndarray:
    """Every row's label, in order (a folder read shard by shard)."""
    return table.y if isinstance(table, FeatureTable) else table.labels()


def sample(table: AnyTable, size: int, rng: np.random.Generator) -> FeatureTable:
    """``size`` rows drawn uniformly without replacement (all rows of a smaller table), in table order;
    a folder is read once, shard by shard."""
    n = len(table)
    pick = np.sort(rng.choice(n, size=size, replace=False)) if n > size else np.arange(n)
    if isinstance(table, FeatureTable):
        return table.subset(pick)
    parts, start = [], 0
    for shard in table.shards:
        lo, hi = np.searchsorted(pick, [start, start + shard.rows])
        if hi > lo:
            parts.append(table.load(shard).subset(pick[lo:hi] - start))
        start += shard.rows
    return FeatureTable.concat(parts) if parts else table.load(table.shards[0]).subset(np.arange(0))


def open_table(path: str | Path, arg: str = "table") -> AnyTable:
    """A ``.npz`` file as a FeatureTable, a folder as a ShardedTable; InputError naming ``arg`` and the path.

    >>> tk.open_table("tables/train")       # a folder of shards: streamed by train, sampled by symbolic  # doctest: +SKIP
    """
    p = Path(path)
    if not p.is_dir():
        return load_table(p, arg)
    shards = _manifest_shards(p, arg) if (p / MANIFEST).is_file() else _loose_shards(p, arg)
    if not shards:
        raise InputError(f"{arg} {p}: a table folder without shards")
    names, scales = _peek(shards[0].path, arg)
    for shard in shards[1:]:
        other_names, other_scales = _peek(shard.path, arg)
        if other_names != names:
            check_feature_names(names, other_names, f"{arg} {shard.path}")
        check_same(scales, other_scales, f"{arg} {shard.path}", f"{shards[0].path.name}, the folder's first shard")
    return ShardedTable(p, shards, names, scales, arg)


def _loose_shards(folder: Path, arg: str) -> list[Shard]:
    return [Shard(f, _peek_rows(f, arg)) for f in sorted(folder.glob("*.npz"))]


def _manifest_shards(folder: Path, arg: str) -> list[Shard]:
    manifest = read_manifest(folder, arg)
    shards = []
    for seq in manifest["sequences"].values():
        for name in seq:
            info = manifest["shards"][name]
            path = folder / name
            if not path.is_file() or path.stat().st_size != info["bytes"]:
                raise InputError(f"{arg} {path}: missing or not the shard the manifest lists ({info['bytes']} bytes); "
                                 "rerun the features command to complete the folder")
            shards.append(Shard(path, info["rows"]))
    return shards


def _peek(path: Path, arg: str) -> tuple[list[str], Scales]:
    """(feature names, scales) of a shard without reading its features."""
    where = f"{arg} {path}"
    try:
        with np.load(path, allow_pickle=False) as z:
            names = z["feature_names"].tolist()
            recorded = recorded_scales(z, where)
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{where}: not a readable .npz feature table ({exc.__class__.__name__})") from None
    return check_names(names, where), scales_for(names, recorded, where)


def _peek_rows(path: Path, arg: str) -> int:
    try:
        with np.load(path, allow_pickle=False) as z:
            return int(z["y"].shape[0])
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(f"{arg} {path}: not a readable .npz feature table ({exc.__class__.__name__})") from None


# -- writing -------------------------------------------------------------------------------------


def read_manifest(folder: Path, arg: str) -> dict:
    """The folder's manifest, checked for shape (every listed shard has integer rows and bytes)."""
    path = folder / MANIFEST
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
        ok = (isinstance(m, dict) and m.get("format") == FORMAT and isinstance(m.get("sequences"), dict)
              and isinstance(m.get("shards"), dict) and isinstance(m.get("settings"), dict)
              and all(isinstance(v, list) and all(isinstance(n, str) and n in m["shards"] for n in v)
                      for v in m["sequences"].values())
              and all(isinstance(i, dict) and isinstance(i.get("rows"), int) and isinstance(i.get("bytes"), int)
                      and "/" not in n and n.endswith(".npz") for n, i in m["shards"].items()))
    except (OSError, UnicodeDecodeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"{arg} {path}: not a {FORMAT} manifest")
    return m


class ShardWriter:
    """Writes a table folder sequence by sequence; ``settings`` (what decides the content) must match a
    folder being resumed."""

    def __init__(self, folder: Path, settings: dict, max_rows: int = DEFAULT_MAX_ROWS, arg: str | None = None):
        arg = arg or param("out")
        self.folder, self.settings, self.max_rows, self.arg = Path(folder), settings, max_rows, arg
        self.manifest = {"format": FORMAT, "settings": settings, "sequences": {}, "shards": {}}
        if (self.folder / MANIFEST).is_file():
            old = read_manifest(self.folder, arg)
            if old["settings"] != settings:
                raise InputError(f"{arg} {self.folder}: holds shards built with other settings "
                                 f"({_difference(old['settings'], settings)}); give another folder")
            self.manifest["sequences"] = {s: v for s, v in old["sequences"].items() if self._intact(old, v)}
            self.manifest["shards"] = {n: old["shards"][n] for v in self.manifest["sequences"].values() for n in v}

    def _intact(self, manifest: dict, names: list[str]) -> bool:
        return all((self.folder / n).is_file() and (self.folder / n).stat().st_size == manifest["shards"][n]["bytes"]
                   for n in names)

    def complete(self, sequence: str) -> bool:
        return sequence in self.manifest["sequences"]

    def write(self, sequence: str, tables: Iterable[FeatureTable]) -> int:
        """The sequence's per-scan tables as shards of at most ``max_rows`` rows (cut between scans),
        then the manifest; returns the rows written."""
        names, pending, rows, part = [], [], 0, 0
        for table in tables:
            if pending and rows + len(table) > self.max_rows:
                names.append(self._flush(sequence, part, pending))
                part, pending, rows = part + 1, [], 0
            if len(table):
                pending.append(table)
                rows += len(table)
        if pending:
            names.append(self._flush(sequence, part, pending))
        self.manifest["sequences"][sequence] = names
        write_text_atomic(self.folder / MANIFEST, json.dumps(self.manifest, indent=1, sort_keys=True) + "\n")
        return sum(self.manifest["shards"][n]["rows"] for n in names)

    def _flush(self, sequence: str, part: int, tables: list[FeatureTable]) -> str:
        name = f"{_safe(sequence)}-{part:03d}.npz"
        table = FeatureTable.concat(tables)
        save_table(table, self.folder / name)
        self.manifest["shards"][name] = {"rows": len(table), "bytes": (self.folder / name).stat().st_size}
        return name


def _safe(sequence: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in sequence) or "all"


def _difference(old: dict, new: dict) -> str:
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return ", ".join(f"{k} {old.get(k)!r} -> {new.get(k)!r}" for k in keys[:3])
