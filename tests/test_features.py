"""Cell features: names and order, formulas against direct per-cell computations, degenerate
cells, the KITTI frame, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from travkan_codegen.data.features import FEATURE_SETS, GEOMETRIC, compute_features, feature_names, scene_normal
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.readers import read_scan
from travkan_codegen.data.scan import Scan
from travkan_codegen.errors import InputError

GRID = PolarGrid()


# --- an independent, loop-per-cell implementation of docs/features.md, for the tests only -----------


def direct_scene_normal(xyz: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eig(np.cov(xyz.T, bias=True))
    return v[:, np.argmin(w.real)].real


def direct_features(P: np.ndarray, channels: dict[str, np.ndarray], s: np.ndarray, area: float, eigen: str) -> dict[str, float]:
    """Features of one cell, straight from the formulas (np.cov, general np.linalg.eig, polyfit, corrcoef)."""
    N = P.shape[0]
    c = P.mean(axis=0)
    w, V = np.linalg.eig(np.cov(P.T, bias=True))
    idx = np.argsort(w.real)
    lam = np.maximum(w.real[idx], 1e-16)
    n = V[:, idx[0]].real
    n = n / np.linalg.norm(n)
    if n[2] < 0:
        n = -n
    l1, l2, l3 = lam
    S = lam.sum()
    if eigen == "textbook":
        mu1, mu2, mu3 = l3, l2, l1
        e = np.array([mu1, mu2, mu3]) / S
        f = dict(linearity=(mu1 - mu2) / mu1, planarity=(mu2 - mu3) / mu1, sphericity=mu3 / mu1,
                 omnivariance=(e[0] * e[1] * e[2]) ** (1 / 3), anisotropy=(mu1 - mu3) / mu1,
                 eigenentropy=-sum(x * math.log(x) for x in e), curvature=mu3 / S)  # fmt: skip
    else:
        f = dict(linearity=(l1 - l2) / l1, planarity=(l2 - l3) / l1, sphericity=l3 / l1,
                 omnivariance=(l1 * l2 * l3) ** (1 / 3), anisotropy=(l1 - l3) / l1,
                 eigenentropy=-sum(x * math.log(x) for x in lam), curvature=l3 / S)  # fmt: skip
    z = P[:, 2]
    h = (P @ s) * s[2]
    f.update(
        sum_of_eigenvalues=S, angle=math.acos(min(1.0, n[2])), goodness_of_fit=float(np.abs((P - c) @ n).sum()),
        roughness=float(np.var(z)), nvx=n[0], nvy=n[1], nvz=n[2], unevenness=1.0 / N, surface_density=N / area,
        z_diff=float(h.max() - h.min()), z_ave=float(z.mean()), z_var=float(np.var(z)), z_std=float(np.std(z)),
        z_min=float(z.min()), z_max=float(z.max()),
    )  # fmt: skip
    rho = np.hypot(P[:, 0], P[:, 1])
    for prefix, I in channels.items():
        var_i, var_r = float(np.var(I)), float(np.var(rho))
        slope = np.polyfit(rho, I, 1)[0] if var_r >= 1e-6 else 0.0
        corr = np.corrcoef(I, rho)[0, 1] if (var_r >= 1e-6 and var_i >= 1e-12) else 0.0
        f.update({f"{prefix}_min": I.min(), f"{prefix}_max": I.max(), f"{prefix}_mean": I.mean(), f"{prefix}_var": var_i,
                  f"{prefix}_disp": math.sqrt(var_i) / (abs(I.mean()) + 1e-6), f"{prefix}_rad_slope": slope,
                  f"{prefix}_rad_corr": corr})  # fmt: skip
    return f


# --- hand-made cells ---------------------------------------------------------------------------------


def place(ring: int, sector: int, a: np.ndarray, b: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Points at radial offset a and tangential offset b (m) from the centre of cell (ring, sector)."""
    rho_c = GRID.r_min + (ring + 0.5) * GRID.dr
    phi = (sector + 0.5) * GRID.dtheta
    u = np.array([math.cos(phi), math.sin(phi)])
    t = np.array([-math.sin(phi), math.cos(phi)])
    xy = (rho_c + a)[:, None] * u + b[:, None] * t
    return np.c_[xy, z]


def hand_cells() -> dict[str, tuple[int, np.ndarray, np.ndarray]]:
    """name -> (flat cell id, points [N, 3], remission [N]) for the cases the features must survive."""
    rng = np.random.default_rng(7)
    cells = {}

    def add(name, ring, sector, a, b, z, rem):
        P = place(ring, sector, np.asarray(a, float), np.asarray(b, float), np.asarray(z, float))
        cells[name] = (sector * GRID.rings + ring, P, rem(P) if callable(rem) else np.asarray(rem, float))

    # offsets stay within +-0.25 m radially and +-0.15 m tangentially: inside the cell from ring 10 out
    a, b = rng.uniform(-0.25, 0.25, 40), rng.uniform(-0.15, 0.15, 40)
    add("plane", 20, 3, a, b, np.full(40, -1.73), lambda P: 0.5 * np.hypot(P[:, 0], P[:, 1]) - 5.0)  # linear in range
    a, b = rng.uniform(-0.25, 0.25, 30), rng.uniform(-0.15, 0.15, 30)
    add("tilted_plane", 10, 40, a, b, -1.6 + 0.4 * a - 0.2 * b, rng.uniform(0, 1, 30))
    t = np.linspace(-0.2, 0.2, 12)
    add("line", 30, 70, t, 0.5 * t, -1.7 + 0.3 * t, rng.uniform(0, 1, 12))  # collinear: two zero eigenvalues
    a, b, z = (np.clip(rng.normal(0, 0.06, 60), -0.15, 0.15) for _ in range(3))
    add("blob", 12, 100, a, b, z - 0.5, rng.uniform(0, 1, 60))
    add("four_points", 40, 120, [-0.2, 0.1, 0.15, -0.05], [0.1, -0.15, 0.12, 0.0], [-1.7, -1.6, -1.75, -1.2], [0.1, 0.4, 0.2, 0.9])
    add("duplicated", 15, 60, [0.1, 0.1, -0.1, 0.05, 0.05, 0.05], [0.1, 0.1, 0.0, -0.15, -0.15, -0.15],
        [-1.0, -1.0, -1.2, -0.9, -0.9, -0.9], [0.5, 0.5, 0.5, 0.5, 0.5, 0.5])  # 3 distinct points; constant remission
    add("pole", 25, 90, np.zeros(8), np.zeros(8), np.linspace(-1.5, 1.5, 8), np.linspace(0, 1, 8))  # one rho: var(rho) = 0
    add("three_points", 35, 10, [0.0, 0.1, -0.1], [0.0, 0.1, 0.1], [-1.0, -1.1, -0.9], [0.1, 0.2, 0.3])  # < 4: no features
    return cells


def hand_scan(with_reflectivity: bool = False) -> tuple[Scan, dict]:
    cells = hand_cells()
    xyz = np.vstack([p for _, p, _ in cells.values()])
    rem = np.concatenate([r for _, _, r in cells.values()])
    near = np.array([[1.0, 0.5, -1.7], [-0.5, 1.2, -1.7], [0.2, -2.0, 0.5]])  # inside r_min: only in the scene normal
    xyz, rem = np.vstack([xyz, near]), np.concatenate([rem, [0.1, 0.2, 0.3]])
    refl = 100.0 * rem[::-1].copy() if with_reflectivity else None
    return Scan(xyz, rem, reflectivity=refl, source="hand"), cells


# --- tests ----------------------------------------------------------------------------------------


def test_feature_sets_layout():
    assert [len(FEATURE_SETS[k]) for k in ("geom", "geom+remission", "full")] == [22, 29, 36]
    full = FEATURE_SETS["full"]
    assert len(set(full)) == 36
    assert FEATURE_SETS["geom+remission"] == full[:29] and FEATURE_SETS["geom"] == full[:22]
    assert full[:17] == GEOMETRIC and full[16] == "z_diff" and full[17:22] == ("z_ave", "z_var", "z_std", "z_min", "z_max")
    assert full[22] == "rem_min" and full[28] == "rem_rad_corr" and full[29] == "refl_min" and full[35] == "refl_rad_corr"
    ref = feature_names("geom+remission", "reference")
    assert ref[0] == "linearity_ref" and ref[6] == "sum_of_eigenvalues" and ref[7] == "curvature_ref" and ref[8:] == list(full[8:29])
    with pytest.raises(InputError, match="^features: unknown feature set"):
        feature_names("geom+color")
    with pytest.raises(InputError, match="^eigen"):
        feature_names("geom", "weinmann")


def test_scene_normal_matches_direct():
    scan, _ = hand_scan()
    s = scene_normal(scan.xyz)
    assert abs(abs(s @ direct_scene_normal(scan.xyz)) - 1.0) < 1e-10


@pytest.mark.parametrize("eigen", ["textbook", "reference"])
def test_hand_cells_match_direct_formulas(eigen):
    scan, cells = hand_scan(with_reflectivity=True)
    ids, X = compute_features(scan, GRID, "full", eigen=eigen, log_transform=False)
    names = list(FEATURE_SETS["full"])
    assert ids.tolist() == sorted(cid for name, (cid, _, _) in cells.items() if name != "three_points")
    s = direct_scene_normal(scan.xyz)
    degenerate = {"line", "duplicated", "plane", "pole"}  # lambda_1 (and for the line lambda_2) is ~0
    for name, (cid, P, rem) in cells.items():
        if name == "three_points":
            continue
        mask = np.all(np.isin(scan.xyz, P), axis=1)
        refl = scan.reflectivity[mask]
        want = direct_features(P, {"rem": rem, "refl": refl}, s, float(GRID.ring_area(np.array([cid % GRID.rings]))[0]), eigen)
        got = dict(zip(names, X[ids.tolist().index(cid)]))
        for f in names:
            if name in degenerate and eigen == "reference" and f in ("linearity", "planarity", "sphericity", "anisotropy", "omnivariance", "eigenentropy"):
                continue  # divided by the clamped lambda_1 (or ln of it): ill-conditioned by design, see the line test
            if name == "line" and f in ("angle", "goodness_of_fit", "nvx", "nvy", "nvz"):
                continue  # the normal of a line is any unit vector normal to it: checked in test_line_cell
            assert got[f] == pytest.approx(want[f], rel=1e-7, abs=1e-9), f"{name}: {f}"


def test_plane_and_tilted_plane_geometry():
    scan, cells = hand_scan()
    ids, X = compute_features(scan, GRID, "geom+remission", log_transform=False)
    f = {name: dict(zip(FEATURE_SETS["geom+remission"], X[ids.tolist().index(cells[name][0])])) for name in ("plane", "tilted_plane")}
    plane = f["plane"]
    assert plane["nvz"] == pytest.approx(1.0) and plane["angle"] == pytest.approx(0.0, abs=1e-7)
    assert plane["sphericity"] < 1e-12 and plane["planarity"] > 0.0 and plane["roughness"] < 1e-20
    assert plane["rem_rad_corr"] == pytest.approx(1.0, abs=1e-6)  # remission linear in range
    tilted = f["tilted_plane"]
    n = np.array([-0.4, 0.2, 1.0]) / math.sqrt(1.2)  # local (a, b, z) normal of z = 0.4 a - 0.2 b, rotated below
    assert tilted["nvz"] == pytest.approx(n[2], rel=1e-9)
    assert tilted["angle"] == pytest.approx(math.atan(math.hypot(0.4, 0.2)), rel=1e-9)
    assert tilted["goodness_of_fit"] < 1e-12


def test_line_cell():
    """Two zero eigenvalues: bounded textbook features stay finite, the normal is normal to the line."""
    scan, cells = hand_scan()
    cid, P, _ = cells["line"]
    ids, X = compute_features(scan, GRID, "geom", log_transform=False)
    f = dict(zip(FEATURE_SETS["geom"], X[ids.tolist().index(cid)]))
    assert f["linearity"] == pytest.approx(1.0) and f["sphericity"] < 1e-12 and f["planarity"] < 1e-12
    direction = (P[-1] - P[0]) / np.linalg.norm(P[-1] - P[0])
    n = np.array([f["nvx"], f["nvy"], f["nvz"]])
    assert np.linalg.norm(n) == pytest.approx(1.0) and abs(n @ direction) < 1e-9 and n[2] >= 0
    assert f["goodness_of_fit"] < 1e-12
    _, Xref = compute_features(scan, GRID, "geom", eigen="reference")
    assert np.isfinite(Xref).all()


def test_pole_and_constant_remission_guards():
    scan, cells = hand_scan()
    ids, X = compute_features(scan, GRID, "geom+remission", log_transform=False)
    row = lambda name: dict(zip(FEATURE_SETS["geom+remission"], X[ids.tolist().index(cells[name][0])]))  # noqa: E731
    pole, dup = row("pole"), row("duplicated")
    assert pole["rem_rad_slope"] == 0.0 and pole["rem_rad_corr"] == 0.0 and pole["rem_var"] > 0
    assert dup["rem_rad_corr"] == 0.0 and dup["rem_var"] < 1e-20 and dup["rem_disp"] < 1e-8


def test_log_transform_only_on_the_reference_features():
    scan, _ = hand_scan()
    _, raw = compute_features(scan, GRID, "geom+remission", log_transform=False)
    _, X = compute_features(scan, GRID, "geom+remission")
    np.testing.assert_allclose(X[:, :17], np.log(np.abs(raw[:, :17]) + 1e-4), rtol=1e-12)
    np.testing.assert_array_equal(X[:, 17:], raw[:, 17:])
    assert (X[:, :17] >= math.log(1e-4)).all()


def test_features_do_not_depend_on_point_order():
    scan, cells = hand_scan(with_reflectivity=True)
    line = np.isin(scan.xyz, cells["line"][1]).all(axis=1)
    scan = Scan(scan.xyz[~line], scan.remission[~line], reflectivity=scan.reflectivity[~line])  # its normal is arbitrary
    perm = np.random.default_rng(3).permutation(scan.n_points)
    shuffled = Scan(scan.xyz[perm], scan.remission[perm], reflectivity=scan.reflectivity[perm])
    ids, X = compute_features(scan, GRID, "full")
    ids2, X2 = compute_features(shuffled, GRID, "full")
    assert np.array_equal(ids, ids2)
    np.testing.assert_allclose(X2, X, rtol=1e-9, atol=1e-9)


def test_empty_and_cell_less_scans_give_empty_arrays():
    for xyz in (np.empty((0, 3)), np.array([[1.0, 1.0, 0.0]] * 10), np.array([[10.0, 0.0, 0.0], [10.0, 0.01, 0.0], [10.0, 0.02, 0.0]])):
        ids, X = compute_features(Scan(xyz, np.zeros(len(xyz))), GRID, "geom+remission")
        assert ids.shape == (0,) and X.shape == (0, 29)


def test_bad_scans_are_input_errors():
    scan, _ = hand_scan()
    with pytest.raises(InputError, match="reflectivity"):
        compute_features(scan, GRID, "full")
    xyz = scan.xyz.copy()
    xyz[5, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        compute_features(Scan(xyz, scan.remission, source="bad.bin"), GRID, "geom")


@pytest.fixture(scope="module")
def kitti_frame0(kitti_root):
    seq = kitti_root / "sequences" / "00"
    return read_scan("semantickitti", seq / "velodyne" / "000000.bin", seq / "labels" / "000000.label")


def test_kitti_frame0_cells_and_finiteness(kitti_frame0):
    ids, X = compute_features(kitti_frame0, GRID, "geom+remission")
    assert 3000 <= ids.shape[0] <= 3800 and X.shape == (ids.shape[0], 29)
    assert np.isfinite(X).all()
    assert (np.diff(ids) > 0).all() and ids.min() >= 0 and ids.max() < GRID.n_cells
    # ~24 points per L2 cell on KITTI (the design note's mean ln(unevenness) = -3.16)
    assert -3.6 < X[:, 14].mean() < -2.7


def test_kitti_frame0_sample_matches_direct_formulas(kitti_frame0):
    scan = kitti_frame0
    ids, X = compute_features(scan, GRID, "geom+remission", log_transform=False)
    cell = GRID.cell_of(scan.xyz)
    s = direct_scene_normal(scan.xyz)
    names = FEATURE_SETS["geom+remission"]
    for k in np.random.default_rng(0).choice(ids.shape[0], 15, replace=False):
        members = cell == ids[k]
        want = direct_features(scan.xyz[members], {"rem": scan.remission[members]}, s, float(GRID.ring_area(np.array([ids[k] % 64]))[0]), "textbook")
        for j, f in enumerate(names):
            tol = 1e-6 if f in ("angle", "nvx", "nvy", "nvz", "goodness_of_fit") else 1e-8
            assert X[k, j] == pytest.approx(want[f], rel=tol, abs=1e-9), f"cell {ids[k]}: {f}"


def test_identical_points_cell_is_finite():
    """All points equal: every eigenvalue is clamped to 1e-16; features stay finite and exact."""
    P = place(20, 5, np.zeros(6), np.zeros(6), np.full(6, -1.7))
    ids, X = compute_features(Scan(P, np.full(6, 0.4)), GRID, "geom+remission", log_transform=False)
    f = dict(zip(FEATURE_SETS["geom+remission"], X[0]))
    assert ids.tolist() == [5 * 64 + 20] and np.isfinite(X).all()
    assert f["sphericity"] == 1.0 and f["linearity"] == 0.0 and f["sum_of_eigenvalues"] == pytest.approx(3e-16)
    assert f["eigenentropy"] == pytest.approx(math.log(3)) and f["z_diff"] == pytest.approx(0.0, abs=1e-12)
    assert f["rem_rad_slope"] == 0.0 and f["rem_rad_corr"] == 0.0
    _, Xref = compute_features(Scan(P, np.full(6, 0.4)), GRID, "geom+remission", eigen="reference")
    assert np.isfinite(Xref).all()
