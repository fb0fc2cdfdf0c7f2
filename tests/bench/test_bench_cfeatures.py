"""The C feature extractor vs the NumPy one, and the whole scan -> traversability path in C.

One 124,668-point SemanticKITTI scan (frame 0), 64 x 128 grid, 29 features, one core:
  taskset -c 0 .venv/bin/python -m pytest tests/bench/test_bench_cfeatures.py --benchmark-only -q \
      -p no:randomly --benchmark-columns=min,median,iqr,rounds --benchmark-min-rounds=30 \
      --benchmark-timer=time.process_time   (CPU time: the figures to read on a shared machine)
The C calls go straight to the compiled entry points with preallocated buffers (no per-call
NumPy allocation), built with FLAGS_PARITY (-std=c99 -O2 -ffp-contract=off).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.readers import semantickitti
from travkan_codegen.verify.cffi_build import FLAGS_PARITY
from travkan_codegen.verify.feature_parity import build

DEFAULT_MODEL = Path(__file__).resolve().parents[2] / "train" / "default" / "travkan.pt"


@pytest.fixture(scope="module")
def frame0(kitti_root):
    path = kitti_root / "sequences" / "00" / "velodyne" / "000000.bin"
    return semantickitti.read(path), np.ascontiguousarray(np.fromfile(path, dtype="<f4").reshape(-1, 4))


def _model():
    """The committed default model when it has the 29 default features, else a seeded
    [29, 24, 2] TravKAN (G = 8): the spline C cost depends on the shape, not on the weights."""
    import torch

    from travkan_codegen.model.kan import TravKAN

    names = F.feature_names()
    if DEFAULT_MODEL.is_file():
        from travkan_codegen.model.checkpoint import load_checkpoint

        model = load_checkpoint(DEFAULT_MODEL)
        if list(model.feature_names) == names:
            return model, "train/default/travkan.pt"
    torch.manual_seed(0)
    return TravKAN(names, hidden=24, grid_size=8, seed=0), "seeded TravKAN [29, 24, 2] G=8 (untrained)"


@pytest.fixture(scope="module")
def cpath(frame0):
    import torch

    from travkan_codegen.emit.c import emit_c
    from travkan_codegen.ir.lowering import ir_from_model

    model, source = _model()
    if source.startswith("seeded"):
        _, X = F.compute_features(frame0[0])
        model.set_normalization(torch.from_numpy(X.astype(np.float32)))
    ir = ir_from_model(model)
    c = build("tkbench", PolarGrid(), None, ir, model_sources=emit_c(ir, "tkbm"),
              model_functions=("tkbm_f32_batch",))
    return c, source


def _info(benchmark, provenance, pts, c=None):
    benchmark.extra_info.update(provenance)
    benchmark.extra_info.update(n_points=int(pts.shape[0]), c_flags=" ".join(FLAGS_PARITY))
    if c is not None:
        benchmark.extra_info["workspace_bytes"] = c.workspace_bytes(pts.shape[0])


@pytest.mark.benchmark(group="features")
def test_bench_cfeatures_numpy_extractor(benchmark, frame0, provenance):
    scan, pts = frame0
    _info(benchmark, provenance, pts)
    ids, X = benchmark(F.compute_features, scan, PolarGrid(), F.DEFAULT_FEATURE_SET)
    assert X.shape == (ids.size, 29) and 3000 <= ids.size <= 3800


@pytest.mark.benchmark(group="features")
def test_bench_cfeatures_c_extractor(benchmark, frame0, cpath, provenance):
    scan, pts = frame0
    c, _ = cpath
    ffi, fn = c.ffi, c.lib.tkbench_features_f32
    n = pts.shape[0]
    need = c.workspace_bytes(n)
    ws = np.zeros(need // 8 + 1, dtype=np.uint64)
    feats = np.zeros((c.n_cells, c.dim))
    valid = np.zeros(c.n_cells, dtype=np.uint8)
    st = ffi.new("tkbench_features_scan_stats *")
    args = (ffi.from_buffer("float[]", pts), n, ffi.from_buffer(ws), need,
            ffi.from_buffer("double[]", feats), ffi.from_buffer("unsigned char[]", valid), st)
    _info(benchmark, provenance, pts, c)
    rc = benchmark(fn, *args)
    ids, X = F.compute_features(scan)
    assert rc == 0 and np.array_equal(np.flatnonzero(valid), ids)
    np.testing.assert_allclose(feats[ids], X, rtol=1e-6, atol=1e-12)
    benchmark.extra_info["valid_cells"] = int(st.n_valid_cells)


@pytest.mark.benchmark(group="features")
def test_bench_cfeatures_c_scan_to_traversability(benchmark, frame0, cpath, provenance):
    """Points -> features -> the model's spline C (f32) -> P(traversable) per cell, in C."""
    _, pts = frame0
    c, source = cpath
    ffi, fn = c.ffi, c.lib.tkbench_features_classify_scan
    n = pts.shape[0]
    need = c.workspace_bytes(n, classify=True)
    ws = np.zeros(need // 8 + 1, dtype=np.uint64)
    prob = np.zeros(c.n_cells, dtype=np.float32)
    valid = np.zeros(c.n_cells, dtype=np.uint8)
    st = ffi.new("tkbench_features_scan_stats *")
    args = (ffi.from_buffer("float[]", pts), n, ffi.from_buffer(ws), need, ffi.addressof(c.lib, "tkbm_f32_batch"),
            ffi.from_buffer("float[]", prob), ffi.from_buffer("unsigned char[]", valid), st)
    _info(benchmark, provenance, pts, c)
    benchmark.extra_info.update(model=source, classify_workspace_bytes=need)
    rc = benchmark(fn, *args)
    assert rc >= 0 and valid.sum() == st.n_valid_cells > 3000
    assert np.all((prob >= 0) & (prob <= 1)) and not prob[valid == 0].any()
