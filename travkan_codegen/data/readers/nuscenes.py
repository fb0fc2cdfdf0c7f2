"""nuScenes-lidarseg: ``samples/LIDAR_TOP/*.pcd.bin`` (float32 x, y, z, intensity 0..255, ring)
and ``lidarseg/<version>/<token>_lidarseg.bin`` (uint8 class per point).

Labels are paired with scans through the devkit tables ``<version>/lidarseg.json`` and
``<version>/sample_data.json`` where present, else by a sidecar named after the scan
(``<scan name>_lidarseg.bin`` in any ``lidarseg/*`` folder); a scan with neither is unlabelled.
"""

from __future__ import annotations

import json
from pathlib import Path

from ...errors import InputError, param
from ..scan import Scan
from .binary import finite_scan, read_labels, read_records
from .scanfile import ScanFile

DATASET = "nuscenes"
N_FIELDS = 5
LAYOUT = "float32 x, y, z, intensity, ring"
SUFFIX = ".pcd.bin"
SCALES = (255.0, 1.0)  # intensity 0..255; no reflectivity channel


def read(path: Path, label_path: Path | None = None, frame_id: str = "") -> Scan:
    """One sweep; ``ring`` is kept in ``meta`` (not a Scan channel)."""
    path = Path(path)
    points = read_records(path, N_FIELDS, LAYOUT)
    labels = read_labels(Path(label_path), "u1", points.shape[0], path) if label_path is not None else None
    name = path.name[: -len(SUFFIX)] if path.name.endswith(SUFFIX) else path.stem
    return finite_scan([points[:, i] for i in range(4)], path, frame_id or name, labels=labels, label_scheme=DATASET,
                       scales=SCALES)


def _table_pairs(root: Path) -> dict[str, Path]:
    """scan path (relative to root) -> lidarseg file, from every ``v1.0-*`` devkit table set."""
    pairs: dict[str, Path] = {}
    for version in sorted(root.glob("v1.0-*")):
        seg_table, data_table = version / "lidarseg.json", version / "sample_data.json"
        if not (seg_table.is_file() and data_table.is_file()):
            continue
        try:
            segs = json.loads(seg_table.read_text())
            data = {d["token"]: d["filename"] for d in json.loads(data_table.read_text())}
            for seg in segs:
                pairs[data[seg["sample_data_token"]]] = root / seg["filename"]
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(f"{version}: unreadable nuScenes lidarseg tables ({exc})") from None
    return pairs


def list_files(root: Path, sequences: list[str] | None) -> list[ScanFile]:
    """Every ``samples/LIDAR_TOP/*.pcd.bin``, sorted (nuScenes has no sequence folders)."""
    root = Path(root)
    if sequences:
        raise InputError(f"{param('sequences')}: nuScenes has no sequence folders; leave it out")
    lidar = root / "samples" / "LIDAR_TOP"
    if not lidar.is_dir():
        raise InputError(f"{lidar}: missing folder")
    scans = sorted(lidar.glob(f"*{SUFFIX}"))
    if not scans:
        raise InputError(f"{lidar}: no {SUFFIX} scans")
    pairs = _table_pairs(root)
    sidecars = {p.name: p for p in sorted(root.glob("lidarseg/*/*_lidarseg.bin"))}
    files = []
    for scan in scans:
        name = scan.name[: -len(SUFFIX)]
        label = pairs.get(scan.relative_to(root).as_posix()) or sidecars.get(f"{name}_lidarseg.bin")
        files.append(ScanFile(DATASET, scan, name, label_path=label))
    return files
