"""SemanticKITTI: ``sequences/SS/velodyne/NNNNNN.bin`` (float32 x, y, z, remission) and
``sequences/SS/labels/NNNNNN.label`` (uint32; semantic id = low 16 bits, instance = high 16)."""

from __future__ import annotations

from pathlib import Path

from ...errors import InputError
from ..scan import Scan
from .binary import finite_scan, read_labels, read_records
from .scanfile import ScanFile, sequence_dirs

DATASET = "semantickitti"
N_FIELDS = 4
LAYOUT = "float32 x, y, z, remission"
SCALES = (1.0, 1.0)  # full scale of remission (0..1); no reflectivity channel


def read(path: Path, label_path: Path | None = None, frame_id: str = "") -> Scan:
    """One scan; labels (if given) are masked to the semantic id."""
    return read_kitti_layout(path, label_path, frame_id, N_FIELDS, LAYOUT, reflectivity_column=None, scales=SCALES)


def read_kitti_layout(
    path: Path, label_path: Path | None, frame_id: str, n_fields: int, layout: str, reflectivity_column: int | None,
    scales: tuple[float, float],
) -> Scan:
    """The KITTI record layout with ``n_fields`` float32 columns (shared with the 5-channel reader)."""
    path = Path(path)
    points = read_records(path, n_fields, layout)
    labels = None
    if label_path is not None:
        labels = read_labels(Path(label_path), "<u4", points.shape[0], path) & 0xFFFF
    channels = (3,) if reflectivity_column is None else (3, reflectivity_column)
    columns = [points[:, i] for i in (0, 1, 2, *channels)]
    return finite_scan(columns, path, frame_id or path.stem, labels=labels, scales=scales)


def list_files(root: Path, sequences: list[str] | None, dataset: str = DATASET) -> list[ScanFile]:
    """Every ``velodyne/*.bin`` of the chosen sequences, sorted; labels where a ``labels`` folder exists.

    A sequence without a ``labels`` folder (the test split) yields unlabelled scans; a
    ``labels`` folder that lacks one scan's file is an error, not a silent gap.
    """
    root = Path(root)
    files: list[ScanFile] = []
    for seq in sequence_dirs(root / "sequences", sequences):
        velodyne = seq / "velodyne"
        if not velodyne.is_dir():
            raise InputError(f"{velodyne}: missing folder")
        label_dir = seq / "labels"
        scans = sorted(velodyne.glob("*.bin"))
        if not scans:
            raise InputError(f"{velodyne}: no .bin scans")
        for scan in scans:
            label = None
            if label_dir.is_dir():
                label = label_dir / f"{scan.stem}.label"
                if not label.is_file():
                    raise InputError(f"{label}: label file missing for {scan}")
            files.append(ScanFile(dataset, scan, f"{seq.name}/{scan.stem}", label_path=label))
    return files
