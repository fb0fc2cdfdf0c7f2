"""Spline form: generated C (cffi API and ABI) and NumPy vs the torch model, pykan semantics."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from travkan_codegen.emit import render
from travkan_codegen.ir import reference
from travkan_codegen.ir.lowering import ir_from_model
from travkan_codegen.model.kan import TravKAN
from travkan_codegen.verify import cffi_build
from travkan_codegen.verify import model_parity as parity

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")


def make_kan(d=6, hidden=5, G=8, k=3, seed=0, adaptive=True, binary=False) -> TravKAN:
    torch.manual_seed(seed)
    m = TravKAN([f"f{i}" for i in range(d)], hidden=hidden, grid_size=G, k=k, seed=seed,
                grid_eps=0.0 if binary else 0.02)  # grid_eps 0: the repeats are exact
    X = torch.randn(600, d) * 2 + 1
    if binary:  # a 0/1 feature: adaptive grids get long runs of repeated quantile knots
        X[:, 0] = torch.randint(0, 2, (600,)).float()
    m.set_normalization(X)
    if adaptive:
        m.update_grids(X)
    with torch.no_grad():
        for layer in m.layers:
            layer.coef.normal_(0, 0.4)
            layer.scale_base.uniform_(-1, 1)
        m.layers[0].mask[0, 0] = 0.0
    return m.eval()


def build(tmp_path, ir, name, spline_eval="auto"):
    for fname, text in render(ir, "c", name, spline_eval=spline_eval).items():
        (tmp_path / fname).write_text(text)
    return tmp_path / f"{name}.c", tmp_path / f"{name}.h"


@pytest.fixture(scope="module")
def spline_case(tmp_path_factory):
    m = make_kan()
    ir = ir_from_model(m)
    tmp = tmp_path_factory.mktemp("spline")
    c, h = build(tmp, ir, "tk_par")
    return m, ir, parity.build_c_model(c, h, "tk_par", selftest=True), (c, h)


def cells(m, n=1500, seed=1):
    mean, std = m.norm_mean.double().numpy(), m.norm_std.double().numpy()
    return mean + std * np.random.default_rng(seed).normal(0, 2.0, (n, mean.size))


def test_spline_parity_matrix(spline_case):
    m, ir, cm, _ = spline_case
    rows = parity.spline_parity(m, cm, ir, cells(m))
    assert all(r.ok for r in rows), parity.format_table(rows)
    assert cm.selftest()[0] == 0


def test_f64_is_bit_faithful_to_torch_at_knots(spline_case):
    m, ir, cm, _ = spline_case
    z0, _ = reference.normalize(ir.normalization, cells(m, 1))
    Z = parity.knot_probe_rows(ir, z0[0])
    got, flags = cm.f64_prenormalized(Z)
    want = parity.torch_logits(m, Z, "f64", normalized=True)
    assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, np.abs(want).max())
    outside = (Z < np.asarray(ir.layers[0].grids)[:, 0]) | (Z >= np.asarray(ir.layers[0].grids)[:, -1])
    assert np.all((flags[outside.any(axis=1)] & parity.FLAG_OUT_OF_GRID) != 0)


def test_flags_and_nonfinite_policy(spline_case):
    m, ir, cm, _ = spline_case
    X = cells(m, 4)
    X[1, 2] = np.nan
    X[2, 3] = np.inf
    X[3, 0] = 1e30
    y, flags = cm.f64_rows(X)
    assert flags[0] & parity.FLAG_NONFINITE == 0
    assert flags[1] == parity.FLAG_NONFINITE and np.all(y[1] == 0.0)
    assert flags[2] & parity.FLAG_NONFINITE and flags[2] & parity.FLAG_CLIPPED
    assert flags[3] & parity.FLAG_CLIPPED and not flags[3] & parity.FLAG_NONFINITE
    want = parity.torch_logits(m, X[[0, 2, 3]], "f64")
    assert np.max(np.abs(y[[0, 2, 3]] - want)) <= 1e-12 * max(1.0, np.abs(want).max())
    _, batch_flags = cm.f64(X)
    assert batch_flags == int(np.bitwise_or.reduce(flags))
    y32, f32 = cm.f32_rows(X.astype(np.float32))
    assert f32[1] == parity.FLAG_NONFINITE and np.all(y32[1] == 0.0)


def test_abi_build_of_shipped_file_matches_api_build(spline_case):
    m, ir, cm, (c, h) = spline_case
    abi = parity.load_c_abi(c, h, "tk_par")
    X = cells(m, 300).astype(np.float32)
    assert np.array_equal(abi(X), cm(X))
    assert np.array_equal(abi.f64(X)[0], cm.f64(X)[0])
    syms = cffi_build.exported_symbols(abi.path)
    assert syms and all(s.startswith("tk_par_") for s in syms), syms
    assert "tk_par" in abi.info() and ir.sha256() in abi.info()


def test_repeated_knots_binary_feature(tmp_path):
    """Binary features put many knots on the same value; C, NumPy and the reference agree with torch
    there (textbook Cox-de Boor values), also exactly on the repeated knots."""
    m = make_kan(d=4, hidden=3, G=8, seed=2, binary=True)
    ir = ir_from_model(m)
    g = np.asarray(ir.layers[0].grids[0])
    assert len(np.unique(g)) < len(g) - 2, "fixture should have repeated knots"
    X = cells(m, 400, seed=3)
    X[:, 0] = np.random.default_rng(0).integers(0, 2, 400)
    c, h = build(tmp_path, ir, "tk_rep")
    cm = parity.load_c_abi(c, h, "tk_rep")
    want = parity.torch_logits(m, X, "f64")
    assert parity.rel_err(cm.f64(X)[0], want) <= 1e-12
    assert parity.rel_err(reference.forward(ir, X)[0], want) <= 1e-12
    assert parity.rel_err(parity.load_numpy_source(render(ir, "numpy", "tk_rep")["tk_rep.py"], "tk_rep").predict_logits(X), want) <= 1e-12
    z0, _ = reference.normalize(ir.normalization, X[:1])
    Z = parity.knot_probe_rows(ir, z0[0])
    assert parity.rel_err(cm.f64_prenormalized(Z)[0], parity.torch_logits(m, Z, "f64", normalized=True)) <= 1e-12


def test_numpy_target_matches_torch(tmp_path, spline_case):
    m, ir, _, _ = spline_case
    mod = parity.load_numpy_source(render(ir, "numpy", "tk_np")["tk_np.py"], "tk_np")
    X = cells(m, 800)
    want = parity.torch_logits(m, X, "f64")
    assert parity.rel_err(mod.predict_logits(X), want) <= 1e-12
    p = mod.predict_proba(X)
    assert np.allclose(p.sum(axis=1), 1.0) and np.array_equal(p.argmax(1), want.argmax(1))


@pytest.mark.parametrize("spline_eval", ["basis", "ppoly"])
def test_both_spline_evaluations_match_torch(tmp_path, spline_case, spline_eval):
    """De Boor bases and per-span polynomials, forced for every layer, agree with torch alike."""
    m, ir, _, _ = spline_case
    c, h = build(tmp_path, ir, f"tk_ev_{spline_eval}", spline_eval)
    assert ("_ppoly_f32" in c.read_text()) == (spline_eval == "ppoly")
    cm = parity.load_c_abi(c, h, f"tk_ev_{spline_eval}")
    rows = parity.spline_parity(m, cm, ir, cells(m, 800))
    assert all(r.ok for r in rows), parity.format_table(rows)


@settings(max_examples=12, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(d=st.integers(1, 5), hidden=st.integers(1, 4), G=st.integers(1, 10), k=st.sampled_from([1, 2, 3]),
       adaptive=st.booleans(), binary=st.booleans(), spline_eval=st.sampled_from(["auto", "basis", "ppoly"]),
       seed=st.integers(0, 10_000))
def test_hypothesis_random_kans(tmp_path, d, hidden, G, k, adaptive, binary, spline_eval, seed):
    """Random widths, grid sizes, orders, (non-)uniform grids, repeated knots: C f64 == torch f64 to 1e-12;
    f32 argmax agrees."""
    m = make_kan(d, hidden, G, k, seed, adaptive, binary)
    ir = ir_from_model(m)
    name = f"tk_h{seed}_{d}{hidden}{G}{k}{int(adaptive)}{int(binary)}{spline_eval}"
    out = tmp_path / name
    out.mkdir()
    c, h = build(out, ir, name, spline_eval)
    cm = parity.load_c_abi(c, h, name)
    X = cells(m, 300, seed)
    z0, _ = reference.normalize(ir.normalization, X[:1])
    Z = parity.knot_probe_rows(ir, z0[0])
    assert parity.rel_err(cm.f64(X)[0], parity.torch_logits(m, X, "f64")) <= 1e-12
    assert parity.rel_err(cm.f64_prenormalized(Z)[0], parity.torch_logits(m, Z, "f64", normalized=True)) <= 1e-12
    y32 = cm(X.astype(np.float32))
    t32 = parity.torch_logits(m, X.astype(np.float32), "f32")
    assert parity.argmax_mismatches(y32, t32) == 0
    assert parity.ulp_err(y32, t32) <= parity.F32_ULP_BOUND
