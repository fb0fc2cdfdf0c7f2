"""Helpers of the fixed-C fragment tests (tests/test_exp_f32.py, tests/test_sin_f32.py): a driver of
tests/c built against one expanded fragment, and its ``tk_<fn>_many`` loops as NumPy functions."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path
from typing import Callable

import numpy as np

from travkan_codegen.emit.env import FLAGS_PARITY, fixed_c

C_DIR = Path(__file__).resolve().parent / "c"


def build(tmp: Path, fragment: str, source: str, out: str, *extra: str) -> subprocess.CompletedProcess:
    """tests/c/``source`` with templates/runtime/``fragment``.c expanded as ``fragment``_f32.inc beside it -> tmp/``out``."""
    (tmp / f"{fragment}_f32.inc").write_text(fixed_c(f"runtime/{fragment}.c", "tk"))
    return subprocess.run(["gcc", *FLAGS_PARITY, *extra, "-I", str(tmp), "-o", str(tmp / out), str(C_DIR / source), "-lm"],
                          capture_output=True, text=True, timeout=60)


def build_library(tmp: Path, fragment: str, *extra: str) -> subprocess.CompletedProcess:
    """tests/c/``fragment``_many.c -> tmp/lib``fragment``.so."""
    return build(tmp, fragment, f"{fragment}_many.c", f"lib{fragment}.so", "-fPIC", "-shared", *extra)


def many(tmp: Path, fragment: str, *args: int) -> Callable[[np.ndarray], np.ndarray]:
    """``tk_<fragment>_many`` of tests/c/``fragment``_many.c, built in ``tmp``, over any float32 array
    (``args``: the driver's integer arguments after the length)."""
    res = build_library(tmp, fragment)
    assert res.returncode == 0, res.stderr
    f = getattr(ctypes.CDLL(str(tmp / f"lib{fragment}.so")), f"tk_{fragment}_many")
    f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t] + [ctypes.c_uint32] * len(args)

    def run(x: np.ndarray) -> np.ndarray:
        n = x.size
        x = np.ascontiguousarray(np.pad(np.asarray(x, dtype=np.float32), (0, -n % 4)))
        y = np.empty_like(x)
        f(x.ctypes.data, y.ctypes.data, x.size, *args)
        return y[:n]

    return run


def ulp_error(got: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """|got - exact| in ulp of the float32 nearest ``exact`` (its spacing away from zero)."""
    ulp = np.spacing(np.abs(exact).astype(np.float32)).astype(np.float64)
    return np.abs(got - exact) / ulp
