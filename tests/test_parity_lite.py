"""Lite form: generated C f64 vs generated NumPy vs the IR's sympy expressions (<= 1e-10), flags, NaN;
also in margin form and with piecewise-cubic edges."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from irfixtures import lite_ir

from travkan_codegen.emit import render
from travkan_codegen.ir import reference
from travkan_codegen.verify import model_parity as parity

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

CASES = {
    "tk_lite_a": dict(seed=1),
    "tk_lite_b": dict(seed=5, widths=(7, 5, 3, 2), k=2),
    "tk_lite_c": dict(seed=9, widths=(4, 6, 2), n_spline=0),
    "tk_lite_d": dict(seed=4, margin=True, ppoly=0.4, n_spline=0),
    "tk_lite_e": dict(seed=6, widths=(6, 5, 2), margin=True, ppoly=0.3),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def lite_case(request, tmp_path_factory):
    name = request.param
    ir = lite_ir(**CASES[name])
    tmp = tmp_path_factory.mktemp(name)
    for fname, text in {**render(ir, "c", name), **render(ir, "numpy", name)}.items():
        (tmp / fname).write_text(text)
    cm = parity.build_c_model(tmp / f"{name}.c", tmp / f"{name}.h", name, selftest=True)
    return ir, cm, parity.load_numpy_source(render(ir, "numpy", name)[f"{name}.py"], name)


def cells(ir, n=1200, seed=0, spread=1.5):
    mean, std = np.asarray(ir.normalization.mean), np.asarray(ir.normalization.std)
    return mean + std * np.random.default_rng(seed).normal(0, spread, (n, ir.n_in))


def test_lite_three_way_parity(lite_case):
    ir, cm, mod = lite_case
    rows = parity.lite_parity(cm, ir, mod, cells(ir))
    assert all(r.ok for r in rows), parity.format_table(rows)
    assert cm.selftest()[0] == 0


def test_lite_uses_every_edge_kind(lite_case):
    ir, _, _ = lite_case
    kinds = {e.kind for layer in ir.layers for e in layer.edges}
    assert {"symbolic", "pruned"} <= kinds


def test_lite_flags_match_reference_and_numpy(lite_case):
    ir, cm, mod = lite_case
    X = cells(ir, 200, seed=3, spread=4.0)  # many inputs outside the fit domains / clipped
    X[5, 0], X[6, -1], X[7, 1] = np.nan, np.inf, -np.inf
    y, flags = cm.f64_rows(X)
    ref_y, ref_flags = reference.forward(ir, X)
    np_y, np_flags = mod.predict_logits_and_flags(X)
    assert np.array_equal(flags, ref_flags) and np.array_equal(np_flags, ref_flags)
    assert (ref_flags & parity.FLAG_OUT_OF_GRID).any() and (ref_flags & parity.FLAG_CLIPPED).any()
    assert np.all(y[5] == 0.0) and flags[5] == parity.FLAG_NONFINITE
    assert parity.rel_err(y, ref_y) <= 1e-10 and parity.rel_err(np_y, ref_y) <= 1e-10


def test_lite_c_expands_powers_and_uses_precision_libm(lite_case):
    ir, _, _ = lite_case
    text = render(ir, "c", "tk_txt")["tk_txt.c"]
    f32 = text[:text.index("tk_txt_forward_f32")]
    assert "pow(" not in text and "powf(" not in text
    # float32 calls no double libm function: exp and the (bounded) sines are the inline fragments'
    assert "tk_txt_exp_f32(" in f32 and "tk_txt_sin_f32(" in f32
    assert not re.search(r"\b(exp|tanh|sin|cos)\(", re.sub(r"/\*.*?\*/", "", f32, flags=re.S))
    assert re.search(r"\bsin\(", text[text.index("tk_txt_forward_f32"):])  # float64 keeps libm's


@pytest.mark.parametrize("far", [1e3, 1e30])
def test_far_outside_the_fitted_ranges_every_path_follows_the_parent_asymptote(lite_case, far):
    """Inputs far outside every edge's range: raw features at mean +- far * std (clipped to +-clip, so
    the first layer's inputs leave its fitted ranges) and normalised inputs of +-far handed to the
    prenormalised entry (both layers then extrapolate, along their tails). C f64 and NumPy equal
    the reference to 1e-10, C f32 to float32 rounding, and the values grow like the tails, not like
    the formulas (a cubic at 1e30 would overflow)."""
    ir, cm, mod = lite_case
    rng = np.random.default_rng(11)
    mean, std = np.asarray(ir.normalization.mean), np.asarray(ir.normalization.std)
    X = mean + std * far * rng.choice([-1.0, 1.0], (64, ir.n_in))
    ref_y, ref_flags = reference.forward(ir, X)
    y64, flags = cm.f64_rows(X)
    np_y, np_flags = mod.predict_logits_and_flags(X)
    assert np.isfinite(ref_y).all() and (ref_flags & parity.FLAG_OUT_OF_GRID).all()
    assert parity.rel_err(y64, ref_y) <= 1e-10 and parity.rel_err(np_y, ref_y) <= 1e-10
    assert np.array_equal(flags, ref_flags) and np.array_equal(np_flags, ref_flags)
    assert parity.rel_err(cm.f32_rows(X.astype(np.float32))[0], ref_y) <= 1e-3
    Z = far * rng.choice([-1.0, 1.0], (64, ir.n_in))
    ref_z, _ = reference.forward_normalized(ir, Z)
    y64, _ = cm.f64_prenormalized(Z)
    y32, _ = cm.f32_prenormalized(Z.astype(np.float32))
    assert np.isfinite(ref_z).all() and np.isfinite(y32).all()
    assert parity.rel_err(y64, ref_z) <= 1e-10 and np.max(np.abs(y32 - ref_z) / np.maximum(1.0, np.abs(ref_z))) <= 1e-3
    tails = sum(abs(e.tail) for layer in ir.layers for e in layer.edges if hasattr(e, "tail"))
    assert np.abs(ref_z).max() <= 10 * far * (1.0 + tails) ** 2  # linear in far: the SiLU asymptotes
