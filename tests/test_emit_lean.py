"""Emission without baggage: a Lite without spline edges carries no knots, span search, slabs or silu,
in C and NumPy, and its object imports exactly the libm functions its formula uses (nm)."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess

import numpy as np
import pytest
from irfixtures import random_ppoly, spline_ir

from travkan_codegen.emit import render
from travkan_codegen.ir import reference
from travkan_codegen.ir.manifest import IR, Layer, ModelInfo, PrunedEdge, SymbolicEdge
from travkan_codegen.verify import model_parity as parity
from travkan_codegen.verify.cffi_build import FLAGS_PARITY

SPLINE_MACHINERY = r"_knots_|_span0|_inv_dt_|_l\d+_sb_|_silu_|_ppoly_|_l\d+_coef_|_OUTSIDE|search"
FAMILIES = {"linear": ("p0*x", 1), "quadratic": ("x*(p0*x + p1)", 2), "tanh": ("p0*tanh(p1*x + p2)", 3),
            "exp": ("p0*exp(p1*x + p2)", 3), "sin": ("p0*sin(p1*x + p2)", 3)}


def formula_ir(families: tuple[str, ...], seed: int = 0, widths=(5, 4, 2)) -> IR:
    """A margin-form Lite whose symbolic edges use only ``families``, plus piecewise-cubic and pruned edges."""
    rng = np.random.default_rng(seed)
    base = spline_ir(widths[:-1] + (1,), seed=seed, mask_frac=0.0)
    layers = []
    for layer in base.layers:
        edges = []
        for n, e in enumerate(layer.edges):
            if n % 5 == 3:
                edges.append(PrunedEdge(e.i, e.j, "small", 0.0))
            elif n % 5 == 1:
                edges.append(random_ppoly(rng, e.i, e.j))
            else:
                fam = families[n % len(families)]
                expr, n_p = FAMILIES[fam]
                params = {f"p{q}": float(rng.uniform(-0.8, 0.8)) for q in range(n_p)}
                edges.append(SymbolicEdge(e.i, e.j, fam, expr, params, (-3.0, 3.0), {}))
        layers.append(Layer(layer.in_dim, layer.out_dim, (), tuple(rng.normal(0, 0.2, layer.out_dim)), tuple(edges)))
    info = ModelInfo(base.model.sha256, base.model.feature_names, widths, base.model.k)
    return IR("lite", base.generator, info, base.normalization, tuple(layers), {}, output="margin")


def undefined_symbols(tmp_path, name: str, ir: IR) -> set[str]:
    files = render(ir, "c", name)
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    obj = tmp_path / f"{name}.o"
    subprocess.run(["gcc", *FLAGS_PARITY, "-c", "-o", str(obj), str(tmp_path / f"{name}.c")], check=True,
                   cwd=tmp_path)
    nm = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout.splitlines()
    return {ln.split()[-1] for ln in nm if ln.strip().startswith("U ")}


def test_no_spline_edge_no_spline_machinery_in_c_or_numpy():
    ir = formula_ir(("linear", "quadratic", "tanh"))
    c = render(ir, "c", "tk_lean")["tk_lean.c"]
    found = re.findall(SPLINE_MACHINERY, c)
    assert found == [], found
    assert "_pp_brk_f32" in c and "_pp_coef_f64" in c  # the piecewise cubics are there, on their own tables
    py = render(ir, "numpy", "tk_lean")["tk_lean.py"]
    assert not re.search(r"_basis|_silu|_L\d+_(GRID|SB|W)\b", py)
    layers = py[:py.index("def predict_logits_and_flags")]  # predict_proba's softmax uses np.exp
    assert "np.exp" not in layers and "np.tanh" in layers


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("nm") is None, reason="gcc/nm not installed")
@pytest.mark.parametrize("families, libm", [
    (("linear", "quadratic"), set()),
    (("linear", "tanh"), {"exp"}),  # float32 calls the inline e^x of templates/runtime/exp.c, float64 libm's
    (("quadratic", "exp", "sin"), {"exp", "sin"}),  # the f32 sine's argument is bounded: templates/runtime/sin.c
])
def test_object_imports_only_the_libm_the_formula_uses(tmp_path, families, libm):
    assert undefined_symbols(tmp_path, "tk_libm", formula_ir(families)) == libm


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("nm") is None, reason="gcc/nm not installed")
def test_a_spline_edge_brings_silu_and_its_exp(tmp_path):
    """The contrast: the same formula with one exact spline edge links libm's exp for its float64 silu
    (float32 runs silu on the inline e^x of templates/runtime/exp.c, so it links no libm)."""
    ir = formula_ir(("linear",))
    spline = spline_ir((5, 4, 1), seed=0, mask_frac=0.0)
    l0 = ir.layers[0]
    kept = next(e for e in spline.layers[0].edges if (e.i, e.j) == (l0.edges[0].i, l0.edges[0].j))
    layer = Layer(l0.in_dim, l0.out_dim, spline.layers[0].grids, l0.bias, (kept,) + l0.edges[1:])
    ir = IR(ir.form, ir.generator, ir.model, ir.normalization, (layer,) + ir.layers[1:], {}, output="margin")
    c = render(ir, "c", "tk_one")["tk_one.c"]
    assert "_knots_f32[" in c and "_silu_f32" in c and "tk_one_exp_f32(-x)" in c
    assert undefined_symbols(tmp_path, "tk_one", ir) == {"exp"}


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_tanh_through_exp_keeps_f32_parity_at_saturation(tmp_path):
    """tanh is emitted as 1 - 2/(exp(2u) + 1): steep tanh edges driven far into saturation (where
    exp(2u) overflows to inf or underflows to 0) still match the float64 tanh within float32 rounding."""
    ir = formula_ir(("tanh",), seed=3)
    steep = tuple(dataclasses.replace(e, params={**e.params, "p1": 40.0 * e.params["p1"]})
                  if isinstance(e, SymbolicEdge) else e for e in ir.layers[0].edges)
    ir = dataclasses.replace(ir, layers=(dataclasses.replace(ir.layers[0], edges=steep), *ir.layers[1:]))
    files = render(ir, "c", "tk_sat")
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    cm = parity.build_c_model(tmp_path / "tk_sat.c", tmp_path / "tk_sat.h", "tk_sat")
    mean, std = np.asarray(ir.normalization.mean), np.asarray(ir.normalization.std)
    X = mean + std * np.random.default_rng(0).uniform(-5, 5, (4000, ir.n_in))
    ref, _ = reference.forward(ir, X)
    y32, _ = cm.f32_rows(X)
    y64, _ = cm.f64_rows(X)
    assert not re.search(r"\btanhf?\(", files["tk_sat.c"])
    assert np.abs(y64 - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())
    assert np.abs(y32 - ref).max() <= 1e-5 * max(1.0, np.abs(ref).max())
