"""Ouster recordings: a ``.pcap`` plus its sensor metadata ``.json``, read with the optional
``ouster-sdk`` (``pip install travkan-codegen[ouster]``), imported only when needed.

REFLECTIVITY (calibrated, range-independent) -> ``reflectivity``; SIGNAL, or NEAR_IR where
the packet profile has no SIGNAL, -> ``remission``. Zero-range pixels (no return) are dropped.
One ``Scan`` per complete frame in the pcap; incomplete frames (cut at the file's ends) are skipped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

from ...errors import InputError
from ..scan import Scan
from .scanfile import ScanFile, sequence_dirs

DATASET = "ouster"
# SIGNAL / NEAR_IR are 16-bit photon counts (uncalibrated: set ``intensity_scale`` for your sensor and
# range of use); REFLECTIVITY is the calibrated 0..255 channel
SCALES = (65535.0, 255.0)


def find_metadata(pcap: Path) -> Path:
    """``<stem>.json`` beside the pcap, else the json whose stem is the longest prefix of the pcap's
    stem (the SDK's sample names: ``X_lb_n3.pcap`` records with ``X.json``)."""
    exact = pcap.with_suffix(".json")
    if exact.is_file():
        return exact
    prefixed = [j for j in pcap.parent.glob("*.json") if pcap.stem.startswith(j.stem)]
    if not prefixed:
        raise InputError(f"{pcap}: no sensor metadata json beside it (expected {exact.name})")
    return max(prefixed, key=lambda j: len(j.stem))


def _sdk():
    try:
        from ouster.sdk import core, open_source
    except ImportError:
        raise InputError("reading Ouster pcaps needs ouster-sdk: install travkan-codegen[ouster]") from None
    return core, open_source


def iter_read(path: Path, meta_path: Path | None = None, frame_base: str = "") -> Iterator[Scan]:
    """Every complete frame of ``path`` as a Scan (lazy: one frame in memory at a time);
    frame ids are ``<frame_base or pcap stem>/<index>``."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: pcap file not found")
    meta = Path(meta_path) if meta_path is not None else find_metadata(path)
    if not meta.is_file():
        raise InputError(f"{meta}: metadata json not found (for {path.name})")
    core, open_source = _sdk()
    try:
        source = open_source(str(path), meta=[str(meta)], sensor_idx=0)
        lut = core.XYZLut(source.sensor_info[0])
    except Exception as exc:  # the SDK raises its own exception types for every kind of corrupt input
        raise InputError(f"{path}: cannot open Ouster recording with {meta.name} ({_first_line(exc)})") from None
    index = 0
    for frames in source:
        for frame in frames:
            if frame is None or not frame.complete():
                continue
            yield _frame_scan(frame, lut, path, f"{frame_base or path.stem}/{index:06d}")
            index += 1
    if index == 0:
        raise InputError(f"{path}: no complete frame in the recording")


def _first_line(exc: Exception) -> str:
    lines = [s for s in str(exc).splitlines() if s.strip()]
    return lines[-1].strip() if lines else type(exc).__name__


def _frame_scan(frame, lut, path: Path, frame_id: str) -> Scan:
    fields = set(frame.fields)
    rng = frame.field("RANGE")
    valid = rng.reshape(-1) > 0
    xyz = lut(rng).reshape(-1, 3)[valid]
    remission_field = "SIGNAL" if "SIGNAL" in fields else "NEAR_IR"
    remission = frame.field(remission_field).reshape(-1)[valid].astype(np.float64)
    reflectivity = frame.field("REFLECTIVITY").reshape(-1)[valid].astype(np.float64)
    keep = np.isfinite(xyz).all(axis=1)
    n_bad = int(keep.size - np.count_nonzero(keep))
    if n_bad:
        xyz, remission, reflectivity = xyz[keep], remission[keep], reflectivity[keep]
    if xyz.shape[0] == 0:
        raise InputError(f"{path}: frame {frame_id} has no valid return")
    return Scan(
        xyz=np.ascontiguousarray(xyz, dtype=np.float64),
        remission=remission,
        reflectivity=reflectivity,
        source=str(path),
        frame_id=frame_id,
        dropped_nonfinite=n_bad,
        meta={"remission_field": remission_field, "sensor_frame_id": int(frame.frame_id)},
        remission_scale=SCALES[0],
        reflectivity_scale=SCALES[1],
    )


def read(path: Path, meta_path: Path | None = None, frame_base: str = "") -> list[Scan]:
    return list(iter_read(path, meta_path, frame_base))


def list_files(root: Path, sequences: list[str] | None) -> list[ScanFile]:
    """``root/*.pcap`` (or ``root/SS/*.pcap`` for the chosen sequences), sorted, each with its json."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: missing folder")
    folders = [root] if sequences is None else sequence_dirs(root, sequences)
    files = []
    for folder in folders:
        pcaps = sorted(folder.glob("*.pcap"))
        if not pcaps:
            raise InputError(f"{folder}: no .pcap recordings")
        prefix = "" if folder == root else f"{folder.name}/"
        files += [ScanFile(DATASET, p, f"{prefix}{p.stem}", meta_path=find_metadata(p)) for p in pcaps]
    return files
