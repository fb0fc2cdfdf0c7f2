"""templates/runtime/sin.c, the float32 sin and cos of generated formulas whose argument is proven to
lie in [-1024, 1024], against float64 sin and cos: within 1 ulp there (sampled here, on every float
behind ``-m slow``: 0.97 ulp measured), its ends (NaN for NaN, +-Inf and beyond 1024; sin keeps the
sign of zero) and gcc vectorises a loop around it at -O2 (the reason it exists)."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from cfragments import build, build_library, many, ulp_error

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

R = 1024.0


@pytest.fixture(scope="module")
def trig32(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sin")
    return {"sin": many(tmp, "sin", 0), "cos": many(tmp, "sin", 1)}


def near_quarter_turns() -> np.ndarray:
    """The floats within 64 ulp of every multiple of pi/2 in [-1024, 1024]: where the reduced argument
    is smallest, so the split of pi/2 and the reduction's rounding show there first."""
    k = np.arange(1, int(R * 2 / np.pi) + 1)
    centre = (k * (np.pi / 2)).astype(np.float32).view(np.uint32).astype(np.int64)
    bits = (centre[:, None] + np.arange(-64, 65)[None, :]).ravel().astype(np.uint32)
    x = bits.view(np.float32)
    x = x[x <= R]
    return np.concatenate([x, -x])


@pytest.mark.parametrize("fn", ["sin", "cos"])
def test_within_one_ulp_of_float64(trig32, fn):
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-R, R, 2_000_000), rng.uniform(-4, 4, 1_000_000),
                        np.linspace(-R, R, 400_001)]).astype(np.float32)
    x = np.concatenate([x, near_quarter_turns(), np.float32(2.0) ** -np.arange(1, 150, dtype=np.float32)])
    err = ulp_error(trig32[fn](x), getattr(np, fn)(x.astype(np.float64)))
    assert err.max() <= 1.0, (err.max(), x[np.argmax(err)])


def test_ends(trig32):
    sin, cos = trig32["sin"], trig32["cos"]
    beyond = np.array([np.nextafter(np.float32(R), np.float32(np.inf)), 1100.0, 1e30, np.inf, np.nan], dtype=np.float32)
    for fn in (sin, cos):
        assert np.all(np.isnan(fn(beyond))) and np.all(np.isnan(fn(-beyond)))
        ends = fn(np.array([-R, R], dtype=np.float32))
        assert np.all(np.isfinite(ends)) and np.all(np.abs(ends) <= 1.0)
    zeros = sin(np.array([0.0, -0.0], dtype=np.float32))
    assert list(np.signbit(zeros)) == [False, True] and np.all(zeros == 0.0)
    tiny = np.array([1e-30, -3e-5, 1e-40, np.float32(2.0) ** -13], dtype=np.float32)  # 1e-40: subnormal
    np.testing.assert_array_equal(sin(tiny), tiny)
    assert np.all(cos(np.concatenate([tiny, zeros])) == 1.0)
    exact = np.array([np.pi / 2, np.pi, -np.pi / 2], dtype=np.float32)  # the float nearest each
    np.testing.assert_allclose(sin(exact), [1.0, -8.742278e-08, -1.0], rtol=1e-6)  # sin(float(pi)) = pi - float(pi)


def test_gcc_vectorises_a_loop_around_it(tmp_path):
    res = build_library(tmp_path, "sin", "-fopt-info-vec-optimized")
    assert res.returncode == 0, res.stderr
    assert "loop vectorized" in res.stderr, res.stderr


@pytest.mark.slow
def test_every_float_in_range_within_one_ulp(tmp_path):
    """All 2.3e9 floats of [-1024, 1024], sin and cos (about three minutes): the sampled bound holds everywhere."""
    res = build(tmp_path, "sin", "sin_exhaustive.c", "exhaustive")
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(tmp_path / "exhaustive")], capture_output=True, text=True, timeout=900).stdout
    for fn in ("sin", "cos"):
        assert float(re.search(fn + r" max_ulp (\S+)", out).group(1)) <= 1.0, out
