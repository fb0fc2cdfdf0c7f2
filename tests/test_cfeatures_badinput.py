"""Bad input to the C feature extractor: defined results, error codes, no overrun."""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.scan import Scan
from travkan_codegen.verify.feature_parity import build, compare

OK, WARN_NONFINITE, WARN_NO_VALID = 0, 1, 2
ERR_NULL, ERR_WORKSPACE, ERR_ALIGN, ERR_TOO_MANY = -1, -2, -3, -4


@pytest.fixture(scope="module")
def c():
    return build("tkbad", PolarGrid(), F.DEFAULT_FEATURE_SET)


def ground_patch(n: int = 4000, seed: int = 0) -> np.ndarray:
    """float32 [n, 4] points on a sloped, noisy ground patch 4..12 m ahead (+-0.5 rad)."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(4.0, 12.0, n)
    a = rng.uniform(-0.5, 0.5, n)
    z = -1.73 + 0.03 * r * np.cos(a) + 0.02 * rng.standard_normal(n)
    return np.stack([r * np.cos(a), r * np.sin(a), z, rng.uniform(0, 1, n)], axis=1).astype(np.float32)


def as_scan(pts: np.ndarray) -> Scan:
    w = pts.astype(np.float64)
    return Scan(xyz=np.ascontiguousarray(w[:, :3]), remission=np.ascontiguousarray(w[:, 3]))


def assert_empty_result(r):
    assert not r.valid.any()
    np.testing.assert_array_equal(r.features, 0.0)


def test_cfeatures_zero_points(c):
    r = c.features(np.empty((0, 4), dtype=np.float32))
    assert r.rc == WARN_NO_VALID
    assert_empty_result(r)
    assert r.stats["n_points"] == r.stats["n_binned"] == r.stats["n_valid_cells"] == 0
    np.testing.assert_array_equal(r.stats["scene_normal"], [0.0, 0.0, 1.0])
    # a NULL point pointer is fine with zero points
    st = c.ffi.new("tkbad_features_scan_stats *")
    ws = np.zeros(c.workspace_bytes(0) // 8 + 1, dtype=np.uint64)
    feats = np.ones((c.n_cells, c.dim))
    valid = np.ones(c.n_cells, dtype=np.uint8)
    rc = c.lib.tkbad_features_f32(c.ffi.NULL, 0, c.ffi.from_buffer(ws), ws.nbytes,
                                  c.ffi.from_buffer("double[]", feats), c.ffi.from_buffer("unsigned char[]", valid), st)
    assert rc == WARN_NO_VALID and not valid.any() and not feats.any()


def test_cfeatures_all_points_outside_the_grid(c):
    """rho <= 3 m, rho >= 40 m, and exactly on both strict bounds: nothing is binned."""
    rng = np.random.default_rng(1)
    a = rng.uniform(-np.pi, np.pi, 300)
    r = np.concatenate([rng.uniform(0.0, 3.0, 100), rng.uniform(40.0, 90.0, 100), np.full(50, 3.0), np.full(50, 40.0)])
    pts = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(300), np.full(300, 0.5)], axis=1)
    pts[-100:, 0], pts[-100:, 1] = r[-100:], 0.0  # exactly 3.0 / 40.0 after rounding too
    res = c.features(pts.astype(np.float32))
    assert res.rc == WARN_NO_VALID
    assert_empty_result(res)
    assert res.stats["n_outside"] == 300 and res.stats["n_binned"] == 0
    assert F.compute_features(as_scan(pts.astype(np.float32)))[0].size == 0


def test_cfeatures_nonfinite_points_are_skipped_and_counted(c):
    pts = ground_patch()
    bad = pts.copy()
    bad[::97, 0] = np.nan
    bad[5::101, 2] = np.inf
    bad[7::103, 1] = -np.inf
    bad[9::89, 3] = np.nan  # remission too: the readers drop such points
    n_bad = int((~np.isfinite(bad).all(axis=1)).sum())
    assert n_bad > 100
    r = c.features(bad)
    assert r.rc & WARN_NONFINITE and r.rc >= 0
    assert r.stats["n_nonfinite"] == n_bad
    assert r.stats["n_binned"] + r.stats["n_outside"] + n_bad == pts.shape[0]
    # identical to the extractor on the finite points only
    clean = c.features(np.ascontiguousarray(bad[np.isfinite(bad).all(axis=1)]))
    assert clean.rc == OK
    np.testing.assert_array_equal(r.valid, clean.valid)
    np.testing.assert_array_equal(r.features, clean.features)
    assert np.isfinite(r.features).all()


def test_cfeatures_nonfinite_everywhere(c):
    pts = np.full((50, 4), np.nan, dtype=np.float32)
    r = c.features(pts)
    assert r.rc == WARN_NONFINITE | WARN_NO_VALID
    assert r.stats["n_nonfinite"] == 50
    assert_empty_result(r)


@pytest.mark.parametrize("short_by", [1, 8, 4096])
def test_cfeatures_workspace_too_small_is_refused(c, short_by):
    pts = ground_patch(1000)
    need = c.workspace_bytes(pts.shape[0])
    r = c.features(pts, ws_bytes=need - short_by)  # the harness checks the guard words beyond
    assert r.rc == ERR_WORKSPACE
    assert_empty_result(r)
    ok = c.features(pts, ws_bytes=need)
    assert ok.rc == OK and ok.valid.any()


def test_cfeatures_workspace_macro_figure(c):
    """The stated figure: 130k points on the 64 x 128 grid (docs/c-features.md)."""
    assert c.workspace_bytes(130_000) == 812_776 == (8193 * 4 + 130_000 * 6 + 7) // 8 * 8
    assert c.workspace_bytes(130_000, classify=True) == 812_776 + 64 * ((29 + 2) * 8 + 8) == 829_160


def test_cfeatures_null_and_misaligned_workspace(c):
    pts = ground_patch(500)
    need = c.workspace_bytes(pts.shape[0])
    ws = np.zeros(need // 8 + 2, dtype=np.uint64)
    feats = np.ones((c.n_cells, c.dim))
    valid = np.ones(c.n_cells, dtype=np.uint8)
    ffi, lib = c.ffi, c.lib
    P = ffi.from_buffer("float[]", pts)
    Fb, V = ffi.from_buffer("double[]", feats), ffi.from_buffer("unsigned char[]", valid)
    assert lib.tkbad_features_f32(P, 500, ffi.NULL, need, Fb, V, ffi.NULL) == ERR_NULL
    assert not feats.any() and not valid.any()
    misaligned = ffi.cast("char *", ffi.from_buffer(ws)) + 4
    assert lib.tkbad_features_f32(P, 500, misaligned, need, Fb, V, ffi.NULL) == ERR_ALIGN
    assert lib.tkbad_features_f32(ffi.NULL, 500, ffi.from_buffer(ws), need, Fb, V, ffi.NULL) == ERR_NULL
    assert lib.tkbad_features_f32(P, 500, ffi.from_buffer(ws), need, ffi.NULL, V, ffi.NULL) == ERR_NULL
    # more points than uint32 indices allow: refused before any point is read
    assert lib.tkbad_features_f32(P, 2**32, ffi.from_buffer(ws), need, Fb, V, ffi.NULL) == ERR_TOO_MANY
    assert not ws.any()


def test_cfeatures_classify_bad_input(c):
    """No model pointer / small workspace: error code, probabilities 0, nothing valid."""
    pts = ground_patch(500)
    ffi, lib = c.ffi, c.lib
    need = c.workspace_bytes(500, classify=True)
    ws = np.zeros(need // 8 + 1, dtype=np.uint64)
    prob = np.full(c.n_cells, 9.0, dtype=np.float32)
    valid = np.ones(c.n_cells, dtype=np.uint8)
    args = (ffi.from_buffer("float[]", pts), 500, ffi.from_buffer(ws))
    out = (ffi.from_buffer("float[]", prob), ffi.from_buffer("unsigned char[]", valid), ffi.NULL)
    assert lib.tkbad_features_classify_scan(*args, need, ffi.NULL, *out) == ERR_NULL
    assert not prob.any() and not valid.any()
    prob[:] = 9.0
    fake = ffi.cast("tkbad_features_model_f32_fn", 1)  # never called: the workspace check comes first
    assert lib.tkbad_features_classify_scan(*args, need - 1, fake, *out) == ERR_WORKSPACE
    assert not prob.any() and not valid.any()


def test_cfeatures_degenerate_cells_are_defined(c):
    """Cells of identical points, collinear points and exactly min_points-1 points."""
    base = ground_patch(3000, seed=4)
    extra = []
    extra += [[30.0, 0.3, -1.7, 0.5]] * 6  # 6 identical points: zero covariance
    extra += [[25.0 + 0.01 * k, -3.0, -1.5, 0.1] for k in range(8)]  # collinear along x
    extra += [[-25.0, -3.0, -1.5 + 0.01 * k, 0.1] for k in range(8)]  # a vertical line (a pole)
    extra += [[0.0, -25.0 - 0.01 * k, -1.5, 0.1] for k in range(3)]  # 3 points: invalid cell
    pts = np.concatenate([base, np.array(extra, dtype=np.float32)])
    r32, r = c.features(pts), c.features(pts.astype(np.float64))  # the float32 path, the exact one
    assert r.rc == r32.rc == OK
    assert np.isfinite(r.features).all() and np.isfinite(r32.features).all()
    np.testing.assert_array_equal(r32.valid, r.valid)
    ids, X = F.compute_features(as_scan(pts))
    np.testing.assert_array_equal(r.cell_ids(), ids)
    # repeated eigenvalues: Jacobi keeps axis order on ties, as LAPACK does for these exact cases
    assert compare(r.features[ids], X, 1e-6, 1e-12)["n_fail"] == 0
    grid = PolarGrid()
    for q in ([25.03, -3.0, -1.5], [-25.0, -3.0, -1.5]):
        assert r.valid[int(grid.cell_of(np.array([q]))[0])]
    cell_same = int(grid.cell_of(np.array([[30.0, 0.3, -1.7]]))[0])
    assert r.valid[cell_same]
    # zero covariance: every eigenvalue clamps to 1e-16, so the shape features are those of a sphere
    names = F.feature_names()
    for row in (r.features[cell_same], r32.features[cell_same]):
        assert row[names.index("sum_of_eigenvalues")] == pytest.approx(np.log(3e-16 + 1e-4))
        assert row[names.index("z_var")] == 0.0 and row[names.index("goodness_of_fit")] == pytest.approx(np.log(1e-4))
