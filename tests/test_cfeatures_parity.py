"""C feature extractor vs the NumPy reference (features.py) on real and simulated scans.

The float64 path: same valid cells, every feature within 1e-6 relative; and the traversability of
a generated KAN model (emit/c.py) run from C, in both precisions, agreeing with the NumPy model
reference on the NumPy features.  (The float32 path against the float64 one:
tests/test_cfeatures_f32.py.)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.readers import semantickitti
from travkan_codegen.data.scan import Scan
from travkan_codegen.emit.features import cell_conditioning, f32_tolerance
from travkan_codegen.verify.feature_parity import build, compare, precise_reference

RTOL = 1e-6  # the C extractor's contract with features.py (docs/c-features.md)
ATOL = 1e-12  # for values that are 0 in exact arithmetic (slopes, correlations of flat cells)


@pytest.fixture(scope="module")
def cdefault():
    return build("tkpar", PolarGrid(), F.DEFAULT_FEATURE_SET)


def kitti_scan(root: Path, frame: int) -> tuple[Scan, np.ndarray]:
    path = root / "sequences" / "00" / "velodyne" / f"{frame:06d}.bin"
    return semantickitti.read(path), np.fromfile(path, dtype="<f4").reshape(-1, 4)


def assert_parity(c, scan: Scan, points: np.ndarray, feature_set: str, eigen: str = F.DEFAULT_EIGEN, grid=PolarGrid()):
    """The float64 path (points widened to double) against features.py."""
    ids, X = F.compute_features(scan, grid, feature_set, eigen=eigen)
    r = c.features(np.asarray(points, dtype=np.float64))
    assert r.rc >= 0
    np.testing.assert_array_equal(r.cell_ids(), ids)
    assert r.stats["n_valid_cells"] == ids.size > 0
    res = compare(r.features[ids], X, RTOL, ATOL)
    if res["n_fail"]:
        # LAPACK's eigh is accurate to ~eps*lambda_max only: recompute the cells that differ with a
        # 40-digit eigen-solve; C (Jacobi, relatively accurate) must match that exact reference.
        rows = res["fail_rows"]
        assert rows.size <= max(3, ids.size // 20), f"{rows.size} of {ids.size} cells differ"
        _, Xp, info = precise_reference(F.compute_features, scan, grid, feature_set, eigen=eigen, rows=rows)
        # Features that scale with lambda_1 (omnivariance; the reference ratios divide by it) are
        # fixed by the float64 covariance only to ~eps*lambda_3 in lambda_1: condition number
        # kappa = lambda_3 / lambda_1, so they get 64*eps*kappa on top of 1e-6.
        names = F.feature_names(feature_set, eigen)
        w = info["eigenvalues"]
        kappa = w[:, 2] / np.maximum(w[:, 0], F.EIG_FLOOR)
        lam1 = ["omnivariance"] if eigen == "textbook" else ["linearity", "planarity", "sphericity", "anisotropy", "omnivariance"]
        cols = [names.index(n + ("_ref" if eigen == "reference" else "")) for n in lam1]
        rtol = np.full(X.shape, RTOL)
        rtol[:, cols] += (64 * np.finfo(float).eps * kappa)[:, None]
        res = compare(r.features[ids], Xp, rtol, ATOL)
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


def test_cfeatures_kitti_f32_features_bound(cdefault, kitti_root):
    """The float64 path's features rounded to float32 vs the float32 NumPy table (the single-precision
    path's own bound is tests/test_cfeatures_f32.py's)."""
    scan, raw = kitti_scan(kitti_root, 1)
    ids, X = F.compute_features(scan)
    c32 = cdefault.features(raw.astype(np.float64)).features[ids].astype(np.float32)
    rel = np.abs(c32.astype(np.float64) - X.astype(np.float32)) / np.maximum(np.abs(X), 1e-30)
    assert rel.max() <= 2.0**-23  # at most one float32 rounding step apart


@pytest.mark.parametrize("seed,index", [(3, 0), (11, 4)])
def test_cfeatures_simulated_hdl64_parity(cdefault, seed, index):
    from travkan_codegen.sim.lidar import simulate_points, simulate_scan

    points, _ = simulate_points(seed, index, "hdl64")
    assert_parity(cdefault, simulate_scan(seed, index, "hdl64"), points, F.DEFAULT_FEATURE_SET)


def test_cfeatures_simulated_full_reference_convention():
    """36 features (reflectivity, 5 fields a point) under the reference eigenvalue convention."""
    from travkan_codegen.sim.lidar import simulate_points, simulate_scan

    c = build("tkfull", PolarGrid(), F.feature_names("full", "reference"))
    assert c.stride == 5 and c.dim == 36
    points, _ = simulate_points(5, 1, "os128")
    assert points.shape[1] == 5
    assert_parity(c, simulate_scan(5, 1, "os128"), points, "full", "reference")


def test_cfeatures_other_grid_and_geom_set():
    """A different grid (baked constants) and the 22-feature set, on a synthetic cloud."""
    grid = PolarGrid(rings=16, sectors=32, r_min=2.0, r_max=30.0, min_points=6)
    c = build("tkgrid", grid, "geom")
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
def kan_path(kitti_root):
    """A TravKAN (seeded, normalised on frame 0's cells) lowered to the IR, emitted as C by the
    model emitter, and compiled with the features; classify_scan reaches it as a pointer. Untrained,
    its grid spans few cells of the frames, so it decides the cells outside its domain too (policy
    "decide"; the default "unknown" is test_cfeatures_f32's on the default Lite)."""
    import torch

    from travkan_codegen.emit.c import emit_c
    from travkan_codegen.ir.lowering import ir_from_model
    from travkan_codegen.model.kan import TravKAN

    names = F.feature_names()
    scan0, _ = kitti_scan(kitti_root, 0)
    _, X0 = F.compute_features(scan0)
    torch.manual_seed(0)
    model = TravKAN(names, hidden=6, grid_size=5, seed=1)
    model.set_normalization(torch.from_numpy(X0.astype(np.float32)))
    ir = ir_from_model(model)
    model_c = emit_c(ir, "tkm")
    c = build("tkcls", PolarGrid(), None, ir, model_sources=model_c,
              model_functions=("tkm_f32_batch", "tkm_f64_batch"), defines=("TKCLS_FEATURES_OOD_UNKNOWN=0",))
    return c, ir


@pytest.mark.parametrize("frame", [1, 2])
def test_cfeatures_classify_scan_matches_numpy_model(kan_path, kitti_root, frame):
    from travkan_codegen.ir.reference import FLAG_OUT_OF_DOMAIN, forward

    c, ir = kan_path
    scan, raw = kitti_scan(kitti_root, frame)
    ids, X = F.compute_features(scan)
    logits, _ = forward(ir, X.astype(np.float32))
    _, flags = forward(ir, X)
    margin = logits[:, 1] - logits[:, 0]
    p_ref = 1.0 / (1.0 + np.exp(-margin))

    rc, prob, valid, st = c.classify(raw, "tkm_f32_batch")
    assert rc >= 0 and st["n_valid_cells"] == ids.size
    np.testing.assert_array_equal(np.flatnonzero(valid), ids)
    np.testing.assert_array_equal(prob[~valid], 0.0)
    decided = np.abs(margin) > 1e-3  # near ties may go either way in float32
    assert decided.mean() > 0.95
    np.testing.assert_array_equal((prob[ids] > 0.5)[decided], (margin > 0)[decided])
    # the float32 path's probabilities: those of the model on its own features (chunking, the model
    # call and the inline e^x), and near NumPy's on all but the ill-conditioned cells (F32_BOUND)
    own, own_flags = forward(ir, c.features(raw).features[ids].astype(np.float32))
    assert st["n_out_of_domain"] == ((own_flags & FLAG_OUT_OF_DOMAIN) != 0).sum() > 0  # counted, by the model's test
    np.testing.assert_allclose(prob[ids], 1.0 / (1.0 + np.exp(own[:, 0] - own[:, 1])), rtol=0, atol=2e-6)
    assert np.quantile(np.abs(prob[ids] - p_ref), 0.999) < 1e-4 and np.abs(prob[ids] - p_ref).max() < 1e-3

    rc64, prob64, valid64, st64 = c.classify(raw.astype(np.float64), "tkm_f64_batch")
    assert rc64 >= 0 and st64["n_out_of_domain"] == ((flags & FLAG_OUT_OF_DOMAIN) != 0).sum()
    np.testing.assert_array_equal(valid64, valid)
    # f64: C features (1e-6 of NumPy's) through the f64 model, against the same model on NumPy's features
    logits64, _ = forward(ir, X)
    p64 = 1.0 / (1.0 + np.exp(logits64[:, 0] - logits64[:, 1]))
    assert np.abs(prob64[ids] - p64).max() < 1e-6


def _libm_cell(grid: PolarGrid, x: float, y: float) -> int:
    """grid.py's binning rule, point by point with the C library's sqrt/atan2 (math module)."""
    rho = math.sqrt(x * x + y * y)
    if not grid.r_min < rho < grid.r_max:
        return -1
    ring = min(int(math.floor((rho - grid.r_min) / grid.dr)), grid.rings - 1)
    phi = math.atan2(y, x)
    phi = phi + 2.0 * math.pi if phi < 0.0 else phi
    return (int(math.floor(phi / grid.dtheta)) % grid.sectors) * grid.rings + ring


def test_cfeatures_binning_matches_grid_on_cell_boundaries(cdefault):
    """Points on, and 1-4 ulp around, every sector and ring boundary, on the axes and on the
    range bounds: the fast ring/sector path (polynomial atan2, 1/dr) bins as grid.cell_of."""
    grid = PolarGrid()
    ang = np.arange(grid.sectors) * grid.dtheta
    rad = grid.r_min + np.arange(grid.rings + 1) * grid.dr
    A, R = np.meshgrid(ang, rad[::3])
    x, y = (R * np.cos(A)).ravel(), (R * np.sin(A)).ravel()
    pts = [np.stack([x, y], 1)]
    for k in (1, 2, 4):
        for sx in (-1, 1):
            for sy in (-1, 1):
                pts.append(np.stack([x + sx * k * np.spacing(x), y + sy * k * np.spacing(y)], 1))
    ring_pts = np.stack([np.repeat(rad, 3) * np.tile([1.0, 1.0 + 2**-52, 1.0 - 2**-52], rad.size), np.zeros(3 * rad.size)], 1)
    axes = np.array([[5.0, 0.0], [0.0, 5.0], [-5.0, 0.0], [0.0, -5.0], [-5.0, -0.0], [5.0, -0.0], [3.0, 0.0], [40.0, 0.0]])
    xy = np.concatenate(pts + [ring_pts, axes, ring_pts[:, ::-1]])
    xyz = np.concatenate([xy, np.full((xy.shape[0], 1), -1.7)], axis=1)
    points = np.concatenate([xyz, np.full((xy.shape[0], 1), 0.5)], axis=1)
    # within an ulp of a boundary the libm decides: C calls atan2 there, as math.atan2 does
    # (NumPy's SIMD arctan2 differs from glibc's by 1 ulp on ~9% of exact boundary angles)
    libm_rule = np.array([_libm_cell(grid, px, py) for px, py in xy])
    np.testing.assert_array_equal(cdefault.point_cells(points), libm_rule)
    # and on a real scan, point by point
    rng = np.random.default_rng(0)
    r, a = rng.uniform(0.0, 45.0, 200_000), rng.uniform(-np.pi, np.pi, 200_000)
    xyz = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(r)], 1)
    np.testing.assert_array_equal(cdefault.point_cells(np.concatenate([xyz, xyz[:, :1]], 1)), grid.cell_of(xyz))


def test_cfeatures_atan_polynomial_error_bound():
    """The bound that sizes the exact-recompute margin holds on a dense sample of [0, 1]."""
    from travkan_codegen.emit.features import ATAN_POLY_ERR, atan_poly, fit_atan_poly

    t = np.linspace(0.0, 1.0, 2_000_001)
    assert np.abs(atan_poly(t) - np.arctan(t)).max() < ATAN_POLY_ERR
    np.testing.assert_allclose(fit_atan_poly()[:3], [1.0, -1.0 / 3.0, 0.2], atol=1e-4)


def test_cfeatures_baked_normalisation_matches_model_reference(kan_path, kitti_root):
    """NAME_features_normalize_f64 is the model's own normalisation; -DNAME_CLASSIFY_NORMALIZE
    hands a prenormalised model the same z, so the probabilities agree with the raw path."""
    from travkan_codegen.emit.c import emit_c
    from travkan_codegen.ir.reference import normalize

    c, ir = kan_path
    scan, raw = kitti_scan(kitti_root, 2)
    _, X = F.compute_features(scan)
    z = np.ascontiguousarray(X.copy())
    c.lib.tkcls_features_normalize_f64(c.ffi.from_buffer("double[]", z, require_writable=True), z.shape[0])
    np.testing.assert_array_equal(z, normalize(ir.normalization, X)[0])

    wrapper = (Path(__file__).parent / "c" / "prenormalized_batch.c").read_text()
    c2 = build("tkcls", PolarGrid(), None, ir, model_sources={**emit_c(ir, "tkm"), "tkw.c": wrapper},
               model_functions=("tkw_f64_batch",),
               defines=("TKCLS_FEATURES_CLASSIFY_NORMALIZE", "TKCLS_FEATURES_OOD_UNKNOWN=0"))
    rc, prob, valid, st = c2.classify(raw.astype(np.float64), "tkw_f64_batch")
    rc_raw, prob_raw, valid_raw, st_raw = c.classify(raw.astype(np.float64), "tkm_f64_batch")
    assert rc >= 0 and rc_raw >= 0
    assert st["n_out_of_domain"] == st_raw["n_out_of_domain"] > 0  # the domain test on z as on raw features
    np.testing.assert_array_equal(valid, valid_raw)
    np.testing.assert_allclose(prob, prob_raw, rtol=0, atol=1e-14)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_cfeatures_points_beyond_the_bounds_are_skipped_as_features_py_drops_them(cdefault, dtype):
    """docs/features.md 2.4 in every implementation: a field at or beyond its bound (2^20 m, 2^20 full
    scales) or non-finite skips the point and counts it in n_nonfinite; just below the bound it is
    kept. The float64 path gives features.py's cells and counts on usable_points of the same scan and
    its values to 1e-6 on the cells without a kept near-bound point (ill-conditioned by design); the
    float32 path (float32 points) the same cells and counts, and values within F32_BOUND; all finite."""
    rng = np.random.default_rng(5)
    n = 8000
    r, a = rng.uniform(4.0, 12.0, n), rng.uniform(-0.6, 0.6, n)
    pts = np.stack([r * np.cos(a), r * np.sin(a), -1.7 + 0.05 * rng.standard_normal(n), rng.uniform(0, 1, n)], 1)
    below = float(np.nextafter(np.float32(2.0**20), np.float32(0)))
    pts[0::97, 2] = 2.0**20  # at the bound: skipped
    pts[1::97, 2] = -below  # just inside: kept
    pts[2::97, 3] = 2.0**20  # the remission at its bound (full scale 1): skipped
    pts[3::97, 3] = below
    pts[4::97, 1] = 3e38 if dtype == np.float32 else 1e300  # finite, far beyond: skipped
    pts[5::97, 0] = -np.inf
    points = pts.astype(dtype)
    wide = points.astype(np.float64)
    scan = Scan(xyz=np.ascontiguousarray(wide[:, :3]), remission=np.ascontiguousarray(wide[:, 3]))
    usable = F.usable_points(scan, F.DEFAULT_FEATURE_SET)
    assert usable.dropped_nonfinite == 4 * len(range(0, n, 97))
    ids, X = F.compute_features(usable)
    res = cdefault.features(wide)  # the float64 path
    assert res.rc & 1 and res.stats["n_nonfinite"] == usable.dropped_nonfinite
    np.testing.assert_array_equal(res.cell_ids(), ids)
    assert np.isfinite(X.astype(np.float32)).all() and np.isfinite(res.features.astype(np.float32)).all()
    huge = (np.abs(usable.xyz[:, 2]) > 1e3) | (usable.remission > 1e3)
    plain = ~np.isin(ids, PolarGrid().cell_of(usable.xyz)[huge])
    assert 20 < plain.sum() < ids.size
    cmp = compare(res.features[ids][plain], X[plain], RTOL, ATOL)
    assert cmp["n_fail"] == 0, cmp["max_rel"]
    if dtype == np.float32:
        r32 = cdefault.features(points)
        assert r32.rc == res.rc and r32.stats["n_nonfinite"] == res.stats["n_nonfinite"]
        np.testing.assert_array_equal(r32.valid, res.valid)
        assert np.isfinite(r32.features).all()
        names = F.feature_names()
        tol = f32_tolerance(names, res.features[ids][plain], *cell_conditioning(usable.xyz, PolarGrid(), ids[plain]),
                            PolarGrid())
        assert (np.abs(r32.features[ids][plain] - res.features[ids][plain]) <= tol).all()


def test_cfeatures_geom_set_does_not_bound_the_remission_it_never_reads():
    """The geom set reads no channel: a huge (finite) remission keeps its point, in C as in features.py."""
    c = build("tkgeomb", PolarGrid(), "geom")
    rng = np.random.default_rng(6)
    r, a = rng.uniform(4.0, 12.0, 3000), rng.uniform(-0.6, 0.6, 3000)
    pts = np.stack([r * np.cos(a), r * np.sin(a), -1.7 + 0.05 * rng.standard_normal(3000), np.full(3000, 3e38)], 1)
    scan = Scan(xyz=pts[:, :3].astype(np.float32).astype(np.float64), remission=pts[:, 3].astype(np.float32).astype(float))
    assert F.usable_points(scan, "geom") is scan
    res = c.features(pts.astype(np.float32))
    assert res.stats["n_nonfinite"] == 0 and res.rc == 0
    np.testing.assert_array_equal(res.cell_ids(), F.compute_features(scan, feature_set="geom")[0])
