"""Emit the C99 feature extractor ``NAME_features.{c,h}`` from templates/features.*.j2.

The grid, the feature list (order and eigenvalue convention), the intensity channels' full
scales (the model's, or the export's ``intensity_scale`` for another sensor; data/intensity.py) and,
when a model is given, its normalisation are baked in as constants around the fixed C of
templates/features/; the
formulas (templates/features/formulas.h) mirror travkan_codegen/data/features.py, which is the
parity reference (docs/c-features.md).
"""

from __future__ import annotations

import hashlib
import math
import re
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .. import __version__
from ..data import features as F
from ..data.grid import BOUND_EXP, COORD_BOUND, PolarGrid
from ..data.scan import Scan
from ..data.intensity import CHANNELS, describe, inverse, scales_for
from ..errors import InputError, param
from ..ir.manifest import DEFAULT_OOD, Domain
from ..ir.reference import domain_bounds
from . import write_files
from .env import FLAGS_PARITY, PRECISION, check_c_identifier, expand, render, templates_dir
from .literals import c_float

F32_SUM_BLOCK = 64  # points per partial sum of the float32 path's moments
MAX_F32_SECTORS = 4096  # the float32 binning's sector tables grow with the sectors
# The float32 path against the float64 one (features.py's values), per column (a base name, the
# _ref name of the reference convention, or a channel's statistic): with u = 2^-24,
#   |f32 - f64| <= s u (A + R |v| + C k)
# where v is the column's value before ln(|v| + 1e-4) (so s = 1 / (|v| + 1e-4), the derivative of
# that log, for columns 0-16; v = f64 and s = 1 for the others) and k the cell's conditioning of the
# column's underlying quantity: "normal", the eigenvector, lambda_3 / (lambda_2 - lambda_1);
# "radial", the planar range's variance, dr^2 / var(rho); "lambda1", a ratio to the smallest
# eigenvalue, u (lambda_3 / lambda_1) |v| (lambda_1 is a Rayleigh quotient, good to u^2 lambda_3).
# Fitted (linear programming) on the shared KITTI frames, simulated HDL-64 and OS-128 scans and the
# near-degenerate, far and 1e5-point cells of tests/test_cfeatures_f32.py, then 4x, rounded up
# (docs/c-features.md "Single precision").  z and channel extrema are exact.
F32_BOUND: dict[str, tuple[float, float, float, str | None]] = {
    "linearity": (500, 100, 0, None), "planarity": (100, 2000, 0, None), "sphericity": (100, 2000, 0, None),
    "omnivariance": (400, 100, 0, None), "anisotropy": (200, 100, 0, None), "eigenentropy": (200, 400, 0, None),
    "sum_of_eigenvalues": (100, 1000, 0, None), "curvature": (100, 1000, 0, None),
    "angle": (100, 1000, 10, "normal"), "goodness_of_fit": (100, 1000, 10, "normal"),
    "roughness": (100, 2000, 0, None), "nvx": (400, 2000, 20, "normal"), "nvy": (400, 2000, 20, "normal"),
    "nvz": (400, 2000, 20, "normal"), "unevenness": (20, 20, 0, None), "surface_density": (20, 100, 0, None),
    "z_diff": (300, 300, 0, None), "z_ave": (50, 50, 0, None), "z_var": (100, 1000, 0, None),
    "z_std": (100, 1000, 0, None), "z_min": (0, 0, 0, None), "z_max": (0, 0, 0, None),
    "min": (0, 0, 0, None), "max": (0, 0, 0, None), "mean": (20, 50, 0, None), "var": (20, 200, 0, None),
    "disp": (20, 1000, 0, None), "rad_slope": (100, 5000, 1000, "radial"), "rad_corr": (700, 100, 20, "radial"),
    "linearity_ref": (600, 600, 400000, "lambda1"), "planarity_ref": (10000, 600, 20000, "lambda1"),
    "sphericity_ref": (100, 600, 20000, "lambda1"), "anisotropy_ref": (100, 600, 20000, "lambda1"),
    "omnivariance_ref": (100, 200, 0, None), "eigenentropy_ref": (600, 400, 0, None),
    "curvature_ref": (100, 100, 0, None),
}
F32_U = 2.0**-24


def f32_bound_key(column: str) -> str:
    """The F32_BOUND entry of a column: itself, or a channel column's statistic (rem_var -> var)."""
    return column if column in F32_BOUND else column.split("_", 1)[1]


def f32_tolerance(columns: Sequence[str], f64: np.ndarray, eigenvalues: np.ndarray, var_rho: np.ndarray,
                  grid: PolarGrid) -> np.ndarray:
    """The F32_BOUND tolerance of every value of ``f64`` ([m, d] table-form features of m cells):
    ``eigenvalues`` [m, 3] (ascending) and ``var_rho`` [m] are each cell's float64 covariance
    eigenvalues and variance of planar range (``verify.feature_parity.cell_conditioning``)."""
    f64 = np.asarray(f64, dtype=np.float64)
    lam = np.maximum(np.asarray(eigenvalues, dtype=np.float64), F.EIG_FLOOR)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = {
            "normal": lam[:, 2] / np.maximum(lam[:, 1] - lam[:, 0], np.finfo(float).tiny),
            "radial": grid.dr**2 / np.maximum(np.asarray(var_rho, dtype=np.float64), np.finfo(float).tiny),
            "lambda1": F32_U * lam[:, 2] / lam[:, 0],
        }
    tol = np.empty_like(f64)
    for j, name in enumerate(columns):
        A, R, C, kind = F32_BOUND[f32_bound_key(name)]
        logged = name.removesuffix("_ref") in F.GEOMETRIC
        v = np.abs(np.exp(f64[:, j]) - F.LOG_EPS) if logged else np.abs(f64[:, j])
        k = np.zeros_like(v) if kind is None else kappa[kind] * (v if kind == "lambda1" else 1.0)
        tol[:, j] = F32_U * (A + R * v + C * k) * (np.exp(-f64[:, j]) if logged else 1.0)
    return tol

MAX_POINTS = 0xFFFFFFFE  # point indices and counts are uint32 in the workspace
# atan(t) ~ t * sum_k ATAN_POLY[k] t^(2k) on [0, 1]: a least-squares fit on 40001 Chebyshev
# nodes (fit_atan_poly); fixed here so emission does not depend on the machine's LAPACK.
ATAN_POLY = (
    0.999999999549736, -0.3333332776384456, 0.19999807870030412, -0.14282689284613834,
    0.11084431180205173, -0.08943730660920393, 0.0714892361091901, -0.052601309798647834,
    0.03231711807634024, -0.014773261583244485, 0.004311985741948323, -0.0005905181279405713,
)
ATAN_POLY_ERR = 2.5e-11  # max |t*P(t^2) - atan(t)| on [0, 1], checked by tests/test_cfeatures_build.py
_EPS = 2.0**-52
_CHANNEL_COLUMN = {"rem": 3, "refl": 4}
_FORMULA = re.compile(r"#define TK_(FEATURE|CHANNEL)_(\w+?)(\(K\))? (.+)")


@lru_cache(maxsize=1)
def formulas() -> tuple[dict[str, str], dict[str, str]]:
    """({column: C expression}, {channel statistic: C expression in the slot K}) from
    templates/features/formulas.h, placeholders unexpanded."""
    columns: dict[str, str] = {}
    stats: dict[str, str] = {}
    for line in (templates_dir() / "features" / "formulas.h").read_text().splitlines():
        m = _FORMULA.fullmatch(line)
        if m:
            (stats if m.group(1) == "CHANNEL" else columns)[m.group(2)] = m.group(4)
    return columns, stats


def known_features() -> set[str]:
    """Every column the C extractor has a formula for."""
    columns, stats = formulas()
    return set(columns) | {f"{p}_{s}" for p in _CHANNEL_COLUMN for s in stats}


def _model_parts(model_ir: Any) -> tuple[list[str], dict | None, str, dict, Domain | None]:
    """(feature names, normalisation dict, model sha256, intensity scales, domain) from an ir.IR or its
    to_dict()."""
    d = model_ir.to_dict() if hasattr(model_ir, "to_dict") else dict(model_ir)
    names = [str(n) for n in d["model"]["feature_names"]]
    norm = d.get("normalization")
    scales = dict(d.get("deployment", {}).get("intensity_scales", {}))
    dom = d.get("domain")
    domain = None if dom is None else Domain(tuple(map(float, dom["lo"])), tuple(map(float, dom["hi"])), float(dom["margin"]))
    return names, norm, str(d["model"].get("sha256", "")), scales, domain


def resolve_features(feature_set: str | Sequence[str] | None, model_names: list[str] | None) -> list[str]:
    """The column list to emit: the model's if given (it must agree with ``feature_set``)."""
    if isinstance(feature_set, str):
        eigen = F.DEFAULT_EIGEN
        if model_names is not None and any(n.endswith("_ref") for n in model_names):
            eigen = "reference"
        names = F.feature_names(feature_set, eigen)
    elif feature_set is not None:
        names = [str(n) for n in feature_set]
    else:
        names = None
    if model_names is not None:
        if names is not None and names != model_names:
            raise InputError(
                f"{param('features')}: the model was trained on {len(model_names)} features "
                f"({', '.join(model_names[:3])}, ...), not on the {len(names)} of this feature set"
            )
        names = model_names
    if not names:
        raise InputError(f"{param('features')}: no feature set given and no model to take it from")
    known = known_features()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"{param('features')}: the C extractor has no formula for {', '.join(unknown)}")
    if len(set(names)) != len(names):
        raise InputError(f"{param('features')}: a feature name is repeated")
    return names


def fit_atan_poly(n_coef: int = 12, n_nodes: int = 40001) -> np.ndarray:
    """The least-squares fit that produced ATAN_POLY (kept to regenerate it)."""
    t = np.cos(np.linspace(0.0, np.pi, n_nodes)) * 0.5 + 0.5
    basis = np.stack([t * (t * t) ** k for k in range(n_coef)], axis=1)
    return np.linalg.lstsq(basis, np.arctan(t), rcond=None)[0]


def atan_poly(t: np.ndarray) -> np.ndarray:
    """The C fast path's polynomial with the same float64 operations (Estrin's scheme in t^2)."""
    c = ATAN_POLY
    s2 = t * t
    s4 = s2 * s2
    s8 = s4 * s4
    r0 = (c[0] + c[1] * s2) + (c[2] + c[3] * s2) * s4
    r1 = (c[4] + c[5] * s2) + (c[6] + c[7] * s2) * s4
    r2 = (c[8] + c[9] * s2) + (c[10] + c[11] * s2) * s4
    return t * ((r0 + r1 * s8) + r2 * (s8 * s8))


def _margins(grid: PolarGrid) -> tuple[float, float]:
    """Fractions of a cell within which the fast ring / sector index is recomputed exactly:
    8x the fast path's worst error (polynomial + the few roundings of the reconstruction)."""
    ring_err = 4.0 * _EPS * grid.rings  # u = (rho - r_min) * (1/dr) vs / dr, u <= rings
    sector_err = (ATAN_POLY_ERR + 8.0 * _EPS * 2.0 * math.pi) / grid.dtheta
    return 8.0 * ring_err, 8.0 * sector_err


def _f32_pair(v: Any) -> tuple[float, float]:
    """A high-precision value as float32 head + tail (hi + lo to ~2^-48 relative)."""
    hi = float(np.float32(float(v)))
    return hi, float(np.float32(float(v - hi)))


def f32_tolerances(grid: PolarGrid) -> tuple[float, float]:
    """(ring, sector) distances within which the float32 binning decides a boundary exactly
    (templates/features/f32/cell_of.c): 8x the worst float32 error of u = (sqrtf(r2) - r_min) / dr
    in ring units (r2, sqrtf, the subtraction and 1/dr: 3 ulp of rho, 2 of u) and of the
    pseudo-angle |y| / (|x| + |y|) against its float32 boundary (2 ulp + half an ulp)."""
    eps = 2.0**-24
    ring = 8.0 * eps * (3.0 * grid.r_max / grid.dr + 2.0 * grid.rings)
    return ring, 8.0 * 2.5 * eps


@lru_cache(maxsize=8)
def sector_table(grid: PolarGrid) -> dict[str, Any]:
    """The float32 binning's tables (templates/features/f32/cell_of.c).  In quadrant q the
    pseudo-angle f = tan(a) / (1 + tan(a)) of the angle a past q * pi/2 grows from 0 to 1, at least
    half as fast as a; bins of width 1/K centred on b/K (b = 0..K: bin = (int)(f K + 0.5)) hold at most
    one sector boundary each when K >= 2 / dtheta, and K, a power of two, is doubled until no
    boundary lies within 4x the sector tolerance of a bin edge (there, a point could fall in either
    bin).  Returns K, per bin the sector at its start ("base") and the float32 pseudo-angle of the
    boundary inside it ("edge", 2 where none), and per sector boundary k its direction
    (cos, sin)(k dtheta) as float32 head and tail ("boundary": cos_hi, cos_lo, sin_hi, sin_lo)."""
    import mpmath

    if grid.sectors > MAX_F32_SECTORS:
        raise InputError(f"{param('grid')}: {grid.sectors} sectors; the float32 binning tables support at most "
                         f"{MAX_F32_SECTORS}")
    tol = f32_tolerances(grid)[1]
    with mpmath.workdps(40):
        theta = [2 * mpmath.pi * k / grid.sectors for k in range(grid.sectors)]
        fracs = []
        for q in range(4):
            ks = range(q * grid.sectors // 4 + 1, -(-(q + 1) * grid.sectors // 4))
            fracs.append([(k, float(np.float32(float(mpmath.sin(theta[k] - q * mpmath.pi / 2) / (
                mpmath.sin(theta[k] - q * mpmath.pi / 2) + mpmath.cos(theta[k] - q * mpmath.pi / 2)))))) for k in ks])
        boundary = [v for t in theta for v in (*_f32_pair(mpmath.cos(t)), *_f32_pair(mpmath.sin(t)))]
    bins = 1 << max(2, math.ceil(math.log2(2.0 / grid.dtheta)))
    while any(abs(f * bins - math.floor(f * bins) - 0.5) * 1.0 / bins < 4 * tol for q in fracs for _, f in q):
        bins *= 2
    base: list[int] = []
    edge: list[float] = []
    for q in range(4):
        first = q * grid.sectors // 4  # the sector holding the angle q * pi/2
        for b in range(bins + 1):
            lo, hi = (b - 0.5) / bins, (b + 0.5) / bins
            inside = [f for _, f in fracs[q] if lo < f < hi]
            if len(inside) > 1:
                raise AssertionError(f"sector_table: bin {b} of quadrant {q} holds {len(inside)} boundaries")
            base.append(first + sum(f <= lo for _, f in fracs[q]))
            edge.append(inside[0] if inside else 2.0)
    return {"bins": bins, "base": base, "edge": edge, "boundary": boundary}


def ring_boundaries(grid: PolarGrid) -> list[float]:
    """The squared radius of every ring boundary as float32 head and tail: r_min, r_min + k dr as
    grid.py's floor((rho - r_min) / dr) places them, and r_max (the annulus ends, both exclusive)."""
    from fractions import Fraction

    radii = [Fraction(grid.r_min)] + [Fraction(grid.r_min) + k * Fraction(grid.dr) for k in range(1, grid.rings)]
    radii.append(Fraction(grid.r_max))
    return [v for r in radii for v in _f32_pair(Fraction(r * r))]


def field_bounds(stride: int, prefixes: Sequence[str], scales: Mapping[str, float]) -> list[float | None]:
    """Each point field's bound (docs/features.md 2.4): a usable point has |field| below it. x, y, z:
    2^20 m; a channel the features read: data/features.channel_bound of its full scale; the
    remission field of a set that reads none: None (finite is enough)."""
    read = [F.channel_bound(scales[p]) for p in prefixes]
    return ([COORD_BOUND] * 3 + read + [None] * stride)[:stride]


def field_limits(bounds: Sequence[float | None]) -> list[str]:
    """The float32 path's test of each field's bound (``field_bounds``), as the C makes it: the float32
    bits of the bound (a power of two) shifted left by one, out of the sign, so that |v| < bound is
    (bits(v) << 1) < limit; a field without a bound gets infinity's (finite is enough)."""
    return [f"0x{(int(np.float32(np.inf if b is None else b).view(np.uint32)) << 1) & 0xFFFFFFFF:08x}u" for b in bounds]


def resolve_scales(feats: list[str], model_scales: Mapping[str, float], override: Mapping[str, float] | None) -> dict:
    """The full scale of each channel the features use: the override's, else the model's, else 1."""
    return scales_for(feats, {**model_scales, **(override or {})}, param("intensity_scale"))


def _selftest_cloud(grid: PolarGrid, stride: int) -> np.ndarray:
    """A fixed 256-point float32 cloud: six cells of 32 points (flat, sloped and stepped ground, a
    wall, a pole, a bush) and 64 points scattered over the annulus (they move the scene normal)."""
    rng = np.random.default_rng(20261214)
    rows = []
    shapes = ("flat", "slope", "step", "wall", "pole", "bush")
    for k, shape in enumerate(shapes):
        ring = (3 + 9 * k) % grid.rings
        sector = (11 + 37 * k) % grid.sectors
        r_in = grid.r_min + ring * grid.dr
        rho = rng.uniform(r_in + 0.1 * grid.dr, r_in + 0.9 * grid.dr, 32)
        phi = rng.uniform((sector + 0.1) * grid.dtheta, (sector + 0.9) * grid.dtheta, 32)
        z = -1.73 + 0.02 * rng.standard_normal(32)
        if shape == "slope":
            z += 0.2 * (rho - r_in)
        elif shape == "step":
            z += np.where(phi > (sector + 0.5) * grid.dtheta, 0.15, 0.0)
        elif shape in ("wall", "pole"):
            z += rng.uniform(0.0, 2.5, 32)
            if shape == "pole":
                rho = r_in + 0.5 * grid.dr + 0.03 * rng.standard_normal(32)
        elif shape == "bush":
            z += rng.uniform(0.0, 0.6, 32)
        rows.append(np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1))
    rho = rng.uniform(grid.r_min, grid.r_max, 64)
    phi = rng.uniform(0.0, 2.0 * np.pi, 64)
    rows.append(np.stack([rho * np.cos(phi), rho * np.sin(phi), -1.73 + 0.3 * rng.standard_normal(64)], axis=1))
    xyz = np.concatenate(rows)
    channels = rng.uniform(0.0, 1.0, (xyz.shape[0], stride - 3)) * np.array([1.0, 255.0][: stride - 3])
    return np.concatenate([xyz, channels], axis=1).astype(np.float32)


def _round_up(v: float, digits: int = 3) -> float:
    """v rounded up to ``digits`` significant digits (a tolerance printed short, never tighter)."""
    e = math.floor(math.log10(v)) - digits + 1
    r = float(f"{math.ceil(v / 10.0**e)}e{e}")
    return r if r >= v else float(f"{math.ceil(v / 10.0**e) + 1}e{e}")


def cell_conditioning(points: np.ndarray, grid: PolarGrid, cell_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each listed cell's float64 covariance eigenvalues [m, 3] and variance of planar range [m]
    (the conditioning F32_BOUND refers to), from points [n, >= 3]."""
    xyz = np.ascontiguousarray(np.asarray(points, dtype=np.float64)[:, :3])
    b = grid.bin(xyz)
    keep = np.isin(b.cell_ids, cell_ids)
    seg = b.segment_of_points()
    p = xyz[b.order]
    mean = np.add.reduceat(p, b.starts, axis=0) / b.counts[:, None]
    d = p - mean[seg]
    cov = np.add.reduceat(d[:, :, None] * d[:, None, :], b.starts, axis=0) / b.counts[:, None, None]
    rho = np.hypot(p[:, 0], p[:, 1])
    dr = rho - (np.add.reduceat(rho, b.starts) / b.counts)[seg]
    var_rho = np.add.reduceat(dr * dr, b.starts) / b.counts
    return np.linalg.eigvalsh(cov)[keep], var_rho[keep]


def selftest_context(grid: PolarGrid, feats: list[str], stride: int, scales: Mapping[str, float]) -> dict[str, Any]:
    """Golden vectors for NAME_features_selftest: the cloud, its valid cells and their features
    by features.py at the baked intensity scales (rounded to 12 significant digits so the literals
    do not depend on the machine's LAPACK/libm last bits; the self-test tolerance is 1e-6 relative)."""
    pts = _selftest_cloud(grid, stride)
    wide = pts.astype(np.float64)
    scan = Scan(xyz=np.ascontiguousarray(wide[:, :3]), remission=np.ascontiguousarray(wide[:, 3]),
                reflectivity=np.ascontiguousarray(wide[:, 4]) if stride == 5 else None,
                remission_scale=scales.get("rem", 1.0), reflectivity_scale=scales.get("refl", 1.0))
    base = "full" if stride == 5 else "geom+remission"
    columns: dict[str, np.ndarray] = {}
    ids = None
    for eigen in F.EIGEN_CONVENTIONS:
        ids, X = F.compute_features(scan, grid, base, eigen=eigen)
        columns.update(zip(F.feature_names(base, eigen), X.T))
    expected = np.stack([columns[f] for f in feats], axis=1)
    counts = np.bincount(grid.cell_of(wide[:, :3])[grid.cell_of(wide[:, :3]) >= 0], minlength=grid.n_cells)
    return {
        "points": [float(v) for v in pts.ravel()],
        "n_points": int(pts.shape[0]),
        "cells": [int(c) for c in ids],
        "counts": [int(counts[c]) for c in ids],
        "expected": [[float(f"{v:.12g}") for v in row] for row in expected],
        # plus the goldens' own 12-digit rounding; 3 significant digits, rounded up
        "f32_tol": [[_round_up(t + 1e-11 * abs(e) + 1e-12) for t, e in zip(trow, erow)]
                    for trow, erow in zip(f32_tolerance(feats, expected, *cell_conditioning(wide, grid, ids), grid),
                                          expected)],
    }


def features_context(
    name: str, grid: PolarGrid, feature_set: str | Sequence[str] | None, model_ir: Any | None = None,
    intensity_scales: Mapping[str, float] | None = None, ood: str = DEFAULT_OOD,
) -> dict[str, Any]:
    """The typed template context (everything the templates print). ``intensity_scales`` overrides
    the model's full scales (a sensor other than the training one); ``ood``: classify_scan's answer for
    a cell the model flags outside its domain (manifest.OOD_POLICIES)."""
    check_c_identifier(name, param("name"))
    model_names, norm, sha, model_scales, domain = (_model_parts(model_ir) if model_ir is not None
                                                    else (None, None, "", {}, None))
    feats = resolve_features(feature_set, model_names)
    scales = resolve_scales(feats, model_scales, intensity_scales)
    prefixes = [p for p in _CHANNEL_COLUMN if any(f.startswith(p + "_") for f in feats)]
    channels = [_CHANNEL_COLUMN[p] for p in prefixes]
    stride = 5 if "refl" in prefixes else 4
    if grid.n_cells > 0xFFFFFFFD:
        raise InputError(f"{param('grid')}: {grid.n_cells} cells do not fit the uint32 cell ids")
    small = grid.n_cells <= 0xFFFD
    log_features = [f for f in feats if f.removesuffix("_ref") in F.GEOMETRIC]
    if norm is not None:
        std = [float(v) for v in norm["std"]]
        if len(std) != len(feats) or not all(math.isfinite(v) and v > 0.0 for v in std):
            raise InputError(f"{param('model')}: normalisation std must be finite and > 0 for every feature")
    info = (
        f"{name}_features travkan-codegen {__version__}; grid {grid.rings}x{grid.sectors} "
        f"{grid.r_min!r}..{grid.r_max!r} m min_points {grid.min_points}; points x,y,z,rem"
        f"{',refl' if stride == 5 else ''}; intensity {describe(scales)}; features {','.join(feats)}; "
        f"model-sha256 {sha or 'none'}; "
        f"flags {' '.join(FLAGS_PARITY)}"
    )
    selftest = selftest_context(grid, feats, stride, scales)
    tokens = {**_generation_tokens(grid, len(feats), stride, selftest), "GEN_HAS_DOMAIN": "1" if domain else "0"}
    slots = {p: i for i, p in enumerate(prefixes)}
    bounds = field_bounds(stride, prefixes, scales)
    sectors = sector_table(grid)
    return {
        "name": name,
        "NAME": name.upper(),
        "version": __version__,
        "grid": {
            "rings": grid.rings,
            "sectors": grid.sectors,
            "n_cells": grid.n_cells,
            "r_min": grid.r_min,
            "r_max": grid.r_max,
            "dr": grid.dr,
            "dtheta": grid.dtheta,
            "min_points": grid.min_points,
        },
        "two_pi": 2.0 * math.pi,
        "atan_poly": list(ATAN_POLY),
        "atan_err": ATAN_POLY_ERR,
        "ring_area": [float(a) for a in grid.ring_area(range(grid.rings))],
        "features": feats,
        "log_features": log_features,
        "channels": channels,
        "channel_scales": [{"name": CHANNELS[p], "macro": CHANNELS[p].upper(), "scale": scales[p],
                            "inv": inverse(scales)[p], "mul_f32": f" * {c_float(inverse(scales)[p], 'f32')}"}
                           for p in prefixes],
        "channels_doc": "x, y, z, remission" + (", reflectivity" if stride == 5 else ""),
        "stride": stride,
        "field_bound": bounds,
        "cell_type": "uint16_t" if small else "uint32_t",
        "cell_bytes": 2 if small else 4,
        "cell_none": 0xFFFF if small else 0xFFFFFFFF,
        "max_points": MAX_POINTS,
        "eig_floor": F.EIG_FLOOR,
        "log_eps": F.LOG_EPS,
        "rho_var_eps": F.RHO_VAR_EPS,
        "has_norm": norm is not None,
        "norm_mean": [float(v) for v in norm["mean"]] if norm is not None else [],
        "norm_inv_std": [float(v) for v in 1.0 / np.asarray(norm["std"], dtype=np.float64)] if norm is not None else [],
        "norm_clip": float(norm["clip"]) if norm is not None else 0.0,
        "domain": None if domain is None else dict(zip(("lo", "hi"), (v.tolist() for v in domain_bounds(domain)))),
        "model_sha256": sha,
        "info": info,
        "flags": " ".join(FLAGS_PARITY),
        "selftest": selftest,
        "c_tokens": tokens,
        "f64": _precision_context(name, "f64", feats, slots, tokens, log_features),
        "f32": _precision_context(name, "f32", feats, slots, tokens, log_features),
        "sector_bins": sectors["bins"],
        "sector_base": sectors["base"],
        "sector_edge": sectors["edge"],
        "sector_boundary": sectors["boundary"],
        "ring_boundary": ring_boundaries(grid),
        "field_limits": field_limits(bounds),
        "bound_exp": BOUND_EXP,
        "sum_block": F32_SUM_BLOCK,
        "ood": ood,
    }


def _precision_tokens(name: str, p: str) -> dict[str, str]:
    """Values of the precision placeholders of templates/features/*.c (see features/contract.h):
    libm's functions in float64, the extractor's own in float32 (features/f32/)."""
    f32 = p == "f32"

    def lit(v: float) -> str:
        return c_float(v, p)

    return {
        PRECISION: p, "fp_real": "float" if f32 else "double", "fp_bits": "uint32_t" if f32 else "uint64_t",
        "REAL_ZERO": lit(0.0), "REAL_ONE": lit(1.0),
        "REAL_EXP_SHIFT": "23" if f32 else "52", "REAL_EXP_FIELD": "0xffu" if f32 else "0x7ffu",
        "REAL_EXP_BIAS": "127" if f32 else "1023",
        "REAL_JACOBI_TINY": lit(3e-16 if f32 else 1e-33), "REAL_THETA_BIG": lit(1e4 if f32 else 1e8),
        "REAL_DISP_EPS": lit(F.DISP_EPS), "REAL_CHANNEL_VAR_EPS": lit(F.CHANNEL_VAR_EPS),
        "fp_sqrt": "sqrtf" if f32 else "sqrt", "fp_fabs": "fabsf" if f32 else "fabs",
        "fp_log": f"{name}_feat_log_f32" if f32 else "log", "fp_cbrt": f"{name}_feat_cbrt_f32" if f32 else "cbrt",
        "fp_widen": f"{name}_feat_widen" if f32 else "(double)",
        "tk_feat_exp_fp": f"{name}_feat_exp_f32" if f32 else "exp",
        "tk_features_classify_scan_fp": f"{name}_features_classify_scan{'' if f32 else '_f64'}",
    }


def _precision_context(name: str, p: str, feats: list[str], slots: dict[str, int], gen: dict[str, str],
                       log_features: list[str]) -> dict[str, Any]:
    """One precision's part of the template context: its tokens, its expanded formulas and which of
    the optional functions they call (an unused static function would not compile -Werror)."""
    tokens = _precision_tokens(name, p)
    formulas = _expand_formulas(name, feats, slots, {**gen, **tokens})
    text = " ".join(formulas)
    angle = f"{name}_feat_angle_{p}" in text
    return {
        "name": p, "T": tokens["fp_real"], "tokens": tokens, "formulas": formulas, "log": tokens["fp_log"],
        "needs": {"angle": angle, "clip1": f"{name}_feat_clip1_{p}" in text or (angle and p == "f64"),
                  "log": bool(log_features) or tokens["fp_log"] + "(" in text,
                  "cbrt": tokens["fp_cbrt"] + "(" in text},
    }


def _generation_tokens(grid: PolarGrid, dim: int, stride: int, selftest: dict[str, Any]) -> dict[str, str]:
    """Values of the GEN_ placeholders of templates/features/*.c (see features/contract.h)."""
    ring_margin, sector_margin = _margins(grid)
    ring_tol, sector_tol = f32_tolerances(grid)
    bins = sector_table(grid)["bins"]
    n_points, n_cells = selftest["n_points"], len(selftest["cells"])

    def f64(v: float) -> str:
        return c_float(v, "f64")

    def f32(v: float) -> str:
        return c_float(v, "f32")

    return {
        "GEN_RINGS_U": f"{grid.rings}u", "GEN_LAST_RING_U": f"{grid.rings - 1}u", "GEN_SECTORS_U": f"{grid.sectors}u",
        "GEN_CELLS_U": f"{grid.n_cells}u", "GEN_STARTS_U": f"{grid.n_cells + 1}u",
        "GEN_DIM": str(dim), "GEN_DIM_U": f"{dim}u", "GEN_DIM_AND_LOGITS_U": f"{dim + 2}u",
        "GEN_STRIDE": str(stride), "GEN_STRIDE_U": f"{stride}u",
        "GEN_R_MIN": str(grid.r_min), "GEN_R_MAX": str(grid.r_max), "GEN_MIN_POINTS": str(grid.min_points),
        "GEN_INV_DR": f64(1.0 / grid.dr), "GEN_INV_DTHETA": f64(1.0 / grid.dtheta),
        "GEN_RING_MARGIN_LO": f64(ring_margin), "GEN_RING_MARGIN_HI": f64(1.0 - ring_margin),
        "GEN_SECTOR_MARGIN_LO": f64(sector_margin), "GEN_SECTOR_MARGIN_HI": f64(1.0 - sector_margin),
        "GEN_PI": f64(math.pi), "GEN_HALF_PI": f64(0.5 * math.pi),
        "GEN_INV_DR_F32": f32(1.0 / grid.dr), "GEN_R_MIN_F32": f32(grid.r_min),
        "GEN_SECTOR_BINS_U": f"{bins}u", "GEN_SUM_BLOCK_U": f"{F32_SUM_BLOCK}u", "GEN_RINGS_I": str(grid.rings),
        "GEN_RING_TOL_F32": f32(ring_tol), "GEN_SECTOR_TOL_F32": f32(sector_tol),
        "GEN_R_LO2_F32": f32(grid.r_min**2 * (1 - 2.0**-18)), "GEN_R_HI2_F32": f32(grid.r_max**2 * (1 + 2.0**-18)),
        "GEN_ST_POINTS": str(n_points), "GEN_ST_POINTS_U": f"{n_points}u", "GEN_ST_POINTS_F64": f"{n_points}.0",
        "GEN_ST_CELLS": str(n_cells), "GEN_ST_CELLS_U": f"{n_cells}u", "GEN_ST_MAX_COUNT": str(max(selftest["counts"])),
    }


def _expand_formulas(name: str, feats: list[str], slots: dict[str, int], tokens: dict[str, str]) -> list[str]:
    """Each column's C expression (formulas.h) with K (the channel's slot) and the placeholders expanded."""
    columns, stats = formulas()
    out = []
    for feat in feats:
        if feat in columns:
            out.append(expand(columns[feat], "templates/features/formulas.h", name, tokens))
        else:
            prefix, stat = feat.split("_", 1)
            out.append(expand(stats[stat], "templates/features/formulas.h", name, tokens, {"K": str(slots[prefix])}))
    return out


def render_features(
    name: str, grid: PolarGrid, feature_set: str | Sequence[str] | None, model_ir: Any | None = None,
    intensity_scales: Mapping[str, float] | None = None, ood: str = DEFAULT_OOD,
) -> dict[str, str]:
    """{file name: text} for NAME_features.h and NAME_features.c (byte-deterministic)."""
    ctx = features_context(name, grid, feature_set, model_ir, intensity_scales, ood)
    return {
        f"{name}_features.h": render("features.h.j2", **ctx),
        f"{name}_features.c": render("features.c.j2", **ctx),
    }


def emit_features(
    out_dir: str | Path,
    name: str = "travkan",
    grid: PolarGrid | None = None,
    feature_set: str | Sequence[str] | None = F.DEFAULT_FEATURE_SET,
    model_ir: Any | None = None,
    intensity_scales: Mapping[str, float] | None = None,
    ood: str = DEFAULT_OOD,
) -> list[Path]:
    """Write NAME_features.{h,c} into ``out_dir`` (atomically) and return their paths.

    ``feature_set``: a features.FEATURE_SETS key, an explicit list of column names, or None to
    take the columns from ``model_ir`` (an ir.IR or its dict), whose normalisation is then baked
    in for NAME_features_normalize_* and -DNAME_CLASSIFY_NORMALIZE. ``intensity_scales`` overrides
    the model's channel scales; ``ood``: classify_scan's answer for a cell outside the model's domain.
    """
    return write_files(render_features(name, grid or PolarGrid(), feature_set, model_ir, intensity_scales, ood),
                       out_dir)


def source_sha256(texts: dict[str, str]) -> str:
    """Content hash of an emitted pair (for hash-named parity builds)."""
    h = hashlib.sha256()
    for fname in sorted(texts):
        h.update(fname.encode() + b"\0" + texts[fname].encode())
    return h.hexdigest()
