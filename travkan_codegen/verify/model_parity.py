"""Generated model C (through verify/cffi_build.py) and NumPy against torch: loaders and comparisons.

``build_c_model`` loads NAME.c/NAME.h in cffi API mode, ``load_c_abi`` dlopens the shipped .c
built alone (what firmware links); both return a ``CModel``. The rest are the references (torch
float64/float32, the IR through ir.reference), error measures and the parity matrices that
tests and ``travkan-codegen verify`` print.
"""

from __future__ import annotations

import copy
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..ir.reference import FLAG_CLIPPED, FLAG_NONFINITE, FLAG_OUT_OF_GRID, forward, normalize
from .cffi_build import FLAGS_PARITY, build_cffi, cdef_of, compile_shared, digest, dlopen

TIE_MARGIN = 1e-4
_LOADED: dict[str, Any] = {}


@dataclass
class CModel:
    """A loaded generated model. Calling it runs ONE ``NAME_f32_batch`` call: X float32 [n, d] -> logits."""

    name: str
    ffi: Any
    lib: Any
    n_in: int
    n_out: int
    path: Path

    def _batch(self, X: np.ndarray, dtype, fn: Callable) -> tuple[np.ndarray, int]:
        X = np.ascontiguousarray(X, dtype=dtype)
        if X.ndim != 2 or X.shape[1] != self.n_in:
            raise ValueError(f"{self.name}: X must be [n, {self.n_in}], got {X.shape}")
        Y = np.empty((X.shape[0], self.n_out), dtype=dtype)
        ctype = "float[]" if dtype == np.float32 else "double[]"
        flags = fn(self.ffi.from_buffer(ctype, X), self.ffi.from_buffer(ctype, Y, require_writable=True), X.shape[0])
        return Y, int(flags)

    def f32(self, X: np.ndarray) -> tuple[np.ndarray, int]:
        return self._batch(X, np.float32, getattr(self.lib, f"{self.name}_f32_batch"))

    def f64(self, X: np.ndarray) -> tuple[np.ndarray, int]:
        return self._batch(X, np.float64, getattr(self.lib, f"{self.name}_f64_batch"))

    def classify(self, X: np.ndarray) -> tuple[np.ndarray, int]:
        """``NAME_classify_f32_batch``: X float32 [n, d] -> (decisions uint8 [n], flags OR-ed)."""
        X = np.ascontiguousarray(X, dtype=np.float32)
        out = np.full(X.shape[0], 7, dtype=np.uint8)
        flags = getattr(self.lib, f"{self.name}_classify_f32_batch")(
            self.ffi.from_buffer("float[]", X), self.ffi.from_buffer("unsigned char[]", out, require_writable=True),
            X.shape[0])
        return out, int(flags)

    def _rows(self, X: np.ndarray, dtype, suffix: str) -> tuple[np.ndarray, np.ndarray]:
        """Per-row flags (one single-cell call per row: test-sized inputs only)."""
        X = np.ascontiguousarray(X, dtype=dtype)
        Y = np.empty((X.shape[0], self.n_out), dtype=dtype)
        ctype = "float *" if dtype == np.float32 else "double *"
        fn = getattr(self.lib, f"{self.name}_{suffix}")
        flags = np.empty(X.shape[0], dtype=np.int64)
        for r in range(X.shape[0]):
            flags[r] = fn(self.ffi.cast(ctype, self.ffi.from_buffer(X[r])),
                          self.ffi.cast(ctype, self.ffi.from_buffer(Y[r], require_writable=True)))
        return Y, flags

    def f32_rows(self, X):
        return self._rows(X, np.float32, "f32")

    def f64_rows(self, X):
        return self._rows(X, np.float64, "f64")

    def f32_prenormalized(self, Z):
        return self._rows(Z, np.float32, "f32_prenormalized")

    def f64_prenormalized(self, Z):
        return self._rows(Z, np.float64, "f64_prenormalized")

    def info(self) -> str:
        return self.ffi.string(getattr(self.lib, f"{self.name}_info")()).decode()

    def selftest(self) -> tuple[int, float]:
        err = self.ffi.new("double *")
        return int(getattr(self.lib, f"{self.name}_selftest")(err)), float(err[0])

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return self.f32(X)[0]


def build_c_model(c_path: str | Path, h_path: str | Path, name: str, *, extra_flags: Sequence[str] = (),
                  selftest: bool = False) -> CModel:
    """The generated model NAME.c/NAME.h through cffi API mode; calling the result runs ONE
    ``NAME_f32_batch`` call (float32 [n, d] -> logits), which is what benchmarks should time."""
    flags = [*FLAGS_PARITY, *extra_flags, *([f"-D{name.upper()}_WITH_SELFTEST"] if selftest else [])]
    cdef = cdef_of(Path(h_path).read_text(), name, selftest=selftest)
    ffi, lib, so = build_cffi([c_path], [h_path], cdef, flags=flags, tag=name)
    return CModel(name, ffi, lib, int(getattr(lib, f"{name.upper()}_N_IN")), int(getattr(lib, f"{name.upper()}_N_OUT")),
                  so)


def load_c_abi(c_path: str | Path, h_path: str | Path, name: str, flags: Sequence[str] = FLAGS_PARITY) -> CModel:
    """ABI mode: dlopen the artifact built standalone, with the header's cdef block."""
    so = compile_shared(c_path, name, flags)
    ffi, lib = dlopen(so, cdef_of(Path(h_path).read_text(), name))
    return CModel(name, ffi, lib, int(getattr(lib, f"{name.upper()}_N_IN")), int(getattr(lib, f"{name.upper()}_N_OUT")), so)


# -- references and comparisons ------------------------------------------------------------------
def torch_logits(model, X: np.ndarray, dtype: str = "f64", normalized: bool = False) -> np.ndarray:
    """The torch model's logits in float64 (``model.double()``) or float32."""
    import torch  # only the torch references need it: loading and comparing C/NumPy never imports torch

    m = copy.deepcopy(model).double() if dtype == "f64" else copy.deepcopy(model).float()
    tdtype = torch.float64 if dtype == "f64" else torch.float32
    with torch.no_grad():
        x = torch.as_tensor(np.asarray(X), dtype=tdtype)
        y = m.forward_normalized(x) if normalized else m(x)
    return y.numpy()


def rel_err(a: np.ndarray, ref: np.ndarray) -> float:
    """max |a - ref| / max(1, |ref|) over all entries (0 for empty)."""
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(a.astype(np.float64) - ref) / np.maximum(1.0, np.abs(ref))))


def ulp_err(a32: np.ndarray, ref32: np.ndarray) -> float:
    """max |a - ref| in float32 ULPs of max(|ref|, 1): a relative bound that stays finite near 0."""
    if a32.size == 0:
        return 0.0
    scale = np.spacing(np.maximum(np.abs(ref32.astype(np.float32)), np.float32(1.0)))
    return float(np.max(np.abs(a32.astype(np.float64) - ref32.astype(np.float64)) / scale))


def argmax_mismatches(a: np.ndarray, ref: np.ndarray, margin: float = TIE_MARGIN) -> int:
    """Cells whose predicted class differs, not counting near ties (|logit gap| < margin in ref)."""
    top2 = np.sort(ref, axis=1)[:, -2:]
    clear = (top2[:, 1] - top2[:, 0]) >= margin
    return int(np.sum((np.argmax(a, axis=1) != np.argmax(ref, axis=1)) & clear))


def knot_probe_rows(ir, base: np.ndarray) -> np.ndarray:
    """Normalised rows that put each layer-0 input on every knot, one ulp either side, the grid ends
    and outside the grid; the other columns come from ``base`` (one normalised row)."""
    layer = ir.layers[0]
    rows = []
    for i, grid in enumerate(layer.grids):
        g = np.asarray(grid)
        pts = np.concatenate([g, np.nextafter(g, -np.inf), np.nextafter(g, np.inf),
                              [g[0] - 1.0, g[-1] + 1.0, g[0] - 1e3, g[-1] + 1e3, 0.0]])
        block = np.repeat(base[None, :], len(pts), axis=0)
        block[:, i] = pts
        rows.append(block)
    return np.concatenate(rows)


def edge_rows(ir) -> np.ndarray:
    """Raw rows: zeros, +-large, and the mean (normalised 0)."""
    d = ir.n_in
    mean = np.asarray(ir.normalization.mean)
    return np.stack([np.zeros(d), np.full(d, 1e30), np.full(d, -1e30), mean, mean + 1e6, mean - 1e6])


def nonfinite_rows(d: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows with NaN / +Inf / -Inf in one column, and whether each row has a NaN."""
    rows, has_nan = [], []
    for col in sorted({0, d // 2, d - 1}):
        for v in (np.nan, np.inf, -np.inf):
            r = np.ones(d)
            r[col] = v
            rows.append(r)
            has_nan.append(np.isnan(v))
    return np.asarray(rows), np.asarray(has_nan)


@dataclass
class ParityRow:
    check: str
    n: int
    value: float
    bound: float
    unit: str

    @property
    def ok(self) -> bool:
        return self.value <= self.bound


def format_table(rows: list[ParityRow]) -> str:
    lines = [f"{'check':<44} {'n':>7} {'measured':>12} {'bound':>12} {'unit':<10} ok"]
    for r in rows:
        lines.append(f"{r.check:<44} {r.n:>7d} {r.value:>12.3e} {r.bound:>12.3e} {r.unit:<10} {'yes' if r.ok else 'NO'}")
    return "\n".join(lines)


# float32 budget, measured (docs/codegen.md): worst 205 ULP at max(|y|, 1) over five random [d,24,2]
# models (G 8..48, cells and knot probes), where C's and torch's own float32 errors against float64
# are alike (ratio <= 1.8). The bound leaves 2.5x headroom; NO_WORSE_THAN_TORCH caps the ratio.
F32_ULP_BOUND = 512.0
NO_WORSE_THAN_TORCH = 3.0


def spline_parity(model, cm: CModel, ir, X: np.ndarray) -> list[ParityRow]:
    """The spline-form matrix: C f64 vs torch f64, C f32 vs torch f32, knots, edges, non-finite."""
    out: list[ParityRow] = []
    X = np.asarray(X, dtype=np.float32).astype(np.float64)
    t64, t32 = torch_logits(model, X, "f64"), torch_logits(model, X, "f32")
    c64, _ = cm.f64(X)
    c32, _ = cm.f32(X)
    out.append(ParityRow("C f64 vs torch f64 (cells)", len(X), rel_err(c64, t64), 1e-12, "rel"))
    out.append(ParityRow("C f32 vs torch f32 (cells)", len(X), ulp_err(c32, t32), F32_ULP_BOUND, "ulp@max(1,|y|)"))
    out.append(ParityRow("C f32 argmax != torch f32 (non-tie cells)", len(X), argmax_mismatches(c32, t32), 0, "cells"))
    torch_err = float(np.max(np.abs(t32 - t64))) if len(X) else 0.0
    c_err = float(np.max(np.abs(c32 - t64))) if len(X) else 0.0
    out.append(ParityRow("|C f32 - torch f64| / |torch f32 - torch f64|", len(X), c_err / max(torch_err, 1e-30),
                         NO_WORSE_THAN_TORCH, "ratio"))
    z, _ = normalize(ir.normalization, X[:1])
    Z = knot_probe_rows(ir, z[0])
    k64, _ = cm.f64_prenormalized(Z)
    out.append(ParityRow("C f64 vs torch f64 (knots +-1ulp, grid ends)", len(Z),
                         rel_err(k64, torch_logits(model, Z, "f64", normalized=True)), 1e-12, "rel"))
    Z32 = Z.astype(np.float32)
    k32, _ = cm.f32_prenormalized(Z32)
    out.append(ParityRow("C f32 vs torch f32 (knots +-1ulp, grid ends)", len(Z),
                         ulp_err(k32, torch_logits(model, Z32, "f32", normalized=True)), F32_ULP_BOUND, "ulp@max(1,|y|)"))
    E = edge_rows(ir)
    e64, _ = cm.f64(E)
    out.append(ParityRow("C f64 vs torch f64 (0, +-large, mean)", len(E), rel_err(e64, torch_logits(model, E, "f64")),
                         1e-12, "rel"))
    N, has_nan = nonfinite_rows(ir.n_in)
    y, flags = cm.f64_rows(N)
    ref_inf = torch_logits(model, N[~has_nan], "f64")
    bad = int(np.sum((flags & FLAG_NONFINITE) == 0) + np.sum(y[has_nan] != 0.0) + np.sum(flags[has_nan] != FLAG_NONFINITE))
    out.append(ParityRow("NaN/Inf rows: flag set, NaN -> 0 logits", len(N), bad, 0, "failures"))
    out.append(ParityRow("C f64 vs torch f64 (+-Inf clipped)", int((~has_nan).sum()), rel_err(y[~has_nan], ref_inf),
                         1e-12, "rel"))
    return out


def lite_parity(cm: CModel, ir, numpy_module, X: np.ndarray) -> list[ParityRow]:
    """Lite C f64 vs generated NumPy vs the IR evaluated by sympy lambdify (ir.reference)."""
    X = np.asarray(X, dtype=np.float64)
    ref, rflags = forward(ir, X)
    c64, _ = cm.f64(X)
    _, cflags = cm.f64_rows(X[:256])
    npy = numpy_module.predict_logits(X)
    c32, _ = cm.f32(X.astype(np.float32))
    return [
        ParityRow("lite C f64 vs sympy expression", len(X), rel_err(c64, ref), 1e-10, "rel"),
        ParityRow("lite NumPy vs sympy expression", len(X), rel_err(npy, ref), 1e-10, "rel"),
        ParityRow("lite C f64 vs lite NumPy", len(X), rel_err(c64, npy), 1e-10, "rel"),
        ParityRow("lite C f32 vs sympy expression", len(X), rel_err(c32, ref), 1e-3, "rel"),
        ParityRow("lite C f64 flags != reference flags", min(256, len(X)), int(np.sum(cflags != rflags[:256])), 0, "cells"),
    ]


def parity_rows(model, spline_ir, lite_ir, X: np.ndarray, folder: Path) -> list[ParityRow]:
    """The whole matrix of ``travkan-codegen verify``: the spline form of ``model`` (``spline_ir``) built in
    ``folder`` against torch, its self-test, the ABI build and its symbols; with ``lite_ir`` the Lite's
    C and NumPy against the IR's reference."""
    from ..emit import render
    from .cffi_build import exported_symbols

    rows = []
    for fname, text in render(spline_ir, "c", "travkan_spline").items():
        (folder / fname).write_text(text)
    c, h = folder / "travkan_spline.c", folder / "travkan_spline.h"
    cm = build_c_model(c, h, "travkan_spline", selftest=True)
    rows += spline_parity(model, cm, spline_ir, X)
    failures, _ = cm.selftest()
    rows.append(ParityRow("spline C self-test (embedded goldens)", 8, failures, 0, "failures"))
    abi = load_c_abi(c, h, "travkan_spline")
    same = float(np.max(np.abs(abi(X.astype(np.float32)) - cm(X.astype(np.float32))))) if len(X) else 0.0
    rows.append(ParityRow("ABI dlopen of the shipped .c vs API build (f32)", len(X), same, 0.0, "abs"))
    foreign = [s for s in exported_symbols(abi.path) if not s.startswith("travkan_spline_")]
    rows.append(ParityRow("exported symbols without the NAME_ prefix", 1, len(foreign), 0, "symbols"))
    if lite_ir is not None:
        for fname, text in render(lite_ir, "c", "travkan_lite").items():
            (folder / fname).write_text(text)
        lm = build_c_model(folder / "travkan_lite.c", folder / "travkan_lite.h", "travkan_lite")
        lite_numpy = load_numpy_source(render(lite_ir, "numpy", "travkan_lite")["travkan_lite.py"], "travkan_lite")
        rows += lite_parity(lm, lite_ir, lite_numpy, X)
    return rows


def load_numpy_source(text: str, name: str):
    """A generated NumPy module from the text the emitter just returned, never from a file: what
    runs is what was rendered from checked inputs (a file could be swapped between write and import)."""
    modname = f"_tk_np_{name}_{digest(text.encode())}"
    if modname not in _LOADED:
        module = types.ModuleType(modname)
        exec(compile(text, f"<generated {name}.py>", "exec"), module.__dict__)  # noqa: S102 (our own rendering)
        _LOADED[modname] = module
    return _LOADED[modname]


__all__ = ["CModel", "build_c_model", "load_c_abi", "torch_logits", "rel_err", "ulp_err", "argmax_mismatches",
           "spline_parity", "lite_parity", "parity_rows", "ParityRow", "format_table", "load_numpy_source", "FLAG_NONFINITE",
           "FLAG_OUT_OF_GRID", "FLAG_CLIPPED"]
