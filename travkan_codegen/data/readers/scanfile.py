"""``ScanFile``: one file of a dataset root, small and picklable so a process pool can read it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...errors import InputError


@dataclass(frozen=True)
class ScanFile:
    """Where one scan file (an Ouster pcap: several scans) and its labels / metadata live."""

    dataset: str
    path: Path
    frame_id: str
    label_path: Path | None = None
    meta_path: Path | None = None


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
