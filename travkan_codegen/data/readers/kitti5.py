"""KITTI-like 5-channel layout for data with calibrated reflectivity (EastPark-style):
``sequences/SS/velodyne/NNNNNN.bin`` as float32 x, y, z, remission, reflectivity, with
SemanticKITTI ``.label`` files. The simulator's ``os128`` sensor writes this layout."""

from __future__ import annotations

from pathlib import Path

from ..scan import Scan
from . import semantickitti
from .scanfile import ScanFile

DATASET = "kitti5"
N_FIELDS = 5
LAYOUT = "float32 x, y, z, remission, reflectivity"
SCALES = (1.0, 255.0)  # remission 0..1 (KITTI), calibrated reflectivity 0..255 (Ouster-like)


def read(path: Path, label_path: Path | None = None, frame_id: str = "") -> Scan:
    return semantickitti.read_kitti_layout(path, label_path, frame_id, N_FIELDS, LAYOUT, reflectivity_column=4,
                                            scales=SCALES)


def list_files(root: Path, sequences: list[str] | None) -> list[ScanFile]:
    return semantickitti.list_files(root, sequences, dataset=DATASET)
