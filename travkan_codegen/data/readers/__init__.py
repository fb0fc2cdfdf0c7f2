"""Scan readers, one module per on-disk format, behind one small API.

``list_scan_files(dataset, root, sequences, options)`` lists a dataset root's files in sorted order
(picklable ``ScanFile`` items a process pool can share out); ``iter_scan_file(item)`` reads one
into Scans, lazily (an Ouster pcap or a ROS bag holds several), ``read_scan_file`` into a list;
``iter_scans`` chains listing and reading; ``read_scan`` reads one file. ``options`` (a
``ReaderOptions``) picks topic and intensity field for the formats that name their channels (rosbag,
pcd), and may override any format's declared intensity scales (applied to every scan read).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Callable, Iterator, Sequence

from ...errors import InputError, given
from ..scan import Scan
from . import kitti5, nuscenes, ouster, pcd, rosbag, semantickitti
from .scanfile import ReaderOptions, ScanFile

READERS = {m.DATASET: m for m in (semantickitti, nuscenes, ouster, kitti5, rosbag, pcd)}
DATASETS = tuple(READERS)
NAMED_CHANNELS = (rosbag.DATASET, pcd.DATASET)  # the readers that take ReaderOptions

__all__ = ["DATASETS", "NAMED_CHANNELS", "ReaderOptions", "ScanFile", "count_scans", "iter_scan_file", "iter_scans",
           "list_scan_files", "read_scan", "read_scan_file"]


def _reader(dataset: str):
    if dataset not in READERS:
        raise InputError(f"{given('dataset', dataset)}: unknown; choose one of {', '.join(DATASETS)}")
    return READERS[dataset]


def list_scan_files(
    dataset: str, root: str | Path, sequences: Sequence[str] | None = None, options: ReaderOptions | None = None
) -> list[ScanFile]:
    """The dataset's scan files under ``root`` in sorted order; InputError for missing folders."""
    seqs = list(sequences) if sequences is not None else None
    reader = _reader(dataset)
    options = options or ReaderOptions()
    if dataset in NAMED_CHANNELS:
        return reader.list_files(Path(root), seqs, options)
    return [replace(item, options=options) for item in reader.list_files(Path(root), seqs)]


def iter_scan_file(item: ScanFile, warn: Callable[[str], None] | None = None) -> Iterator[Scan]:
    """Every scan in one listed file, one at a time; ``warn`` hears of skipped messages (``skip_bad``)."""
    for scan in _read_file(item, warn):
        yield _with_scales(scan, item.options)


def _read_file(item: ScanFile, warn: Callable[[str], None] | None) -> Iterator[Scan]:
    if item.dataset in NAMED_CHANNELS:
        yield from _reader(item.dataset).iter_file(item, warn)
    elif item.dataset == ouster.DATASET:
        yield from ouster.iter_read(item.path, item.meta_path, item.frame_id)
    else:
        yield _reader(item.dataset).read(item.path, item.label_path, item.frame_id)


def _with_scales(scan: Scan, options: ReaderOptions) -> Scan:
    """The scan with the user's intensity scales in place of the reader's declared ones."""
    changes = {}
    if options.intensity_scale is not None:
        changes["remission_scale"] = float(options.intensity_scale)
    if options.reflectivity_scale is not None:
        changes["reflectivity_scale"] = float(options.reflectivity_scale)
    return replace(scan, **changes) if changes else scan


def read_scan_file(item: ScanFile, warn: Callable[[str], None] | None = None) -> list[Scan]:
    """Every scan in one listed file (one, except for Ouster pcaps and ROS bags)."""
    return list(iter_scan_file(item, warn))


def count_scans(item: ScanFile) -> int | None:
    """How many scans the file holds, where the format says so without decoding (None: unknown)."""
    if item.dataset in NAMED_CHANNELS:
        return _reader(item.dataset).count_scans(item)
    return None if item.dataset == ouster.DATASET else 1


def iter_scans(
    dataset: str, root: str | Path, sequences: Sequence[str] | None = None, options: ReaderOptions | None = None
) -> Iterator[Scan]:
    """All scans of a dataset root, file by file in sorted order (the root is checked before the first read)."""
    files = list_scan_files(dataset, root, sequences, options)
    for item in files:
        yield from iter_scan_file(item)


def read_scan(dataset: str, path: str | Path, label_path: str | Path | None = None, index: int = 0) -> Scan:
    """One scan from one file; for Ouster, ``label_path`` is the metadata json and ``index`` picks the frame;
    for a ROS bag ``index`` picks the message (the label sidecar is found beside the file)."""
    path = Path(path)
    label = Path(label_path) if label_path is not None else None
    if dataset in NAMED_CHANNELS:
        for i, scan in enumerate(iter_scans(dataset, path)):
            if i == index:
                return scan
        raise InputError(f"{path}: has no scan {index}")
    if dataset == ouster.DATASET:
        for i, scan in enumerate(ouster.iter_read(path, label)):
            if i == index:
                return scan
        raise InputError(f"{path}: has no frame {index}")
    return _reader(dataset).read(path, label)
