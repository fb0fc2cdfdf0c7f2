"""templates/runtime/exp.c, the float32 e^x of generated formulas, against float64 e^x: within 2 ulp
on [-86.6, 88.7], libm's behaviour at the ends (+Inf above, 0 below, NaN kept), and gcc vectorises
a loop around it at -O2 (the reason it exists)."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.emit.env import FLAGS_PARITY, fixed_c

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

C_DIR = Path(__file__).resolve().parent / "c"


def build(tmp: Path, source: str, out: str, *extra: str) -> subprocess.CompletedProcess:
    """tests/c/``source`` with the expanded fragment as exp_f32.inc beside it -> tmp/``out``."""
    (tmp / "exp_f32.inc").write_text(fixed_c("runtime/exp.c", "tk"))
    return subprocess.run(["gcc", *FLAGS_PARITY, *extra, "-I", str(tmp), "-o", str(tmp / out), str(C_DIR / source), "-lm"],
                          capture_output=True, text=True, timeout=60)


def build_library(tmp: Path, *extra: str) -> subprocess.CompletedProcess:
    return build(tmp, "exp_many.c", "libexp.so", "-fPIC", "-shared", *extra)


@pytest.fixture(scope="module")
def exp32(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("exp")
    res = build_library(tmp)
    assert res.returncode == 0, res.stderr
    lib = ctypes.CDLL(str(tmp / "libexp.so"))
    lib.tk_exp_many.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]

    def run(x: np.ndarray) -> np.ndarray:
        n = x.size
        x = np.ascontiguousarray(np.pad(np.asarray(x, dtype=np.float32), (0, -n % 4)))
        y = np.empty_like(x)
        lib.tk_exp_many(x.ctypes.data, y.ctypes.data, x.size)
        return y[:n]

    return run


def test_within_two_ulp_of_float64_exp(exp32):
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-86.6, 88.7, 2_000_000), rng.uniform(-1, 1, 500_000),
                        np.linspace(-86.6, 88.7, 400_001)]).astype(np.float32)
    exact = np.exp(x.astype(np.float64))
    ulp = np.spacing(exact.astype(np.float32)).astype(np.float64)
    err = np.abs(exp32(x) - exact) / ulp
    assert err.max() <= 2.0, (err.max(), x[np.argmax(err)])


def test_ends_as_libm(exp32):
    big = np.array([88.73, 89.0, 100.0, 1e30, np.inf], dtype=np.float32)
    assert np.all(np.isposinf(exp32(big)))
    top = np.float32(88.72)
    assert np.isfinite(exp32(np.array([top]))[0]) and exp32(np.array([top]))[0] > 3e38
    small = np.array([-87.0, -88.0, -100.0, -1e30, -np.inf], dtype=np.float32)
    assert np.all(exp32(small) == 0.0)
    assert np.isnan(exp32(np.array([np.nan], dtype=np.float32))[0])
    assert exp32(np.array([0.0], dtype=np.float32))[0] == 1.0


def test_gcc_vectorises_a_loop_around_it(tmp_path):
    res = build_library(tmp_path, "-fopt-info-vec-optimized")
    assert res.returncode == 0, res.stderr
    assert "loop vectorized" in res.stderr, res.stderr


@pytest.mark.slow
def test_every_float_in_range_within_two_ulp(tmp_path):
    """All 2.2e9 floats of [-86.6, 88.7] (about a minute): the sampled test's bound holds everywhere."""
    res = build(tmp_path, "exp_exhaustive.c", "exhaustive")
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(tmp_path / "exhaustive")], capture_output=True, text=True, timeout=600).stdout
    assert float(re.search(r"max_ulp (\S+)", out).group(1)) <= 2.0, out
