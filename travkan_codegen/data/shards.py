"""Feature tables larger than memory: a folder of ``.npz`` shards with the same columns and scales.

``features`` with ``out`` a folder writes one shard per sequence (a sequence larger than ``max_rows`` cells
is cut into parts at scan boundaries, ``SS-000.npz``, ``SS-001.npz``, ...), each atomically, and
the folder's ``manifest.json`` (atomically too): first the sequences the run will write
(``planned``), then after every sequence the complete ones with each shard's rows and bytes. A
rerun with the same settings keeps the sequences the manifest lists whose shards are intact and
builds the rest: an interrupted run resumes. Shard names escape the sequence name injectively
(``shard_stem``), so two sequences never share a shard.

``open_table(path)`` reads a file as a ``FeatureTable`` or a folder as a ``ShardedTable`` (with a
manifest: its shards, checked for presence and size, and refused while a planned sequence is
missing, i.e. until the interrupted run is resumed; without: every ``*.npz`` in it, sorted). The
manifest is untrusted input: bounded in size and depth, its keys closed, every count in range and
every shard listed once, under the name the writer gives it. Every shard must have the folder's
columns and intensity scales; a stage streams a folder shard by shard (``chunks``) or draws a
uniform sample of its rows (``sample``), so memory stays bounded by a shard.
"""

from __future__ import annotations

import json
import urllib.parse
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence, Union

import numpy as np

from ..atomic import write_text_atomic
from ..errors import InputError, one_line, param
from .jsonfile import read_json
from .intensity import Scales, check_same
from .table import FeatureTable, check_feature_names, load_table, peek_table, save_table

FORMAT = "travkan-codegen/table-shards/2"  # /1 had no plan, so an interrupted folder looked complete
MANIFEST = "manifest.json"
MANIFEST_KEYS = ("format", "planned", "sequences", "settings", "shards")
DEFAULT_MAX_ROWS = 500_000  # ~58 MB of float32 features at d = 29: the unit of memory when streaming
MAX_MANIFEST_BYTES = 64 * 2**20  # ~500,000 shards
MAX_MANIFEST_DEPTH = 4  # settings.grid is the deepest: 3
MAX_SHARD_ROWS = 2**31 - 1  # cell ids and row counts are int32
MAX_SHARD_BYTES = 2**40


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
    _, names, scales = peek_table(shards[0].path, arg)
    for shard in shards[1:]:
        _, other_names, other_scales = peek_table(shard.path, arg)
        if other_names != names:
            check_feature_names(names, other_names, f"{arg} {shard.path}")
        check_same(scales, other_scales, f"{arg} {shard.path}", f"{shards[0].path.name}, the folder's first shard")
    return ShardedTable(p, shards, names, scales, arg)


def _loose_shards(folder: Path, arg: str) -> list[Shard]:
    """Every visible ``*.npz`` (a writer's temporaries start with a dot), sorted."""
    paths = sorted(f for f in folder.glob("*.npz") if not f.name.startswith("."))
    return [Shard(f, peek_table(f, arg)[0]) for f in paths]


def _manifest_shards(folder: Path, arg: str) -> list[Shard]:
    """The shards of a complete folder, in the order its sequences were planned."""
    manifest = read_manifest(folder, arg)
    missing = [s for s in manifest["planned"] if s not in manifest["sequences"]]
    if missing:
        shown = ", ".join(repr(one_line(s)) for s in missing[:5]) + (", ..." if len(missing) > 5 else "")
        raise InputError(f"{arg} {folder}: an interrupted features run: {len(missing)} of {len(manifest['planned'])} "
                         f"sequences missing ({shown}); rerun the features command to complete the folder")
    shards = []
    for seq in manifest["planned"]:
        for name in manifest["sequences"][seq]:
            info = manifest["shards"][name]
            path = folder / name
            if not path.is_file() or path.stat().st_size != info["bytes"]:
                raise InputError(f"{arg} {path}: missing or not the shard the manifest lists ({info['bytes']} bytes); "
                                 "rerun the features command to complete the folder")
            shards.append(Shard(path, info["rows"]))
    return shards


# -- the manifest ---------------------------------------------------------------------------------


def shard_stem(sequence: str) -> str:
    """The file-name form of a sequence name, injective so that two sequences never share a shard:
    letters, digits and ``_ - . ~`` stay (a leading dot is escaped: no hidden files), every other
    character becomes %XX of its UTF-8 bytes, ``%`` itself too ("a b" -> "a%20b", "a_b" stays)."""
    stem = urllib.parse.quote(sequence, safe="")
    return "%2E" + stem[1:] if stem.startswith(".") else stem


def shard_names(sequence: str, parts: int) -> list[str]:
    return [f"{shard_stem(sequence)}-{part:03d}.npz" for part in range(parts)]


def _is_count(v: Any, lo: int, hi: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi


def _manifest_problem(m: Any) -> str | None:
    """What makes ``m`` not a manifest this writer could have written, or None."""
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        return f"not a {FORMAT} manifest"
    if sorted(m) != sorted(MANIFEST_KEYS):
        return f"its keys must be {', '.join(MANIFEST_KEYS)}"
    planned, sequences, shards = m["planned"], m["sequences"], m["shards"]
    if not isinstance(m["settings"], dict) or not isinstance(sequences, dict) or not isinstance(shards, dict):
        return "settings, sequences and shards must be objects"
    if not isinstance(planned, list) or not all(isinstance(s, str) for s in planned) or len(set(planned)) != len(planned):
        return "planned must be a list of distinct sequence names"
    if not set(sequences) <= set(planned):
        return "a sequence it lists is not planned"
    listed = []
    for seq, names in sequences.items():
        if not isinstance(names, list) or names != shard_names(seq, len(names)):
            return f"sequence {one_line(seq)!r} does not list its shards {shard_stem(seq)}-000.npz, -001.npz, ... once each"
        listed += names
    if sorted(listed) != sorted(shards):
        return "its shards are not those its sequences list, each once"
    for name, info in shards.items():
        if not (isinstance(info, dict) and sorted(info) == ["bytes", "rows"] and _is_count(info["rows"], 1, MAX_SHARD_ROWS)
                and _is_count(info["bytes"], 1, MAX_SHARD_BYTES)):
            return f"shard {one_line(name)!r} must have rows in 1..{MAX_SHARD_ROWS} and bytes in 1..{MAX_SHARD_BYTES}"
    return None


def read_manifest(folder: Path, arg: str) -> dict:
    """The folder's manifest, checked (``_manifest_problem``) before any of it is used."""
    path = folder / MANIFEST
    where = f"{arg} {path}"
    m = read_json(path, where, "table-folder manifest", MAX_MANIFEST_BYTES, MAX_MANIFEST_DEPTH)
    problem = _manifest_problem(m)
    if problem:
        raise InputError(f"{where}: {problem}")
    return m


class ShardWriter:
    """Writes a table folder sequence by sequence. ``settings`` (what decides the content) must match a
    folder being resumed; ``sequences``: every sequence the run will write, recorded as planned before
    the first is written, so that the folder reads as complete only once all are (a resumed run may
    plan more: the folder then needs those too)."""

    def __init__(self, folder: Path, settings: dict, sequences: Sequence[str], max_rows: int = DEFAULT_MAX_ROWS,
                 arg: str | None = None):
        arg = arg or param("out")
        self.folder, self.settings, self.max_rows, self.arg = Path(folder), settings, max_rows, arg
        self.manifest: dict = {"format": FORMAT, "settings": settings, "planned": [], "sequences": {}, "shards": {}}
        if (self.folder / MANIFEST).is_file():
            old = read_manifest(self.folder, arg)
            if old["settings"] != settings:
                raise InputError(f"{arg} {self.folder}: holds shards built with other settings "
                                 f"({_difference(old['settings'], settings)}); give another folder")
            self.manifest["planned"] = old["planned"]
            self.manifest["sequences"] = {s: v for s, v in old["sequences"].items() if self._intact(old, v)}
            self.manifest["shards"] = {n: old["shards"][n] for v in self.manifest["sequences"].values() for n in v}
        self.manifest["planned"] = list(dict.fromkeys([*self.manifest["planned"], *sequences]))
        _check_distinct_on_disk(self.manifest["planned"], f"{arg} {self.folder}")
        self._save()

    def _intact(self, manifest: dict, names: list[str]) -> bool:
        return all((self.folder / n).is_file() and (self.folder / n).stat().st_size == manifest["shards"][n]["bytes"]
                   for n in names)

    def _save(self) -> None:
        write_text_atomic(self.folder / MANIFEST, json.dumps(self.manifest, indent=1, sort_keys=True) + "\n")

    def complete(self, sequence: str) -> bool:
        return sequence in self.manifest["sequences"]

    def write(self, sequence: str, tables: Iterable[FeatureTable]) -> int:
        """The sequence's per-scan tables as shards of at most ``max_rows`` rows (cut between scans),
        then the manifest; returns the rows written. Only planned sequences are written."""
        if sequence not in self.manifest["planned"]:
            raise ValueError(f"sequence {sequence!r} was not planned for {self.folder}")
        names, pending, rows = [], [], 0
        for table in tables:
            if pending and rows + len(table) > self.max_rows:
                names.append(self._flush(sequence, len(names), pending))
                pending, rows = [], 0
            if len(table):
                pending.append(table)
                rows += len(table)
        if pending:
            names.append(self._flush(sequence, len(names), pending))
        self.manifest["sequences"][sequence] = names
        self._save()
        return sum(self.manifest["shards"][n]["rows"] for n in names)

    def _flush(self, sequence: str, part: int, tables: list[FeatureTable]) -> str:
        name = shard_names(sequence, part + 1)[part]
        table = FeatureTable.concat(tables)
        save_table(table, self.folder / name)
        self.manifest["shards"][name] = {"rows": len(table), "bytes": (self.folder / name).stat().st_size}
        return name


def _check_distinct_on_disk(sequences: Sequence[str], where: str) -> None:
    """Refuse two sequences whose shard names differ only in case: one file on a case-insensitive file system."""
    seen: dict[str, str] = {}
    for seq in sequences:
        other = seen.setdefault(shard_stem(seq).casefold(), seq)
        if other != seq:
            raise InputError(f"{where}: sequences {one_line(other)!r} and {one_line(seq)!r} differ only in case, so "
                             "their shards would be one file on a case-insensitive file system; rename one")


def _difference(old: dict, new: dict) -> str:
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return ", ".join(f"{k} {old.get(k)!r} -> {new.get(k)!r}" for k in keys[:3])
