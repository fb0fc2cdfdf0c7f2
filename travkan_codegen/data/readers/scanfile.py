"""``ScanFile``: one file of a dataset root, small and picklable so a process pool can read it;
``ReaderOptions``: the choices a recording leaves open (which topic, which intensity field, the
channels' full scales)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...errors import InputError


INTENSITY_FIELDS = ("intensity", "reflectivity", "remission")


@dataclass(frozen=True)
class ReaderOptions:
    """How to read a recording.

    topic: the PointCloud2 topic (None: the bag's only one); intensity_field: the point field that
    becomes ``Scan.remission`` (None: the first of INTENSITY_FIELDS the cloud has); skip_bad: skip
    (and report) a bad message instead of stopping (those three: ROS bags and PCD files only).
    intensity_scale / reflectivity_scale: the full-scale value of the remission / reflectivity
    channel as stored, overriding the reader's declaration for every format (None: the reader's;
    data/intensity.py); the values are not rescaled here, the features divide by the scale.
    """

    topic: str | None = None
    intensity_field: str | None = None
    intensity_scale: float | None = None
    reflectivity_scale: float | None = None
    skip_bad: bool = False


@dataclass(frozen=True)
class ScanFile:
    """Where one scan file (an Ouster pcap: several scans) and its labels / metadata live."""

    dataset: str
    path: Path
    frame_id: str
    label_path: Path | None = None
    meta_path: Path | None = None
    options: ReaderOptions = ReaderOptions()


def sequence_dirs(base: Path, sequences: list[str] | None) -> list[Path]:
    """The chosen (or, with None, all) sequence folders under ``base``, sorted; missing ones are an error."""
    if not base.is_dir():
        raise InputError(f"{base}: missing folder")
    if sequences is None:
        found = sorted(p for p in base.iterdir() if p.is_dir())
        if not found:
            raise InputError(f"{base}: no sequence folders")
        return found
    dirs = [base / s for s in sequences]
    for d in dirs:
        if not d.is_dir():
            raise InputError(f"{d}: missing sequence folder")
    return dirs
