"""Per-frame cost of the generated C (one NAME_f32_batch call on 1,100 cells) vs the torch forward.

Model: a [29, 24, 2] TravKAN, G=48, k=3 with adaptive (non-uniform) grids; the lite model is an IR
fixture of the same widths whose every edge is a random symbolic family (exp/sin/tanh/rational/
polynomial), i.e. a pessimistic lite. Run: taskset -c 0 pytest tests/bench/test_bench_codegen.py --benchmark-only
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from irfixtures import lite_ir  # noqa: E402

from travkan_codegen.emit import render  # noqa: E402
from travkan_codegen.ir.lowering import ir_from_model  # noqa: E402
from travkan_codegen.model.kan import TravKAN  # noqa: E402
from travkan_codegen.verify import cffi_build  # noqa: E402
from travkan_codegen.verify import model_parity as parity  # noqa: E402

pytestmark = [pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed"),
              pytest.mark.benchmark(group="codegen", warmup=True, disable_gc=True)]
N_CELLS = 1100


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    torch.manual_seed(0)
    d = 29
    m = TravKAN([f"f{i}" for i in range(d)], hidden=24, grid_size=48, k=3)
    X = torch.randn(4000, d) * 2 + 1
    m.set_normalization(X)
    m.update_grids(X)
    with torch.no_grad():
        for layer in m.layers:
            layer.coef.normal_(0, 0.3)
    m.eval()
    tmp = tmp_path_factory.mktemp("bench")
    built = {}
    spline = ir_from_model(m)
    lite = lite_ir((d, 24, 2), G=48, n_spline=0, seed=3)
    for name, ir, how in (("bench_spline", spline, "auto"), ("bench_spline_pp", spline, "ppoly"), ("bench_lite", lite, "auto")):
        for fname, text in render(ir, "c", name, spline_eval=how).items():
            (tmp / fname).write_text(text)
        built[name] = parity.build_c_model(tmp / f"{name}.c", tmp / f"{name}.h", name)
    frame = np.ascontiguousarray(X[:N_CELLS].numpy(), dtype=np.float32)
    return m, built, frame


def _info(benchmark, what: str) -> None:
    benchmark.extra_info.update({"what": what, "cells": N_CELLS, "flags": " ".join(cffi_build.FLAGS_PARITY),
                                 "cc": cffi_build.compiler_version("gcc"),
                                 "torch_threads": torch.get_num_threads()})


def test_bench_spline_c_f32(benchmark, setup):
    _, built, frame = setup
    _info(benchmark, "spline C f32, one batch call per frame")
    y = benchmark(built["bench_spline"], frame)
    assert y.shape == (N_CELLS, 2) and np.isfinite(y).all()


def test_bench_spline_c_f32_ppoly(benchmark, setup):
    _, built, frame = setup
    _info(benchmark, "spline C f32, --spline-eval ppoly (every layer), one batch call per frame")
    y = benchmark(built["bench_spline_pp"], frame)
    assert np.allclose(y, built["bench_spline"](frame), rtol=1e-4, atol=1e-4)


def test_bench_spline_c_f64(benchmark, setup):
    _, built, frame = setup
    _info(benchmark, "spline C f64, one batch call per frame")
    y, _ = benchmark(built["bench_spline"].f64, frame)
    assert y.shape == (N_CELLS, 2)


def test_bench_lite_c_f32(benchmark, setup):
    _, built, frame = setup
    _info(benchmark, "lite C f32 (all-symbolic fixture), one batch call per frame")
    y = benchmark(built["bench_lite"], frame)
    assert y.shape == (N_CELLS, 2) and np.isfinite(y).all()


def test_bench_torch_forward(benchmark, setup):
    m, _, frame = setup
    _info(benchmark, "torch TravKAN forward, float32, batch = one frame")
    x = torch.from_numpy(frame)

    def fwd():
        with torch.inference_mode():
            return m(x)

    y = benchmark(fwd)
    assert y.shape == (N_CELLS, 2)
