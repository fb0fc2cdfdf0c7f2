"""The C feature extractor vs the NumPy one, and the whole scan -> traversability path in C.

One 124,668-point SemanticKITTI scan (frame 0), 64 x 128 grid, 29 features, one core, all in one run
(group "features", so the ratios come from the same conditions):
  taskset -c 0 .venv/bin/python -m pytest tests/bench/test_bench_cfeatures.py --benchmark-only -q \
      -p no:randomly --benchmark-columns=min,median,iqr,rounds --benchmark-min-rounds=30 \
      --benchmark-timer=time.process_time   (CPU time: the figures to read on a shared machine)
The C calls go straight to the compiled entry points with preallocated buffers (no per-call
NumPy allocation), built with FLAGS_PARITY (-std=c99 -O2 -ffp-contract=off).  The models are the
packaged default ones (train/default: model.pt as the spline C, lite.json as the Lite C).
"""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.readers import semantickitti
from travkan_codegen.emit.c import emit_c
from travkan_codegen.emit.inputs import resolve
from travkan_codegen.verify.cffi_build import FLAGS_PARITY
from travkan_codegen.verify.feature_parity import build

MODELS = {"spline": "tkbs", "lite": "tkbl"}  # form -> C name of the default model's export


@pytest.fixture(scope="module")
def frame0(kitti_root):
    path = kitti_root / "sequences" / "00" / "velodyne" / "000000.bin"
    return semantickitti.read(path), np.ascontiguousarray(np.fromfile(path, dtype="<f4").reshape(-1, 4))


@pytest.fixture(scope="module")
def cpath():
    """The extractor (with the Lite's normalisation) and both default models' C in one module."""
    src = resolve(None, None, "both")
    irs = {"spline": src.spline_ir(), "lite": src.lite_ir()}
    sources = {k: v for form, name in MODELS.items() for k, v in emit_c(irs[form], name).items()}
    return build("tkbench", PolarGrid(), None, irs["lite"], model_sources=sources,
                 model_functions=tuple(f"{name}_f32_batch" for name in MODELS.values()))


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


def _extractor_args(c, points: np.ndarray):
    """Preallocated buffers for NAME_features_f32 / _f64 (by the points' dtype) and the call's arguments."""
    ffi, n = c.ffi, points.shape[0]
    need = c.workspace_bytes(n)
    ws = np.zeros(need // 8 + 1, dtype=np.uint64)
    feats = np.zeros((c.n_cells, c.dim))
    valid = np.zeros(c.n_cells, dtype=np.uint8)
    kind = "float" if points.dtype == np.float32 else "double"
    args = (ffi.from_buffer(f"{kind}[]", points), n, ffi.from_buffer(ws), need, ffi.from_buffer("double[]", feats),
            ffi.from_buffer("unsigned char[]", valid), ffi.new("tkbench_features_scan_stats *"))
    return args, feats, valid


@pytest.mark.benchmark(group="features")
def test_bench_cfeatures_c_extractor(benchmark, frame0, cpath, provenance):
    """The single-precision path (float32 throughout), what classify_scan and a Cortex-M run."""
    scan, pts = frame0
    args, feats, valid = _extractor_args(cpath, pts)
    _info(benchmark, provenance, pts, cpath)
    rc = benchmark(cpath.lib.tkbench_features_f32, *args)
    ids, X = F.compute_features(scan)
    assert rc == 0 and np.array_equal(np.flatnonzero(valid), ids)
    assert np.abs(feats[ids] - X).max() < 0.1  # F32_BOUND's worst cells; tests/test_cfeatures_f32.py checks it
    benchmark.extra_info["valid_cells"] = int(args[-1].n_valid_cells)


@pytest.mark.benchmark(group="features")
def test_bench_cfeatures_c_extractor_f64(benchmark, frame0, cpath, provenance):
    """The float64 path, features.py's operations (the parity reference)."""
    scan, pts = frame0
    wide = np.ascontiguousarray(pts.astype(np.float64))
    args, feats, valid = _extractor_args(cpath, wide)
    _info(benchmark, provenance, pts, cpath)
    rc = benchmark(cpath.lib.tkbench_features_f64, *args)
    ids, X = F.compute_features(scan)
    assert rc == 0 and np.array_equal(np.flatnonzero(valid), ids)
    np.testing.assert_allclose(feats[ids], X, rtol=1e-6, atol=1e-12)


def _scan_to_traversability(benchmark, frame0, c, provenance, form: str):
    """Points -> features -> the default model's C (f32) -> P(traversable) per cell, in C."""
    _, pts = frame0
    ffi, fn = c.ffi, c.lib.tkbench_features_classify_scan
    n = pts.shape[0]
    need = c.workspace_bytes(n, classify=True)
    ws = np.zeros(need // 8 + 1, dtype=np.uint64)
    prob = np.zeros(c.n_cells, dtype=np.float32)
    valid = np.zeros(c.n_cells, dtype=np.uint8)
    st = ffi.new("tkbench_features_scan_stats *")
    args = (ffi.from_buffer("float[]", pts), n, ffi.from_buffer(ws), need, ffi.addressof(c.lib, f"{MODELS[form]}_f32_batch"),
            ffi.from_buffer("float[]", prob), ffi.from_buffer("unsigned char[]", valid), st)
    _info(benchmark, provenance, pts, c)
    benchmark.extra_info.update(model=f"default {form} (train/default)", classify_workspace_bytes=need)
    rc = benchmark(fn, *args)
    assert rc >= 0 and valid.sum() == st.n_valid_cells > 3000
    assert np.all((prob >= 0) & (prob <= 1)) and not prob[valid == 0].any()


@pytest.mark.benchmark(group="features")
def test_bench_cfeatures_c_scan_to_traversability(benchmark, frame0, cpath, provenance):
    """... with the exact spline C of the default model."""
    _scan_to_traversability(benchmark, frame0, cpath, provenance, "spline")


@pytest.mark.benchmark(group="features")
def test_bench_cfeatures_c_scan_to_traversability_lite(benchmark, frame0, cpath, provenance):
    """... with the default TravKAN-Lite C (what the firmware runs)."""
    _scan_to_traversability(benchmark, frame0, cpath, provenance, "lite")
