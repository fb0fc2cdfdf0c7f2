"""The feature extractor's single-precision path (NAME_features_f32, NAME_features_classify_scan)
against its float64 path (features.py's values): the same cells point by point, every feature
within the stated bound (emit/features.py F32_BOUND) on real, simulated and hard scans (cells far
out and high up, near-degenerate cells, 1e5-point cells), the default Lite's and spline's decisions,
the path's own math functions, and hostile scans."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.emit.env import FLAGS_PARITY, fixed_c
from travkan_codegen.emit.features import cell_conditioning, f32_tolerance
from travkan_codegen.sim.lidar import simulate_points
from travkan_codegen.verify.feature_parity import build

REPO = Path(__file__).resolve().parents[1]
GENERATED = REPO / "generated"
GRID = PolarGrid()
MODELS = ("travkan_lite", "travkan_spline")


def model_sources() -> dict[str, str]:
    """The committed default Lite's and spline's C, to compile beside an extractor."""
    return {f"{m}{ext}": (GENERATED / f"{m}{ext}").read_text() for m in MODELS for ext in (".c", ".h")}


@pytest.fixture(scope="module")
def c32():
    """The default extractor with the committed default Lite and spline compiled beside it."""
    return build("tkf32", GRID, F.DEFAULT_FEATURE_SET, model_sources=model_sources(),
                 model_functions=tuple(f"{m}_f32_batch" for m in MODELS))


def kitti(root: Path, frame: int) -> np.ndarray:
    return np.fromfile(root / "sequences" / "00" / "velodyne" / f"{frame:06d}.bin", dtype="<f4").reshape(-1, 4)


def simulated_test_scan(index: int) -> np.ndarray:
    """A scan of the default model's simulated test split (train/make_default.sh: seed 1, sequence 08)."""
    return simulate_points(1, index, "hdl64", "08")[0].astype(np.float32)


# -- hard scans ----------------------------------------------------------------------------------


def _cell(rng, ring: int, sector: int, n: int, shape: str, noise: float) -> np.ndarray:
    """n points (x, y, z, remission) inside one cell, in one of a few shapes."""
    r_in = GRID.r_min + ring * GRID.dr
    rho = rng.uniform(r_in + 0.05 * GRID.dr, r_in + 0.95 * GRID.dr, n)
    phi = rng.uniform((sector + 0.05) * GRID.dtheta, (sector + 0.95) * GRID.dtheta, n)
    z = -1.73 + noise * rng.standard_normal(n)
    if shape == "slope":
        z += 0.3 * (rho - r_in)
    elif shape == "bush":
        z = -1.73 + rng.uniform(0.0, 0.8, n)
    elif shape == "wall":
        rho = np.full(n, r_in + 0.5 * GRID.dr) + noise * rng.standard_normal(n)
        z = rng.uniform(-1.7, 1.0, n)
    elif shape == "line":  # along the ring's radius, rising: collinear up to the noise
        t = rng.uniform(0.0, 1.0, n)
        rho = r_in + (0.05 + 0.9 * t) * GRID.dr
        phi = (sector + 0.5) * GRID.dtheta + noise * rng.standard_normal(n)
        z = -1.73 + 0.1 * t
    elif shape == "same":
        rho, phi, z = np.full(n, rho[0]), np.full(n, phi[0]), np.full(n, -1.73)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z, rng.uniform(0.0, 1.0, n)], axis=1)


def hard_scan(kind: str) -> np.ndarray:
    rng = np.random.default_rng({"far": 1, "far_high": 1, "degenerate": 2, "big": 3}[kind])
    if kind in ("far", "far_high"):  # the outer rings, where coordinates are large against a cell
        shapes = [("flat", 0.01), ("slope", 0.02), ("wall", 0.01), ("bush", 0.0), ("flat", 1e-4)] * 4
        pts = np.concatenate([_cell(rng, ring, s, 40, *sh) for ring in range(56, 64) for s, sh in enumerate(shapes)])
        if kind == "far_high":
            pts[:, 2] += 500.0  # 500 m above the sensor: z far from 0 against the cell's spread
    elif kind == "degenerate":
        shapes = [("flat", 0.0), ("flat", 1e-5), ("flat", 1e-6), ("line", 1e-5), ("line", 0.0), ("same", 0.0),
                  ("wall", 1e-5), ("slope", 1e-6)] * 3
        pts = np.concatenate([_cell(rng, 3 + k, 5 * k, 30, *sh) for k, sh in enumerate(shapes)])
    else:  # two cells of 1e5 points each and a small one
        pts = np.concatenate([_cell(rng, 10, 20, 100_000, "flat", 0.02), _cell(rng, 40, 90, 100_000, "bush", 0.0),
                              _cell(rng, 20, 50, 20, "slope", 0.01)])
    return pts.astype(np.float32)


def assert_within_bound(c, raw: np.ndarray, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Same cells point by point and every float32 feature within F32_BOUND of the float64 one."""
    np.testing.assert_array_equal(c.point_cells(raw), c.point_cells(raw.astype(np.float64)))
    a, b = c.features(raw), c.features(raw.astype(np.float64))
    assert a.rc == b.rc >= 0 and np.array_equal(a.valid, b.valid) and a.valid.any()
    assert a.stats["n_outside"] == b.stats["n_outside"] and a.stats["n_nonfinite"] == b.stats["n_nonfinite"] == 0
    ids = np.flatnonzero(a.valid)
    tol = f32_tolerance(names, b.features[ids], *cell_conditioning(raw, GRID, ids), GRID)
    err = np.abs(a.features[ids] - b.features[ids])
    worst = {n: float((err[:, j] / tol[:, j]).max()) for j, n in enumerate(names) if (err[:, j] > tol[:, j]).any()}
    assert not worst, f"features beyond F32_BOUND (error / bound): {worst}"
    # the scene normals' angle, within the float32 eigenvector's conditioning u lambda_3 / (lambda_2 - lambda_1)
    s32, s64 = a.stats["scene_normal"], b.stats["scene_normal"]
    lam = np.linalg.eigvalsh(np.cov(raw[:, :3].astype(np.float64).T, bias=True))
    assert np.linalg.norm(np.cross(s32 / np.linalg.norm(s32), s64)) < 64 * 2.0**-24 * lam[2] / (lam[1] - lam[0]) + 1e-6
    return a.features[ids], b.features[ids]


@pytest.mark.parametrize("frame", [0, 1, 2])
def test_f32_kitti_within_bound(c32, kitti_root, frame):
    assert_within_bound(c32, kitti(kitti_root, frame), F.feature_names())


@pytest.mark.parametrize("scan", ["sim08/0", "sim08/15", "far", "far_high", "degenerate", "big"])
def test_f32_simulated_and_hard_scans_within_bound(c32, scan):
    raw = simulated_test_scan(int(scan.split("/")[1])) if scan.startswith("sim") else hard_scan(scan)
    a, _ = assert_within_bound(c32, raw, F.feature_names())
    assert np.isfinite(a).all()


def test_f32_full_reference_convention_within_bound():
    """36 features (reflectivity) under the reference eigenvalue convention, on a simulated OS-128 scan."""
    names = F.feature_names("full", "reference")
    c = build("tkf32full", GRID, names)
    assert_within_bound(c, simulate_points(5, 1, "os128")[0].astype(np.float32), names)


def test_f32_binning_on_cell_boundaries(c32):
    """float32 points on, and 1-4 float ulp around, every sector and ring boundary and the annulus'
    ends: the float32 binning (pseudo-angle table, exact head-and-tail test near a boundary) puts
    each in grid.py's cell."""
    ang = np.arange(GRID.sectors) * GRID.dtheta
    rad = GRID.r_min + np.arange(GRID.rings + 1) * GRID.dr
    A, R = np.meshgrid(ang, rad[::3])
    base = np.stack([(R * np.cos(A)).ravel(), (R * np.sin(A)).ravel()], 1).astype(np.float32)
    xy = [base]
    for k in (1, 2, 4):
        for sx in (-1, 1):
            for sy in (-1, 1):
                step = np.stack([np.spacing(base[:, 0]) * (sx * k), np.spacing(base[:, 1]) * (sy * k)], 1)
                xy.append((base + step).astype(np.float32))
    ring_pts = (np.repeat(rad, 3) * np.tile([1.0, 1.0 + 2**-23, 1.0 - 2**-23], rad.size)).astype(np.float32)
    xy.append(np.stack([ring_pts, np.zeros_like(ring_pts)], 1))
    xy.append(np.array([[5, 0], [0, 5], [-5, 0], [0, -5], [-5, -0.0], [5, -0.0], [3, 0], [40, 0]], dtype=np.float32))
    xy = np.concatenate(xy)
    pts = np.concatenate([xy, np.full((xy.shape[0], 1), -1.7), np.full((xy.shape[0], 1), 0.5)], 1).astype(np.float32)
    # a float32 point within 1e-12 of a boundary (x = fl(3 cos(pi/2)) = 1.8e-16, say) is a tie that
    # float64's own rounding decides; everything else, a float32 ulp or more away, must match
    x, y = (pts[:, k].astype(np.float64) for k in (0, 1))
    rho, sec = np.hypot(x, y), np.mod(np.arctan2(y, x), 2 * np.pi) / GRID.dtheta
    ring = (rho - GRID.r_min) / GRID.dr
    tie = (np.abs(sec - np.round(sec)) * GRID.dtheta < 1e-12) | (np.abs(ring - np.round(ring)) * GRID.dr < 1e-12 * rho)
    assert tie.sum() <= base.shape[0] + 8
    got, want = c32.point_cells(pts), GRID.cell_of(pts[:, :3].astype(np.float64))
    np.testing.assert_array_equal(got[~tie], want[~tie])
    rng = np.random.default_rng(0)
    r, a = rng.uniform(0.0, 45.0, 200_000), rng.uniform(-np.pi, np.pi, 200_000)
    pts = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(r), r], 1).astype(np.float32)
    np.testing.assert_array_equal(c32.point_cells(pts), GRID.cell_of(pts[:, :3].astype(np.float64)))


def _decisions(c, X: np.ndarray, model: str) -> np.ndarray:
    """The model's own rule: traversable where margin > NAME_THRESHOLD (its header)."""
    x = np.ascontiguousarray(X, dtype=np.float32)
    logits = np.zeros((x.shape[0], 2), dtype=np.float32)
    getattr(c.lib, f"{model}_f32_batch")(c.ffi.from_buffer("float[]", x),
                                        c.ffi.from_buffer("float[]", logits, require_writable=True), x.shape[0])
    header = (GENERATED / f"{model}.h").read_text()
    threshold = np.float32(re.search(rf"#define {model.upper()}_THRESHOLD (\S+)f", header).group(1))
    return (logits[:, 1] - logits[:, 0]) > threshold


def test_f32_decisions_of_the_default_lite_and_spline(c32, kitti_root):
    """The default models decide the same on >= 99.9 % of the valid cells (valid in either path) of
    the shared KITTI frames and of simulated test scans, from float32 features as from float64."""
    for raw in [kitti(kitti_root, f) for f in range(3)] + [simulated_test_scan(i) for i in (3, 9, 21, 27)]:
        a, b = c32.features(raw), c32.features(raw.astype(np.float64))
        union = a.valid | b.valid
        for model in MODELS:
            same = (a.valid == b.valid)[union] & (_decisions(c32, a.features[union], model)
                                                 == _decisions(c32, b.features[union], model))
            assert same.mean() >= 0.999, f"{model}: {int((~same).sum())} of {union.sum()} cells differ"


def test_f32_hostile_points_are_skipped_and_features_stay_finite(c32):
    """NaN, Inf and coordinates beyond the float32 path's 2^20 m bound (1e38 squared would overflow)
    are skipped and counted like a NaN point; every feature of the rest is finite; all points in one
    cell and zero points are defined."""
    rng = np.random.default_rng(5)
    good = _cell(rng, 20, 40, 200, "bush", 0.0).astype(np.float32)
    bad = np.array([[np.nan, 1, 1, 1], [5, np.inf, 1, 1], [1e38, 1e38, 1, 1], [5, 5, 1e38, 1], [5, 5, 1, 1e38],
                    [-3e38, 2, 0, 0], [5, 5, 2.0**20, 1], [2.0**20, 0, 0, 0]], dtype=np.float32)
    pts = np.concatenate([good[:100], bad, good[100:]])
    r = c32.features(pts)
    assert r.rc == 1 and r.stats["n_nonfinite"] == bad.shape[0] and r.stats["n_binned"] == 200
    assert np.isfinite(r.features).all() and r.valid.sum() == 1
    np.testing.assert_array_equal(r.features, c32.features(good).features)
    rc, prob, valid, st = c32.classify(pts, "travkan_lite_f32_batch")
    assert rc & 1 and st["n_nonfinite"] == bad.shape[0] and np.isfinite(prob).all()
    # the one synthetic cell lies outside the Lite's domain: unknown (P = 0) by the default policy
    assert st["n_out_of_domain"] == 1 and prob[valid].max() == 0
    one = np.tile(good[:1], (5000, 1))
    r = c32.features(one)
    assert r.rc == 0 and r.valid.sum() == 1 and np.isfinite(r.features).all()
    r = c32.features(np.empty((0, 4), dtype=np.float32))
    assert r.rc == 2 and not r.valid.any() and not r.features.any()


# -- the path's own math functions ----------------------------------------------------------------


@pytest.fixture(scope="module")
def f32_math(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    tmp = tmp_path_factory.mktemp("f32math")
    (tmp / "f32_math.inc").write_text("\n".join([fixed_c("runtime/exp.c", "tk_feat")] + [
        fixed_c(f"features/f32/{f}.c", "tk") for f in ("log", "cbrt", "angle", "widen")]) + "\n")
    res = subprocess.run(["gcc", *FLAGS_PARITY, "-fPIC", "-shared", "-I", str(tmp), "-o", str(tmp / "libf32.so"),
                          str(REPO / "tests" / "c" / "f32_math.c"), "-lm"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    lib = ctypes.CDLL(str(tmp / "libf32.so"))

    def call(fn: str, x: np.ndarray, n: int, out=np.float32) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=np.float32)
        y = np.empty(n, dtype=out)
        getattr(lib, f"tk_many_{fn}")(ctypes.c_void_p(x.ctypes.data), ctypes.c_void_p(y.ctypes.data), ctypes.c_size_t(n))
        return y

    return call


def _ulp(exact: np.ndarray) -> np.ndarray:
    return np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)


def test_f32_log_within_2_ulp(f32_math):
    """Every float of [1/2, 2) (one binade each side of 1, all mantissas) and 2e6 log-spaced ones from
    FLT_MIN to 3e38: within 2 ulp of ln in double; below FLT_MIN, ln FLT_MIN."""
    for x in (np.arange(0x3F000000, 0x40000000, dtype=np.uint32).view(np.float32),
              np.exp(np.linspace(np.log(1.2e-38), np.log(3e38), 2_000_000)).astype(np.float32)):
        exact = np.log(x.astype(np.float64))
        assert (np.abs(f32_math("log", x, x.size) - exact) / _ulp(exact)).max() <= 2.0
    tiny = np.array([0.0, 1e-40, 1e-45], dtype=np.float32)
    np.testing.assert_array_equal(f32_math("log", tiny, 3), np.float32(np.log(np.float32(1.17549435e-38))))


def test_f32_cbrt_and_angle(f32_math):
    x = np.exp(np.linspace(np.log(1e-37), 0.0, 200_001)).astype(np.float32)
    exact = np.cbrt(x.astype(np.float64))
    assert (np.abs(f32_math("cbrt", x, x.size) - exact) / exact).max() < 3e-7
    np.testing.assert_array_equal(f32_math("cbrt", np.array([0.0, 1e-39], dtype=np.float32), 2), 0.0)
    rng = np.random.default_rng(1)
    n = rng.standard_normal((200_000, 3))
    n[:1000, :2] *= 1e-6  # near-vertical normals: acos loses half its digits there, this must not
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    n[:, 2] = np.abs(n[:, 2])
    n32 = n.astype(np.float32)
    exact = np.arctan2(np.hypot(n32[:, 0], n32[:, 1]).astype(np.float64), n32[:, 2].astype(np.float64))
    got = f32_math("angle", n32.ravel(), n.shape[0]).astype(np.float64)
    assert (np.abs(got - exact) <= 4e-7 * exact + 1e-7).all()


def test_f32_widen_is_the_exact_cast(f32_math):
    """Every class of float: zeros, subnormals, normals, the extremes, Inf and NaN."""
    rng = np.random.default_rng(2)
    bits = np.concatenate([rng.integers(0, 2**32, 500_000, dtype=np.uint64).astype(np.uint32),
                           np.array([0, 1, 0x7FFFFF, 0x800000, 0x7F7FFFFF, 0x7F800000, 0x80000001, 0xFF800000],
                                    dtype=np.uint32)])
    x = bits.view(np.float32)
    got = f32_math("widen", x, x.size, np.float64)
    finite = np.isfinite(x)
    np.testing.assert_array_equal(got[finite].view(np.uint64), x[finite].astype(np.float64).view(np.uint64))
    np.testing.assert_array_equal(np.isnan(got), np.isnan(x))
    np.testing.assert_array_equal(got[np.isinf(x)], x[np.isinf(x)].astype(np.float64))


# -- cells outside the model's domain ---------------------------------------------------------------


def test_classify_scan_counts_out_of_domain_cells_and_reports_them_unknown(c32):
    """classify_scan counts the valid cells the Lite flags NAME_OUT_OF_DOMAIN -- the cells the domain
    monitor (ir/monitor.py) finds outside the packaged Lite's domain, from the same float32 features --
    and, under the default "unknown" policy, gives exactly those P = 0; with
    NAME_FEATURES_OOD_UNKNOWN 0 ("decide") it counts the same cells and decides them. The first
    extractor has no model (it asks the Lite cell by cell), the second is emitted with the Lite (its
    own copy of the domain test)."""
    from travkan_codegen.ir.manifest import IR
    from travkan_codegen.ir.monitor import Monitor

    lite = IR.from_json(REPO / "train" / "default" / "lite.json")
    monitor = Monitor.of(lite, "lite")
    raw = np.concatenate([simulated_test_scan(3), hard_scan("far_high")])
    r = c32.features(raw)
    outside = np.zeros(r.valid.shape, dtype=bool)
    outside[r.valid] = monitor.outside(r.features[r.valid].astype(np.float64))
    assert 0 < outside.sum() < r.valid.sum()
    rc, prob, valid, st = c32.classify(raw, "travkan_lite_f32_batch")
    np.testing.assert_array_equal(valid, r.valid)
    assert rc & 4 and st["n_out_of_domain"] == outside.sum()
    assert (prob[outside] == 0).all() and (prob[valid & ~outside] > 0).all()
    decide = build("tkdecide", GRID, None, lite, model_sources=model_sources(),
                   model_functions=("travkan_lite_f32_batch",), defines=("TKDECIDE_FEATURES_OOD_UNKNOWN=0",))
    rc0, prob0, _, st0 = decide.classify(raw, "travkan_lite_f32_batch")
    assert rc0 == rc and st0["n_out_of_domain"] == st["n_out_of_domain"]
    assert (prob0[outside] > 0).all()
    np.testing.assert_array_equal(prob0[valid & ~outside], prob[valid & ~outside])
