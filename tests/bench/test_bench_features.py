"""Feature extraction speed: one 124k-point SemanticKITTI scan (frame 0) -> 29 features, one core.

Run: taskset -c 0 .venv/bin/python -m pytest tests/bench/test_bench_features.py --benchmark-only -q
"""

from __future__ import annotations

import pytest

from travkan_codegen.data.features import compute_features
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.readers import read_scan


@pytest.fixture(scope="module")
def frame0(kitti_root):
    seq = kitti_root / "sequences" / "00"
    return read_scan("semantickitti", seq / "velodyne" / "000000.bin", seq / "labels" / "000000.label")


@pytest.mark.benchmark(group="features")
def test_bench_features_kitti_frame0_29(benchmark, frame0):
    grid = PolarGrid()
    cells, X = benchmark(compute_features, frame0, grid, "geom+remission")
    assert X.shape == (cells.shape[0], 29) and 3000 <= cells.shape[0] <= 3800


@pytest.mark.benchmark(group="features")
def test_bench_binning_kitti_frame0(benchmark, frame0):
    binning = benchmark(PolarGrid().bin, frame0.xyz)
    assert 3000 <= binning.n_cells <= 3800
