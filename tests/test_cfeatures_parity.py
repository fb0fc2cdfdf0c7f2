"""C feature extractor vs the NumPy reference (features.py) on real and simulated scans.

Same valid cells, every feature within 1e-6 relative (float64), float32 input points giving
the same results as their float64 widening, and the traversability of a generated KAN model
(emit/c.py) run from C agreeing with the NumPy model reference on the NumPy features.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from travkan_codegen import features as F
from travkan_codegen.features_parity import build, compare, precise_reference
from travkan_codegen.grid import PolarGrid
from travkan_codegen.readers import semantickitti
from travkan_codegen.scan import Scan

RTOL = 1e-6  # the contract (issue 7)
ATOL = 1e-12  # for values that are 0 in exact arithmetic (slopes, correlations of flat cells)


@pytest.fixture(scope="module")
def cdefault(tmp_path_factory):
    return build("tkpar", PolarGrid(), F.DEFAULT_FEATURE_SET, tmpdir=tmp_path_factory.mktemp("cfeat"))


def kitti_scan(root: Path, frame: int) -> tuple[Scan, np.ndarray]:
    path = root / "sequences" / "00" / "velodyne" / f"{frame:06d}.bin"
    return semantickitti.read(path), np.fromfile(path, dtype="<f4").reshape(-1, 4)


def assert_parity(c, scan: Scan, points: np.ndarray, feature_set: str, eigen: str = F.DEFAULT_EIGEN, grid=PolarGrid()):
    ids, X = F.compute_features(scan, grid, feature_set, eigen=eigen)
    r = c.features(points)
    assert r.rc >= 0
    np.testing.assert_array_equal(r.cell_ids(), ids)
    assert r.stats["n_valid_cells"] == ids.size > 0
    res = compare(r.features[ids], X, RTOL, ATOL)
    if res["n_fail"]:
        # LAPACK's eigh is accurate to ~eps*lambda_max only: recompute the cells that differ with a
        # 40-digit eigen-solve; C (Jacobi, relatively accurate) must match that exact reference.
        rows = res["fail_rows"]
        assert rows.size <= max(3, ids.size // 100), f"{rows.size} of {ids.size} cells differ"
        _, Xp, _ = precise_reference(F.compute_features, scan, grid, feature_set, eigen=eigen, rows=rows)
        res = compare(r.features[ids], Xp, RTOL, ATOL)
    names = F.feature_names(feature_set, eigen)
    worst = {n: float(v) for n, v in zip(names, res["max_rel"]) if v > RTOL}
    assert res["n_fail"] == 0, f"{res['n_fail']} values off; worst relative error by feature: {worst}"
    np.testing.assert_array_equal(r.features[~r.valid], 0.0)
    return r, ids, X


@pytest.mark.parametrize("frame", [0, 1, 2])
def test_cfeatures_kitti_parity_f64(cdefault, kitti_root, frame):
    scan, raw = kitti_scan(kitti_root, frame)
    r, _, _ = assert_parity(cdefault, scan, raw.astype(np.float64), F.DEFAULT_FEATURE_SET)
    assert r.stats["n_points"] == raw.shape[0] and r.stats["n_nonfinite"] == 0
    assert r.stats["n_binned"] + r.stats["n_outside"] == raw.shape[0]
    s_ref = F.scene_normal(scan.xyz)
    assert abs(abs(float(r.stats["scene_normal"] @ s_ref)) - 1.0) < 1e-12


def test_cfeatures_kitti_f32_input_equals_widened(cdefault, kitti_root):
    """float32 points are widened exactly, so the f32 entry point is bit-identical to f64."""
    _, raw = kitti_scan(kitti_root, 0)
    a = cdefault.features(raw)
    b = cdefault.features(raw.astype(np.float64))
    assert a.rc == b.rc == 0
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_array_equal(a.features, b.features)


def test_cfeatures_kitti_f32_features_bound(cdefault, kitti_root):
    """What the f32 model sees: C features rounded to float32 vs the float32 NumPy table."""
    scan, raw = kitti_scan(kitti_root, 1)
    ids, X = F.compute_features(scan)
    c32 = cdefault.features(raw).features[ids].astype(np.float32)
    rel = np.abs(c32.astype(np.float64) - X.astype(np.float32)) / np.maximum(np.abs(X), 1e-30)
    assert rel.max() <= 2.0**-23  # at most one float32 rounding step apart


@pytest.mark.parametrize("seed,index", [(3, 0), (11, 4)])
def test_cfeatures_simulated_hdl64_parity(cdefault, seed, index):
    from travkan_codegen.simulator import simulate_points, simulate_scan

    points, _ = simulate_points(seed, index, "hdl64")
    assert_parity(cdefault, simulate_scan(seed, index, "hdl64"), points, F.DEFAULT_FEATURE_SET)


def test_cfeatures_simulated_full_reference_convention(tmp_path):
    """36 features (reflectivity, 5 fields a point) under the reference eigenvalue convention."""
    from travkan_codegen.simulator import simulate_points, simulate_scan

    c = build("tkfull", PolarGrid(), F.feature_names("full", "reference"), tmpdir=tmp_path)
    assert c.stride == 5 and c.dim == 36
    points, _ = simulate_points(5, 1, "os128")
    assert points.shape[1] == 5
    assert_parity(c, simulate_scan(5, 1, "os128"), points, "full", "reference")


def test_cfeatures_other_grid_and_geom_set(tmp_path):
    """A different grid (baked constants) and the 22-feature set, on a synthetic cloud."""
    grid = PolarGrid(rings=16, sectors=32, r_min=2.0, r_max=30.0, min_points=6)
    c = build("tkgrid", grid, "geom", tmpdir=tmp_path)
    rng = np.random.default_rng(7)
    n = 20000
    r = rng.uniform(0.5, 35.0, n)
    a = rng.uniform(-np.pi, np.pi, n)
    xyz = np.stack([r * np.cos(a), r * np.sin(a), -1.7 + 0.05 * rng.standard_normal(n) + 0.02 * r], axis=1)
    rem = rng.uniform(0, 1, n)
    pts32 = np.concatenate([xyz, rem[:, None]], axis=1).astype(np.float32)
    wide = pts32.astype(np.float64)
    scan = Scan(xyz=np.ascontiguousarray(wide[:, :3]), remission=np.ascontiguousarray(wide[:, 3]))
    assert_parity(c, scan, pts32, "geom", grid=grid)


# -- the whole path: points -> features -> generated KAN -> P(traversable) ---------------------


@pytest.fixture(scope="module")
def kan_path(kitti_root, tmp_path_factory):
    """A TravKAN (seeded, normalised on frame 0's cells) lowered to the IR, emitted as C by the
    model emitter, and compiled with the features; classify_scan reaches it as a pointer."""
    import torch

    from travkan_codegen.emit.c import emit_c
    from travkan_codegen.ir import ir_from_model
    from travkan_codegen.kan import TravKAN

    names = F.feature_names()
    scan0, _ = kitti_scan(kitti_root, 0)
    _, X0 = F.compute_features(scan0)
    torch.manual_seed(0)
    model = TravKAN(names, hidden=6, grid_size=5, seed=1)
    model.set_normalization(torch.from_numpy(X0.astype(np.float32)))
    ir = ir_from_model(model)
    model_c = emit_c(ir, "tkm")
    c = build("tkcls", PolarGrid(), None, ir, model_sources=model_c,
              model_functions=("tkm_f32_batch", "tkm_f64_batch"), tmpdir=tmp_path_factory.mktemp("ckan"))
    return c, ir


@pytest.mark.parametrize("frame", [1, 2])
def test_cfeatures_classify_scan_matches_numpy_model(kan_path, kitti_root, frame):
    from travkan_codegen.emit.reference import forward

    c, ir = kan_path
    scan, raw = kitti_scan(kitti_root, frame)
    ids, X = F.compute_features(scan)
    logits, _ = forward(ir, X.astype(np.float32))
    margin = logits[:, 1] - logits[:, 0]
    p_ref = 1.0 / (1.0 + np.exp(-margin))

    rc, prob, valid, st = c.classify(raw, "tkm_f32_batch")
    assert rc >= 0 and st["n_valid_cells"] == ids.size
    np.testing.assert_array_equal(np.flatnonzero(valid), ids)
    np.testing.assert_array_equal(prob[~valid], 0.0)
    decided = np.abs(margin) > 1e-3  # near ties may go either way in float32
    assert decided.mean() > 0.95
    np.testing.assert_array_equal((prob[ids] > 0.5)[decided], (margin > 0)[decided])
    assert np.abs(prob[ids] - p_ref).max() < 1e-4

    rc64, prob64, valid64, _ = c.classify(raw.astype(np.float64), "tkm_f64_batch")
    assert rc64 >= 0
    np.testing.assert_array_equal(valid64, valid)
    # f64: C features (1e-6 of NumPy's) through the f64 model, against the same model on NumPy's features
    logits64, _ = forward(ir, X)
    p64 = 1.0 / (1.0 + np.exp(logits64[:, 0] - logits64[:, 1]))
    assert np.abs(prob64[ids] - p64).max() < 1e-6
