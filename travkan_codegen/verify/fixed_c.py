"""The generated fixed-point C (``export`` with ``precision`` fixed) through cffi: its entry points on NumPy arrays.

``build_fixed_c_model`` compiles NAME.c/NAME.h (with ``-DNAME_WITH_FLOAT_HELPERS``, so that
``quantize`` exists) and returns a ``FixedCModel``; tests compare it bit for bit with the integer
model's definition (quant/evaluate.py) and the NumPy target, scripts measure its decisions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .cffi_build import FLAGS_PARITY, build_cffi, cdef_of


@dataclass
class FixedCModel:
    name: str
    ffi: Any
    lib: Any
    n_in: int
    path: Path

    def _fn(self, suffix: str):
        return getattr(self.lib, f"{self.name}_{suffix}")

    def _codes(self, zq: np.ndarray) -> np.ndarray:
        zq = np.ascontiguousarray(zq, dtype=np.int16)
        if zq.ndim != 2 or zq.shape[1] != self.n_in:
            raise ValueError(f"{self.name}: zq must be [n, {self.n_in}], got {zq.shape}")
        return zq

    def q_batch(self, zq: np.ndarray) -> tuple[np.ndarray, int]:
        """``NAME_q_batch``: codes int16 [n, d] -> (margin_q int32 [n], flags OR-ed over the batch)."""
        zq = self._codes(zq)
        margin = np.empty(zq.shape[0], dtype=np.int32)
        flags = self._fn("q_batch")(self.ffi.from_buffer("int16_t[]", zq),
                                    self.ffi.from_buffer("int32_t[]", margin, require_writable=True), zq.shape[0])
        return margin, int(flags)

    def q_rows(self, zq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-cell flags: one single-cell ``NAME_q_batch`` call per row (test-sized inputs)."""
        zq = self._codes(zq)
        margin = np.empty(zq.shape[0], dtype=np.int32)
        flags = np.empty(zq.shape[0], dtype=np.int64)
        fn = self._fn("q_batch")
        for r in range(zq.shape[0]):
            flags[r] = fn(self.ffi.cast("int16_t *", self.ffi.from_buffer(zq[r])),
                          self.ffi.cast("int32_t *", self.ffi.from_buffer(margin[r:r + 1], require_writable=True)), 1)
        return margin, flags

    def classify(self, zq: np.ndarray) -> tuple[np.ndarray, int]:
        """``NAME_classify_q_batch``: codes -> (decisions uint8 [n], flags OR-ed)."""
        zq = self._codes(zq)
        out = np.full(zq.shape[0], 7, dtype=np.uint8)
        flags = self._fn("classify_q_batch")(self.ffi.from_buffer("int16_t[]", zq),
                                             self.ffi.from_buffer("unsigned char[]", out, require_writable=True),
                                             zq.shape[0])
        return out, int(flags)

    def quantize(self, X: np.ndarray) -> tuple[np.ndarray, int]:
        """``NAME_quantize_f32``: raw features float32 [n, d] -> (codes int16 [n, d], flags OR-ed)."""
        X = np.ascontiguousarray(X, dtype=np.float32)
        if X.ndim != 2 or X.shape[1] != self.n_in:
            raise ValueError(f"{self.name}: X must be [n, {self.n_in}], got {X.shape}")
        zq = np.empty(X.shape, dtype=np.int16)
        flags = self._fn("quantize_f32")(self.ffi.from_buffer("float[]", X),
                                         self.ffi.from_buffer("int16_t[]", zq, require_writable=True), X.shape[0])
        return zq, int(flags)

    def selftest(self) -> tuple[int, float]:
        err = self.ffi.new("double *")
        return int(self._fn("selftest")(err)), float(err[0])

    def info(self) -> str:
        return self.ffi.string(self._fn("info")()).decode()


def build_fixed_c_model(c_path: str | Path, h_path: str | Path, name: str, *, extra_flags: Sequence[str] = (),
                        selftest: bool = False) -> FixedCModel:
    """NAME.c/NAME.h of ``export`` with ``precision`` fixed through cffi API mode (float helpers compiled in)."""
    P = name.upper()
    flags = [*FLAGS_PARITY, f"-D{P}_WITH_FLOAT_HELPERS", *extra_flags, *([f"-D{P}_WITH_SELFTEST"] if selftest else [])]
    cdef = cdef_of(Path(h_path).read_text(), name, selftest=selftest, also=["quantize_f32"])
    ffi, lib, so = build_cffi([c_path], [h_path], cdef, flags=flags, tag=name)
    return FixedCModel(name, ffi, lib, int(getattr(lib, f"{P}_N_IN")), so)
