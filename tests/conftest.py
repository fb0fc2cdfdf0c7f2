"""Shared fixtures: where the real scans live, and single-threaded numerics."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

REPO = Path(__file__).resolve().parents[1]


def shared_data_dir() -> Path:
    """../shared/data beside the checkout, or $TRAVKAN_SHARED_DATA."""
    return Path(os.environ.get("TRAVKAN_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    root = shared_data_dir()
    if not root.is_dir():
        pytest.skip(f"real scans not available: {root} is absent (fresh machine); simulated data covers this path")
    return root


@pytest.fixture(scope="session")
def kitti_root(shared_data: Path) -> Path:
    root = shared_data / "semantickitti"
    if not (root / "sequences" / "00" / "velodyne").is_dir():
        pytest.skip(f"SemanticKITTI frames not available under {root}")
    return root
