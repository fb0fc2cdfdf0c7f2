"""Scan folders -> feature tables: read, bin, extract features, label, split.

One scan gives one row per valid cell (see grid.PolarGrid).  Files are shared out over a process
pool (``jobs``) and their tables come back in file order, so the output does not depend on
``jobs``.  Nothing is written here: the command writes the tables once every scan has been read,
so a bad file leaves no partial output.
"""

from __future__ import annotations

import sys
from collections import deque
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Callable, Iterator, Sequence

import numpy as np

from .cluster import ordered
from ..errors import InputError, param
from .workers import worker_pool
from .features import (DEFAULT_EIGEN, DEFAULT_FEATURE_SET, compute_features, dropped_warning, feature_names, scan_scales,
                       usable_points)
from .grid import PolarGrid
from .intensity import CHANNELS, PARAMS, Scales, describe
from .labels import cell_labels
from .readers import ScanFile, iter_scan_file
from .scan import Scan
from .table import FeatureTable

SPLITS = ("none", "kitti", "eastpark")
KITTI_TEST_SEQUENCE = "08"
KITTI_VAL_FRACTION = 0.2
EASTPARK_SPLIT = {"train": ("00", "03"), "val": ("01", "04"), "test": ("02", "05")}
# A worker's memory: 63 MiB peak measured on 124,668-point scans (a 64-beam frame), plus about 190
# bytes a point for larger clouds; --jobs is bounded by the memory available at this much a worker.
WORKER_BYTES = 128 * 2**20


@dataclass(frozen=True)
class BuildSettings:
    """Everything that decides a table's content (picklable: it travels to the pool's workers)."""

    grid: PolarGrid = field(default_factory=PolarGrid)
    feature_set: str = DEFAULT_FEATURE_SET
    eigen: str = DEFAULT_EIGEN
    terrain: str = "reference"
    unlabelled: bool = False

    @property
    def names(self) -> list[str]:
        return feature_names(self.feature_set, self.eigen)


def empty_table(names: Sequence[str], scales: Scales | None = None) -> FeatureTable:
    return FeatureTable(
        np.empty((0, len(names)), dtype=np.float32), np.empty(0, dtype=np.int8), list(names),
        np.empty(0, dtype=str), np.empty(0, dtype=np.int32), dict(scales or {}),
    )  # fmt: skip


def concat_tables(tables: Sequence[FeatureTable], names: Sequence[str]) -> FeatureTable:
    """Concatenate in order; no table (or only empty ones) gives an empty table with ``names``
    (and the scales of the first table)."""
    rows = [t for t in tables if len(t)]
    return FeatureTable.concat(rows) if rows else empty_table(names, tables[0].scales if tables else None)


def scan_table(scan: Scan, settings: BuildSettings) -> FeatureTable:
    """One row per valid cell of a scan, labelled by its scheme's rule (y = 0 with ``unlabelled``).

    A scan without labels is an InputError unless ``settings.unlabelled``: a table of all-zero
    labels must be asked for, never produced by accident.  Cells the label rule drops (nuScenes
    cells matching no rule) are left out.
    """
    if scan.labels is None and not settings.unlabelled:
        raise InputError(f"{scan.source}: scan has no labels; pass {param('unlabelled')} to build a table with y = 0")
    binning = settings.grid.bin(scan.xyz)
    cells, X = compute_features(scan, settings.grid, settings.feature_set, eigen=settings.eigen, binning=binning)
    if settings.unlabelled:
        y, keep = np.zeros(cells.shape[0], dtype=np.int8), np.ones(cells.shape[0], dtype=bool)
    else:
        y, keep = cell_labels(scan.labels, binning, scan.label_scheme, settings.terrain)
    n = int(np.count_nonzero(keep))
    return FeatureTable(
        X[keep].astype(np.float32), y[keep], settings.names,
        np.full(n, scan.frame_id, dtype=f"<U{max(len(scan.frame_id), 1)}"), cells[keep].astype(np.int32),
        scan_scales(scan, settings.feature_set),
    )  # fmt: skip


def file_tables(item: ScanFile, settings: BuildSettings) -> tuple[list[FeatureTable], list[str]]:
    """Tables of every scan in one file, and the warnings to show (runs in a pool worker)."""
    tables: list[FeatureTable] = []
    warnings: list[str] = []
    over_scale: str | None = None
    for scan in iter_scan_file(item, warn=warnings.append):
        scan = usable_points(scan, settings.feature_set)
        dropped = dropped_warning(scan)
        if dropped:
            warnings.append(dropped)
        over_scale = over_scale or scale_warning(scan, settings.feature_set)
        table = scan_table(scan, settings)
        if not len(table):
            warnings.append(f"{scan.source}: no valid cell (no cell of the grid holds {settings.grid.min_points} points)")
        tables.append(table)
    if over_scale:
        warnings.append(over_scale)
    return tables, warnings


def scale_warning(scan: Scan, feature_set: str) -> str | None:
    """A warning where a channel the features use exceeds its declared full scale, or never reaches
    1 % of it over a scan of 1000+ points (a 0..1 channel read at 255): a wrong scale puts every
    intensity feature outside the range a model saw. None where the scale looks right."""
    for prefix, scale in scan_scales(scan, feature_set).items():
        values = scan.remission if prefix == "rem" else scan.reflectivity
        if values is None or values.size == 0:
            continue
        top = float(values.max())
        if top > scale * (1.0 + 1e-6) or (values.size >= 1000 and top < 0.01 * scale):
            where = "above" if top > scale else "below 1 % of"
            return (f"{scan.source}: {CHANNELS[prefix]} reaches {top:g}, {where} its full scale {scale:g}; "
                    f"is {param(PARAMS[prefix])} right for this sensor? (README: a new sensor)")
    return None


def iter_file_tables(
    files: Sequence[ScanFile], settings: BuildSettings, jobs: int = 1, client=None
) -> Iterator[tuple[list[FeatureTable], list[str]]]:
    """``file_tables`` of each file, in file order; ``jobs`` > 1 runs them in a process pool, a Dask
    ``client`` as tasks on its cluster (``cluster.ordered``).

    At most 2 * jobs files (2 per cluster thread) are in flight, so memory stays bounded on a large
    dataset; the first error cancels the rest.
    """
    if client is not None:
        yield from ordered(client, file_tables, files, lambda f: str(f.path), settings)
        return
    if jobs <= 1:
        for item in files:
            yield file_tables(item, settings)
        return
    pool = worker_pool(jobs)
    pending: deque[Future] = deque()
    try:
        for item in files:
            pending.append(pool.submit(file_tables, item, settings))
            if len(pending) >= 2 * jobs:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def build_tables(
    files: Sequence[ScanFile],
    settings: BuildSettings,
    jobs: int = 1,
    progress: Callable[[int], None] | None = None,
    warn: Callable[[str], None] | None = None,
    client=None,
) -> list[FeatureTable]:
    """One table per scan of ``files`` (file order); ``progress(1)`` after each file."""
    tables: list[FeatureTable] = []
    for file_result, warnings in iter_file_tables(files, settings, jobs, client):
        for table in file_result:
            check_build_scales(tables[0] if tables else table, table)
        tables.extend(file_result)
        for message in warnings:
            (warn or _stderr)(message)
        if progress is not None:
            progress(1)
    return tables


def _stderr(message: str) -> None:
    print(f"travkan-codegen: warning: {message}", file=sys.stderr)


def check_build_scales(first: FeatureTable, table: FeatureTable) -> None:
    """One table holds one intensity scale: refuse a scan whose reader declared another than the first's."""
    if table.scales != first.scales:
        flags = " / ".join(param(PARAMS[p]) for p in table.scales)
        frame = str(table.frame_id[0]) if len(table) else "a scan"
        raise InputError(f"{flags}: scan {frame} has intensity scale {describe(table.scales)}, earlier scans "
                         f"{describe(first.scales)}; give the scale to use for all")


def sequence_of(frame_id: str) -> str:
    """The sequence part of a frame id "SS/NNNNNN" (an Ouster frame id: the recording's stem)."""
    if "/" not in frame_id:
        raise InputError(f"frame {frame_id!r}: has no sequence part (SS/NNNNNN), so it cannot be split by sequence")
    return frame_id.split("/", 1)[0]


def split_tables(
    tables: Sequence[FeatureTable], split: str, names: Sequence[str], seed: int = 0, warn: Callable[[str], None] | None = None
) -> dict[str, FeatureTable]:
    """Per-scan tables -> {"": all} (split "none") or {"train", "val", "test"} (``split_parts``)."""
    if split == "none":
        return {"": concat_tables(tables, names)}
    frames = [str(t.frame_id[0]) if len(t) else None for t in tables]
    parts = split_parts(frames, split, seed, warn)
    return {part: concat_tables([tables[i] for i in idx], names) for part, idx in parts.items()}


def split_parts(frames: Sequence[str | None], split: str, seed: int = 0,
                warn: Callable[[str], None] | None = None) -> dict[str, list[int]]:
    """Which scans (by frame id; None: a scan without cells, in no part) go to train, val and test.

    kitti: sequence 08 is the test set; the scans of every other sequence are shuffled with
    ``seed`` and 20 % of them (rounded, at least one when there are two or more) become the
    validation set.  The split is by scan, not by cell, so neighbouring cells of one scan never
    sit on both sides.  eastpark: 00,03 train / 01,04 val / 02,05 test; scans of other
    sequences are left out (with a warning).
    """
    seqs = [sequence_of(f) if f is not None else None for f in frames]
    parts: dict[str, list[int]] = {"train": [], "val": [], "test": []}
    if split == "kitti":
        rest = [i for i, s in enumerate(seqs) if s is not None and s != KITTI_TEST_SEQUENCE]
        parts["test"] = [i for i, s in enumerate(seqs) if s == KITTI_TEST_SEQUENCE]
        n_val = int(round(KITTI_VAL_FRACTION * len(rest)))
        if len(rest) >= 2:
            n_val = max(n_val, 1)
        chosen = set(np.random.default_rng(seed).permutation(len(rest))[:n_val].tolist())
        parts["val"] = [i for k, i in enumerate(rest) if k in chosen]
        parts["train"] = [i for k, i in enumerate(rest) if k not in chosen]
    elif split == "eastpark":
        where = {s: part for part, group in EASTPARK_SPLIT.items() for s in group}
        for i, s in enumerate(seqs):
            if s is None:
                continue
            if s in where:
                parts[where[s]].append(i)
            else:
                (warn or _stderr)(f"frame {frames[i]}: sequence {s} is in no part of the eastpark split; left out")
    else:
        raise InputError(f"{param('split')}: unknown split {split!r} (choose {', '.join(SPLITS)})")
    return parts


def file_sequence(item: ScanFile) -> str:
    """The sequence a listed file belongs to, which names its shards: the part before "/" of its frame
    id (a KITTI sequence folder), a bag or pcap itself, or "all" for a flat folder of files."""
    if "/" in item.frame_id:
        return item.frame_id.split("/", 1)[0]
    return item.frame_id if item.dataset in ("rosbag", "ouster") else "all"
