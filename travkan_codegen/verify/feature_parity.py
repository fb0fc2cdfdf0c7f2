"""The emitted C feature extractor through verify/cffi_build.py, compared with data/features.py.

``build`` emits NAME_features.{c,h} (with any model sources beside them) and loads them in cffi
API mode; ``CFeatures`` wraps the entry points with checked NumPy buffers. ``compare`` and
``precise_reference`` are the comparisons the parity tests and scripts/feature_parity_report.py use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..data.grid import PolarGrid
from ..emit.env import render
from ..emit.features import features_context, render_features
from .cffi_build import FLAGS_PARITY, build_cffi, stage_sources

ERROR_CODES = {-1: "null", -2: "workspace", -3: "align", -4: "too_many"}


@dataclass
class CResult:
    """One extractor call: return code, dense features [cells, d], valid mask, stats dict."""

    rc: int
    features: np.ndarray
    valid: np.ndarray
    stats: dict[str, Any]

    def cell_ids(self) -> np.ndarray:
        return np.flatnonzero(self.valid)


class CFeatures:
    """A compiled NAME_features.c with NumPy-friendly wrappers (test and benchmark harness)."""

    def __init__(self, ffi: Any, lib: Any, ctx: dict[str, Any], models: Sequence[str]):
        self.ffi, self.lib, self.ctx = ffi, lib, ctx
        self.name = ctx["name"]
        self.n_cells = ctx["grid"]["n_cells"]
        self.dim = len(ctx["features"])
        self.stride = ctx["stride"]
        self.models = tuple(models)
        self._fn = {k: getattr(self.lib, f"{self.name}_{k}") for k in
                    ("features_f32", "features_f64", "features_classify_scan", "features_classify_scan_f64",
                     "features_ws_bytes", "features_classify_ws_bytes")}

    # -- buffers -------------------------------------------------------------------------------
    def points(self, xyz: np.ndarray, *channels: np.ndarray, dtype=np.float32) -> np.ndarray:
        """Row-major [n, stride] point array from coordinates and intensity channels."""
        cols = [np.asarray(xyz, dtype=np.float64)] + [np.asarray(c, dtype=np.float64)[:, None] for c in channels]
        pts = np.concatenate(cols, axis=1) if cols[0].size or len(cols) > 1 else np.empty((0, self.stride))
        if pts.shape[1] != self.stride:
            raise ValueError(f"need {self.stride} fields per point, got {pts.shape[1]}")
        return np.ascontiguousarray(pts, dtype=dtype)

    def workspace_bytes(self, n_points: int, classify: bool = False) -> int:
        return int(self._fn["features_classify_ws_bytes" if classify else "features_ws_bytes"](n_points))

    def _workspace(self, n_points: int, classify: bool, ws_bytes: int | None) -> tuple[np.ndarray, int]:
        need = self.workspace_bytes(n_points, classify)
        size = need if ws_bytes is None else int(ws_bytes)
        # uint64 storage is 8-byte aligned; one guard word past the declared size catches overruns
        buf = np.full(max(size, 0) // 8 + 2, 0xA5A5A5A5A5A5A5A5, dtype=np.uint64)
        return buf, size

    def _stats(self, st: Any) -> dict[str, Any]:
        return {
            "n_points": int(st.n_points), "n_nonfinite": int(st.n_nonfinite), "n_outside": int(st.n_outside),
            "n_binned": int(st.n_binned), "n_valid_cells": int(st.n_valid_cells),
            "scene_normal": np.array([st.scene_normal[k] for k in range(3)]),
            "n_out_of_domain": int(st.n_out_of_domain),
        }

    # -- calls ---------------------------------------------------------------------------------
    def features(self, points: np.ndarray, ws_bytes: int | None = None, ws: np.ndarray | None = None) -> CResult:
        """Run NAME_features_f32/f64 (by the points' dtype); ws_bytes < need tests the guard."""
        pts = np.ascontiguousarray(points)
        if pts.ndim != 2 or pts.shape[1] != self.stride or pts.dtype not in (np.float32, np.float64):
            raise ValueError(f"points must be [n, {self.stride}] float32/float64, got {pts.shape} {pts.dtype}")
        n = pts.shape[0]
        buf, size = (ws, ws.nbytes if ws_bytes is None else ws_bytes) if ws is not None else self._workspace(n, False, ws_bytes)
        guard = buf[size // 8 + 1:].copy() if ws is None else None
        feats = np.full((self.n_cells, self.dim), np.nan)
        valid = np.full(self.n_cells, 7, dtype=np.uint8)
        st = self.ffi.new(f"{self.name}_features_scan_stats *")
        kind = "float" if pts.dtype == np.float32 else "double"
        rc = self._fn["features_f32" if kind == "float" else "features_f64"](
            self.ffi.from_buffer(f"{kind}[]", pts), n, self.ffi.from_buffer(buf, require_writable=True), size,
            self.ffi.from_buffer("double[]", feats, require_writable=True),
            self.ffi.from_buffer("unsigned char[]", valid, require_writable=True), st,
        )
        if guard is not None and not np.array_equal(buf[size // 8 + 1:], guard):
            raise AssertionError("the extractor wrote past the declared workspace size")
        return CResult(int(rc), feats, valid.astype(bool) if valid.max(initial=0) <= 1 else valid, self._stats(st))

    def point_cells(self, points: np.ndarray) -> np.ndarray:
        """Each point's cell id as the extractor binned it (read back from its workspace), -1 for a
        point outside the annulus or skipped."""
        n = points.shape[0]
        need = self.workspace_bytes(n)
        ws = np.zeros(need // 8 + 1, dtype=np.uint64)
        r = self.features(points, ws=ws, ws_bytes=need)
        if r.rc < 0:
            raise AssertionError(f"extractor returned {r.rc}")
        small = self.ctx["cell_bytes"] == 2
        off = (self.n_cells + 1) * 4 + n * 4
        cells = np.frombuffer(ws.tobytes()[off:off + self.ctx["cell_bytes"] * n],
                              dtype=np.uint16 if small else np.uint32).astype(np.int64)
        cells[cells >= self.n_cells] = -1  # the OUTSIDE / NONFINITE sentinels
        return cells

    def classify(self, points: np.ndarray, model: str, ws_bytes: int | None = None) -> tuple[int, np.ndarray, np.ndarray, dict]:
        """NAME_classify_scan[_f64] with a model compiled into the module (by its C name)."""
        pts = np.ascontiguousarray(points)
        n = pts.shape[0]
        buf, size = self._workspace(n, True, ws_bytes)
        f64 = pts.dtype == np.float64
        prob = np.full(self.n_cells, np.nan, dtype=np.float64 if f64 else np.float32)
        valid = np.full(self.n_cells, 7, dtype=np.uint8)
        st = self.ffi.new(f"{self.name}_features_scan_stats *")
        kind = "double" if f64 else "float"
        rc = self._fn["features_classify_scan_f64" if f64 else "features_classify_scan"](
            self.ffi.from_buffer(f"{kind}[]", pts), n, self.ffi.from_buffer(buf, require_writable=True), size,
            self.ffi.addressof(self.lib, model), self.ffi.from_buffer(f"{kind}[]", prob, require_writable=True),
            self.ffi.from_buffer("unsigned char[]", valid, require_writable=True), st,
        )
        return int(rc), prob, valid.astype(bool), self._stats(st)


def build(
    name: str = "travkan",
    grid: PolarGrid | None = None,
    feature_set: str | Sequence[str] | None = "geom+remission",
    model_ir: Any | None = None,
    *,
    model_sources: dict[str, str] | None = None,
    model_functions: Sequence[str] = (),
    extra_cflags: Sequence[str] = (),
    defines: Sequence[str] = (),
    intensity_scales: dict[str, float] | None = None,
) -> CFeatures:
    """Emit NAME_features.{c,h}, compile them (FLAGS_PARITY + extra) through the cffi builder and load them.

    model_sources: extra {file name: text} compiled alongside (a generated model, or a test
    model); model_functions: their batch functions as C names, reachable as fn pointers;
    intensity_scales: the channels' full scales baked in (default: the model's, else 1).
    """
    grid = grid or PolarGrid()
    ctx = features_context(name, grid, feature_set, model_ir, intensity_scales)
    texts = {**render_features(name, grid, feature_set, model_ir, intensity_scales), **(model_sources or {})}
    src = stage_sources(texts)
    ffi, lib, _ = build_cffi(
        sorted(src / f for f in texts if f.endswith(".c")), sorted(src / f for f in texts if f.endswith(".h")),
        render("verify/features_cdef.h.j2", **ctx, models=list(model_functions)),
        flags=[*FLAGS_PARITY, *extra_cflags, *(f"-D{d}" for d in defines)], tag="feat", features=name,
        models=model_functions,
    )
    return CFeatures(ffi, lib, ctx, model_functions)


def compare(c_feats: np.ndarray, ref: np.ndarray, rtol: float | np.ndarray, atol: float) -> dict[str, Any]:
    """Column-wise agreement of C vs reference features ([m, d] each, same cells).

    A value passes when |c - r| <= rtol * |r| + atol.  Returns the failures and, per column,
    the worst relative error max |c - r| / max(|r|, atol / rtol).  rtol may be an array (per value).
    """
    c = np.asarray(c_feats, dtype=np.float64)
    r = np.asarray(ref, dtype=np.float64)
    err = np.abs(c - r)
    ok = err <= rtol * np.abs(r) + atol
    rel = err / np.maximum(np.abs(r), atol / np.min(rtol))
    return {"ok": ok, "n_fail": int((~ok).sum()), "max_rel": rel.max(axis=0) if rel.size else np.zeros(r.shape[1:]),
            "fail_rows": np.flatnonzero(~ok.all(axis=1)) if ok.size else np.empty(0, dtype=np.int64)}


def _mp_eigh(a: np.ndarray, dps: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition of one symmetric 3x3 at ``dps`` digits (mpmath), ascending."""
    import mpmath

    with mpmath.workdps(dps):
        e, q = mpmath.eigsy(mpmath.matrix(a.tolist()))
        order = sorted(range(3), key=lambda i: e[i])
        w = np.array([float(e[i]) for i in order])
        v = np.array([[float(q[r, i]) for i in order] for r in range(3)])
    return w, v


def precise_reference(compute, *args, rows: np.ndarray | None = None, rel_gap: float = 1e-6, **kwargs):
    """Run features.compute_features with LAPACK's per-cell eigh refined to 40 digits (mpmath).

    eigh's error is ~eps*lambda_max in absolute terms, so the lambda_1 ratios and the normals of
    flat or nearly isotropic cells carry LAPACK rounding, not geometry; this gives the exact
    reference for them.  ``rows``: the cell rows to refine (indices into the valid cells); by
    default the cells whose smallest eigenvalue or an eigen-gap is below ``rel_gap`` x the largest.
    Returns (cell_ids, X, info) with info["n_refined"] and info["eigenvalues"] ([m, 3], refined).
    """
    original = np.linalg.eigh
    info: dict[str, Any] = {"n_refined": 0, "eigenvalues": None}

    def eigh(a, *a_args, **a_kwargs):
        w, v = original(a, *a_args, **a_kwargs)
        if a.ndim == 3 and a.shape[1:] == (3, 3):
            if rows is None:
                scale = np.maximum(np.abs(w[:, 2]), np.finfo(float).tiny)
                gaps = np.minimum(w[:, 0], np.minimum(w[:, 1] - w[:, 0], w[:, 2] - w[:, 1]))
                todo = np.flatnonzero(gaps < rel_gap * scale)
            else:
                todo = np.asarray(rows, dtype=np.int64)
            for i in todo:
                w[i], v[i] = _mp_eigh(a[i])
            info["n_refined"] += int(todo.size)
            info["eigenvalues"] = w.copy()
        return w, v

    np.linalg.eigh = eigh
    try:
        ids, X = compute(*args, **kwargs)
    finally:
        np.linalg.eigh = original
    return ids, X, info
