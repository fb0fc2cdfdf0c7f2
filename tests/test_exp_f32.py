"""templates/runtime/exp.c, the float32 e^x of generated formulas, against float64 e^x: within 2 ulp
on [-86.6, 88.7], libm's behaviour at the ends (+Inf above, 0 below, NaN kept), and gcc vectorises
a loop around it at -O2 (the reason it exists)."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from cfragments import build, build_library, many, ulp_error

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")


@pytest.fixture(scope="module")
def exp32(tmp_path_factory):
    return many(tmp_path_factory.mktemp("exp"), "exp")


def test_within_two_ulp_of_float64_exp(exp32):
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(-86.6, 88.7, 2_000_000), rng.uniform(-1, 1, 500_000),
                        np.linspace(-86.6, 88.7, 400_001)]).astype(np.float32)
    err = ulp_error(exp32(x), np.exp(x.astype(np.float64)))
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
    res = build_library(tmp_path, "exp", "-fopt-info-vec-optimized")
    assert res.returncode == 0, res.stderr
    assert "loop vectorized" in res.stderr, res.stderr


@pytest.mark.slow
def test_every_float_in_range_within_two_ulp(tmp_path):
    """All 2.2e9 floats of [-86.6, 88.7] (about a minute): the sampled test's bound holds everywhere."""
    res = build(tmp_path, "exp", "exp_exhaustive.c", "exhaustive")
    assert res.returncode == 0, res.stderr
    out = subprocess.run([str(tmp_path / "exhaustive")], capture_output=True, text=True, timeout=600).stdout
    assert float(re.search(r"max_ulp (\S+)", out).group(1)) <= 2.0, out
