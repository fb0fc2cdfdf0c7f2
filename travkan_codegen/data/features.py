"""Per-cell handcrafted features: the one source of truth for their names, order and formulas.

Layout (docs/features.md §2):
  0-16  the 17 geometric features of the P-SVM reference, stored as ln(|f| + 1e-4)
  17-21 height statistics z_ave, z_var, z_std, z_min, z_max (raw, signed)
  22-28 remission statistics               -> "geom+remission", d = 29 (default)
  29-35 the same 7 on reflectivity          -> "full", d = 36
Each intensity channel is first divided by its full scale (the scan's ``remission_scale`` /
``reflectivity_scale``, data/intensity.py), multiplying by the float64 reciprocal as the C does.
  "geom" = 0-21, d = 22 (ablation without the intensity channel).

All maths is float64: per-cell population covariance from two centred passes (never the
E[xx] - E[x]^2 shortcut, which cancels at 40 m range), a batched ``np.linalg.eigh``, eigenvalues
clamped at 1e-16.  Cells are reduced with ``np.add.reduceat`` over the points sorted by cell
(see grid.Binning); no Python loop runs over cells.

Finite input, finite features: the features read only *usable* points, finite with |x|, |y|, |z| <
2^20 m and each channel they read below 2^20 full scales (``channel_bound``); those bounds keep every
feature (and every intermediate of the C extractor) finite in float32, so a table never holds an
Inf. ``usable_points`` drops the others, counted with the non-finite ones (docs/features.md 2.4).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError, param
from .grid import BOUND_EXP, COORD_BOUND, Binning, PolarGrid
from .intensity import channels_of
from .scan import Scan

GEOMETRIC = (
    "linearity", "planarity", "sphericity", "omnivariance", "anisotropy", "eigenentropy",
    "sum_of_eigenvalues", "curvature", "angle", "goodness_of_fit", "roughness",
    "nvx", "nvy", "nvz", "unevenness", "surface_density", "z_diff",
)  # fmt: skip
HEIGHT = ("z_ave", "z_var", "z_std", "z_min", "z_max")
CHANNEL_STATS = ("min", "max", "mean", "var", "disp", "rad_slope", "rad_corr")
REMISSION = tuple(f"rem_{s}" for s in CHANNEL_STATS)
REFLECTIVITY = tuple(f"refl_{s}" for s in CHANNEL_STATS)

FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "geom": GEOMETRIC + HEIGHT,
    "geom+remission": GEOMETRIC + HEIGHT + REMISSION,
    "full": GEOMETRIC + HEIGHT + REMISSION + REFLECTIVITY,
}
DEFAULT_FEATURE_SET = "geom+remission"

# Eigenvalue conventions.  "textbook" (default): Weinmann's shape features with descending
# mu1 >= mu2 >= mu3, bounded in [0, 1] and divided by the largest eigenvalue, so well conditioned.
# "reference": the P-SVM code's formulas with ascending eigenvalues divided by the smallest one
# (unbounded, ill-conditioned for flat cells); its columns carry a "_ref" suffix so tables of
# the two conventions can never be mixed.
EIGEN_CONVENTIONS = ("textbook", "reference")
DEFAULT_EIGEN = "textbook"
_CONVENTION_DEPENDENT = ("linearity", "planarity", "sphericity", "omnivariance", "anisotropy", "eigenentropy", "curvature")

EIG_FLOOR = 1e-16  # eigenvalues are clamped to at least this (m^2)
LOG_EPS = 1e-4  # features 0-16 are stored as ln(|f| + LOG_EPS)
DISP_EPS = 1e-6  # rem_disp = std / (|mean| + DISP_EPS)
RHO_VAR_EPS = 1e-6  # m^2: below this variance of planar range in a cell, slope and corr are 0
CHANNEL_VAR_EPS = 1e-12  # channel units^2: below this variance of the channel, corr is 0


def feature_names(feature_set: str = DEFAULT_FEATURE_SET, eigen: str = DEFAULT_EIGEN) -> list[str]:
    """Column names in table order for a feature set under an eigenvalue convention."""
    if feature_set not in FEATURE_SETS:
        raise InputError(f"{param('features')}: unknown feature set {feature_set!r} (choose {', '.join(FEATURE_SETS)})")
    if eigen not in EIGEN_CONVENTIONS:
        raise InputError(f"{param('eigen')}: unknown convention {eigen!r} (choose {', '.join(EIGEN_CONVENTIONS)})")
    suffix = "_ref" if eigen == "reference" else ""
    return [n + suffix if n in _CONVENTION_DEPENDENT else n for n in FEATURE_SETS[feature_set]]


def scene_normal(xyz: np.ndarray) -> np.ndarray:
    """Unit eigenvector of the smallest eigenvalue of the whole scan's population covariance.

    Taken over every point of the scan (before the range filter), centred two-pass, as the
    reference's DataLoader::computeSceneNormal.  Its sign is irrelevant: z_diff uses (p.s)*s_z.
    """
    return _scene_normal_t(np.ascontiguousarray(xyz.T))


def _scene_normal_t(xyz_t: np.ndarray) -> np.ndarray:
    """scene_normal of points given as [3, n] rows."""
    d = xyz_t - xyz_t.mean(axis=1)[:, None]
    cov = np.array([[np.dot(d[a], d[b]) for b in range(3)] for a in range(3)]) / xyz_t.shape[1]
    return np.linalg.eigh(cov)[1][:, 0]


class _Segments:
    """Per-cell reductions along the last axis of values sorted by cell (one segment per valid cell)."""

    def __init__(self, binning: Binning) -> None:
        self.starts = binning.starts
        self.counts = binning.counts
        self.n = binning.counts.astype(np.float64)

    def sum(self, v: np.ndarray) -> np.ndarray:
        return np.add.reduceat(v, self.starts, axis=-1)

    def mean(self, v: np.ndarray) -> np.ndarray:
        return self.sum(v) / self.n

    def min(self, v: np.ndarray) -> np.ndarray:
        return np.minimum.reduceat(v, self.starts, axis=-1)

    def max(self, v: np.ndarray) -> np.ndarray:
        return np.maximum.reduceat(v, self.starts, axis=-1)

    def spread(self, per_cell: np.ndarray) -> np.ndarray:
        """Repeat a per-cell value for each of the cell's points."""
        return np.repeat(per_cell, self.counts, axis=-1)

    def centred(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cell means, v minus its cell's mean): the first pass of a two-pass moment."""
        mean = self.mean(v)
        return mean, v - self.spread(mean)


def shape_features(eigenvalues: np.ndarray, eigen: str = DEFAULT_EIGEN) -> dict[str, np.ndarray]:
    """The 8 covariance features 0-7 from ascending, clamped eigenvalues l1 <= l2 <= l3 ([m, 3]).

    textbook (mu1 = l3 >= mu2 = l2 >= mu3 = l1, e_k = mu_k / sum):
      linearity (mu1-mu2)/mu1, planarity (mu2-mu3)/mu1, sphericity mu3/mu1, anisotropy (mu1-mu3)/mu1,
      omnivariance cbrt(e1 e2 e3), eigenentropy -sum e_k ln e_k, curvature mu3/sum.
    reference (src/Feature.cpp, divides by the smallest eigenvalue l1, raw eigenvalues):
      linearity (l1-l2)/l1, planarity (l2-l3)/l1, sphericity l3/l1, anisotropy (l1-l3)/l1,
      omnivariance cbrt(l1 l2 l3), eigenentropy -sum l_k ln l_k, curvature l3/sum.
    Both: sum_of_eigenvalues = l1 + l2 + l3 (of the clamped values).
    """
    l1, l2, l3 = eigenvalues[:, 0], eigenvalues[:, 1], eigenvalues[:, 2]
    total = l1 + l2 + l3
    if eigen == "textbook":
        e = eigenvalues / total[:, None]
        return {
            "linearity": (l3 - l2) / l3,
            "planarity": (l2 - l1) / l3,
            "sphericity": l1 / l3,
            "omnivariance": np.cbrt(e[:, 0] * e[:, 1] * e[:, 2]),
            "anisotropy": (l3 - l1) / l3,
            "eigenentropy": -(e * np.log(e)).sum(axis=1),
            "sum_of_eigenvalues": total,
            "curvature": l1 / total,
        }
    if eigen == "reference":
        return {
            "linearity": (l1 - l2) / l1,
            "planarity": (l2 - l3) / l1,
            "sphericity": l3 / l1,
            "omnivariance": np.cbrt(l1 * l2 * l3),
            "anisotropy": (l1 - l3) / l1,
            "eigenentropy": -(eigenvalues * np.log(eigenvalues)).sum(axis=1),
            "sum_of_eigenvalues": total,
            "curvature": l3 / total,
        }
    raise InputError(f"{param('eigen')}: unknown convention {eigen!r} (choose {', '.join(EIGEN_CONVENTIONS)})")


def _geometry(seg: _Segments, p: np.ndarray, grid: PolarGrid, binning: Binning, s: np.ndarray, eigen: str) -> dict[str, np.ndarray]:
    """Features 0-21 from the cell-sorted points p ([3, P] float64 rows x, y, z) and the scene normal s."""
    c, d = seg.centred(p)  # c [3, m] centroids, d [3, P] centred points
    cov = np.empty((binning.n_cells, 3, 3))  # population covariance, second (centred) pass
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = seg.mean(d[a] * d[b])
    var_z = cov[:, 2, 2].copy()
    w, v = np.linalg.eigh(cov)
    np.maximum(w, EIG_FLOOR, out=w)
    normal = v[:, :, 0].T * np.where(v[:, 2, 0] < 0.0, -1.0, 1.0)  # [3, m], oriented n_z >= 0
    h = (s @ p) * s[2]  # height along the scene normal: (p.s) s_z
    out = shape_features(w, eigen)
    out.update(
        angle=np.arccos(np.clip(normal[2], -1.0, 1.0)),
        goodness_of_fit=seg.sum(np.abs(np.einsum("ij,ij->j", d, seg.spread(normal)))),
        roughness=var_z,
        nvx=normal[0],
        nvy=normal[1],
        nvz=normal[2],
        unevenness=1.0 / seg.n,
        surface_density=seg.n / grid.ring_area(binning.cell_ids % grid.rings),
        z_diff=seg.max(h) - seg.min(h),
        z_ave=c[2],
        z_var=var_z,
        z_std=np.sqrt(var_z),
        z_min=seg.min(p[2]),
        z_max=seg.max(p[2]),
    )
    return out


def _channel(seg: _Segments, values: np.ndarray, d_rho: np.ndarray, var_rho: np.ndarray, prefix: str) -> dict[str, np.ndarray]:
    """The 7 statistics of an intensity channel (cell-sorted values) against planar range.

    min, max, mean, var (population, two-pass), disp = std / (|mean| + 1e-6),
    rad_slope = cov(I, rho) / var(rho) (0 where var(rho) < 1e-6 m^2),
    rad_corr = cov(I, rho) / sqrt(var(I) var(rho)) clipped to [-1, 1] (0 where var(I) < 1e-12 or
    var(rho) < 1e-6 m^2).
    """
    mean, d = seg.centred(values)
    var = seg.mean(d * d)
    cov = seg.mean(d * d_rho)
    rho_ok = var_rho >= RHO_VAR_EPS
    both_ok = rho_ok & (var >= CHANNEL_VAR_EPS)
    slope = np.where(rho_ok, cov / np.where(rho_ok, var_rho, 1.0), 0.0)
    corr = np.where(both_ok, cov / np.sqrt(np.where(both_ok, var * var_rho, 1.0)), 0.0)
    return {
        f"{prefix}_min": seg.min(values),
        f"{prefix}_max": seg.max(values),
        f"{prefix}_mean": mean,
        f"{prefix}_var": var,
        f"{prefix}_disp": np.sqrt(var) / (np.abs(mean) + DISP_EPS),
        f"{prefix}_rad_slope": slope,
        f"{prefix}_rad_corr": np.clip(corr, -1.0, 1.0),
    }


def _channels_needed(scan: Scan, feature_set: str) -> dict[str, np.ndarray]:
    """The intensity channels a feature set reads, by prefix, in [0, 1] units (channel * (1 / its
    full scale)); InputError if the scan lacks one."""
    return {p: values * (1.0 / scale) for p, (values, scale) in _raw_channels(scan, feature_set).items()}


def _raw_channels(scan: Scan, feature_set: str) -> dict[str, tuple[np.ndarray, float]]:
    """{prefix: (the channel as stored, its full scale)} of the channels a feature set reads."""
    stored = {"rem": (scan.remission, scan.remission_scale), "refl": (scan.reflectivity, scan.reflectivity_scale)}
    out = {p: stored[p] for p in channels_of(FEATURE_SETS[feature_set])}
    if any(values is None for values, _ in out.values()):
        raise InputError(f"{scan.source or 'scan'}: {param('features')} full needs a reflectivity channel, which this scan lacks")
    return out


def channel_bound(scale: float) -> float:
    """The bound of a channel's stored value I (full scale ``scale``): |I| < 2^(BOUND_EXP - max(0,
    ceil(log2(1 / scale)))), so that I / scale < 2^BOUND_EXP. A power of two: exact in float32 and
    float64, tested on the bits by the C extractor."""
    return 2.0 ** (BOUND_EXP - max(0, math.ceil(math.log2(1.0 / scale))))


def usable_mask(scan: Scan, feature_set: str) -> np.ndarray:
    """Which points the features may read: every coordinate finite with |v| < COORD_BOUND (2^20 m),
    every channel the set reads finite with |v| < ``channel_bound`` of its full scale (values as stored)."""
    ok = np.all(np.abs(scan.xyz) < COORD_BOUND, axis=1)  # NaN compares false
    for values, scale in _raw_channels(scan, feature_set).values():
        ok &= np.abs(values) < channel_bound(scale)
    return ok


def usable_points(scan: Scan, feature_set: str = DEFAULT_FEATURE_SET) -> Scan:
    """The scan without the points the features may not read (``usable_mask``), which are added to its
    ``dropped_nonfinite`` count, as the C extractor counts them in ``n_nonfinite``; the scan itself
    where every point is usable. InputError where none is."""
    ok = usable_mask(scan, feature_set)
    n_bad = int(ok.size - np.count_nonzero(ok))
    if n_bad == 0:
        return scan
    if n_bad == ok.size:
        raise InputError(f"{scan.source or 'scan'}: no usable point (all {n_bad} are NaN/Inf or beyond "
                         f"2^{BOUND_EXP} m or 2^{BOUND_EXP} full scales)")
    def keep(a):
        return None if a is None else a[ok]
    return dataclasses.replace(scan, xyz=scan.xyz[ok], remission=scan.remission[ok], reflectivity=keep(scan.reflectivity),
                               labels=keep(scan.labels), dropped_nonfinite=scan.dropped_nonfinite + n_bad)


def dropped_warning(scan: Scan) -> str | None:
    """The warning for a scan whose reader or ``usable_points`` dropped points, else None."""
    if not scan.dropped_nonfinite:
        return None
    return (f"{scan.source}: dropped {scan.dropped_nonfinite} points with NaN/Inf values or beyond 2^{BOUND_EXP} m "
            f"or 2^{BOUND_EXP} full scales")


def scan_scales(scan: Scan, feature_set: str) -> dict[str, float]:
    """The full scales by which the features of ``feature_set`` divide this scan's channels."""
    scales = {"rem": scan.remission_scale, "refl": scan.reflectivity_scale}
    return {p: float(scales[p]) for p in channels_of(FEATURE_SETS[feature_set])}


def compute_features(
    scan: Scan,
    grid: PolarGrid = PolarGrid(),
    feature_set: str = DEFAULT_FEATURE_SET,
    *,
    eigen: str = DEFAULT_EIGEN,
    log_transform: bool = True,
    binning: Binning | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Features of every valid cell of a scan: (cell_ids int64 [m] ascending, X float64 [m, d]).

    Columns follow ``feature_names(feature_set, eigen)``.  With ``log_transform`` (the table
    form) features 0-16 are ln(|f| + 1e-4) and 17+ stay raw; without it all are raw.  A scan
    with no valid cell gives empty arrays.  ``binning`` reuses ``grid.bin(scan.xyz)``.
    """
    feature_names(feature_set, eigen)  # validates both choices
    names = FEATURE_SETS[feature_set]
    channels = _channels_needed(scan, feature_set)
    if scan.n_points == 0:
        return np.empty(0, dtype=np.int64), np.empty((0, len(names)))
    if not usable_mask(scan, feature_set).all():
        raise InputError(f"{scan.source or 'scan'}: NaN, Inf or out-of-bounds values in the points (usable_points "
                         "drops them)")
    xyz_t = np.ascontiguousarray(scan.xyz.T)  # [3, n]: contiguous coordinate rows for every pass below
    b = binning if binning is not None else grid.bin(xyz_t.T)
    if b.n_cells == 0:
        return np.empty(0, dtype=np.int64), np.empty((0, len(names)))
    seg = _Segments(b)
    p = np.take(xyz_t, b.order, axis=1)
    cols = _geometry(seg, p, grid, b, _scene_normal_t(xyz_t), eigen)
    if channels:
        rho = np.sqrt(p[0] * p[0] + p[1] * p[1])
        _, d_rho = seg.centred(rho)
        var_rho = seg.mean(d_rho * d_rho)
        for prefix, values in channels.items():
            cols.update(_channel(seg, np.take(values, b.order), d_rho, var_rho, prefix))
    X = np.empty((b.n_cells, len(names)))
    for i, name in enumerate(names):
        X[:, i] = cols[name]
    if log_transform:
        k = len(GEOMETRIC)
        X[:, :k] = np.log(np.abs(X[:, :k]) + LOG_EPS)
    return b.cell_ids.copy(), X
