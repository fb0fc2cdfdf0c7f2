"""Scan readers, one module per on-disk format, behind one small API.

``list_scan_files(dataset, root, sequences)`` lists a dataset root's files in sorted order
(picklable ``ScanFile`` items a process pool can share out); ``read_scan_file(item)`` reads one
into Scans (an Ouster pcap holds several); ``iter_scans`` chains both; ``read_scan`` reads one file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, Sequence

from ...errors import InputError
from ..scan import Scan
from . import kitti5, nuscenes, ouster, semantickitti
from .scanfile import ScanFile

READERS = {m.DATASET: m for m in (semantickitti, nuscenes, ouster, kitti5)}
DATASETS = tuple(READERS)

__all__ = ["DATASETS", "ScanFile", "iter_scans", "list_scan_files", "read_scan", "read_scan_file"]


def _reader(dataset: str):
    if dataset not in READERS:
        raise InputError(f"--dataset {dataset}: unknown; choose one of {', '.join(DATASETS)}")
    return READERS[dataset]


def list_scan_files(dataset: str, root: str | Path, sequences: Sequence[str] | None = None) -> list[ScanFile]:
    """The dataset's scan files under ``root`` in sorted order; InputError for missing folders."""
    seqs = list(sequences) if sequences is not None else None
    return _reader(dataset).list_files(Path(root), seqs)


def read_scan_file(item: ScanFile) -> list[Scan]:
    """Every scan in one listed file (one, except for Ouster pcaps)."""
    if item.dataset == ouster.DATASET:
        return ouster.read(item.path, item.meta_path, item.frame_id)
    return [_reader(item.dataset).read(item.path, item.label_path, item.frame_id)]


def iter_scans(dataset: str, root: str | Path, sequences: Sequence[str] | None = None) -> Iterator[Scan]:
    """All scans of a dataset root, file by file in sorted order (the root is checked before the first read)."""
    files = list_scan_files(dataset, root, sequences)
    for item in files:
        yield from read_scan_file(item)


def read_scan(dataset: str, path: str | Path, label_path: str | Path | None = None, index: int = 0) -> Scan:
    """One scan from one file; for Ouster, ``label_path`` is the metadata json and ``index`` picks the frame."""
    path = Path(path)
    label = Path(label_path) if label_path is not None else None
    if dataset == ouster.DATASET:
        for i, scan in enumerate(ouster.iter_read(path, label)):
            if i == index:
                return scan
        raise InputError(f"{path}: has no frame {index}")
    return _reader(dataset).read(path, label)
