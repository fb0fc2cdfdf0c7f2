"""Where float32 C calls templates/runtime/sin.c: the plan bounds each sine's and cosine's argument over
its edge's fitted range by interval arithmetic (for an affine argument a x + b exactly
|a| max(|lo|, |hi|) + |b|), the printer calls the inline functions within SIN_F32_ARG_MAX and libm's
sinf/cosf beyond it or where no bound exists, float64 always libm; the inline form agrees with the
libm form, as near the reference, also on rows far outside every fitted range (the clamp is the proof)."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from irfixtures import spline_ir

from travkan_codegen.emit import printers, render
from travkan_codegen.emit.plan import BoundedCos, BoundedSin, bounded_calls
from travkan_codegen.ir import reference
from travkan_codegen.ir.manifest import IR, Layer, ModelInfo, SymbolicEdge
from travkan_codegen.ir.tree import text
from travkan_codegen.symbolic.families import Sine
from travkan_codegen.verify import model_parity as parity


def edge(expr: str, params: dict[str, float], domain=(-2.4, 1.9), i: int = 0, j: int = 0) -> SymbolicEdge:
    return SymbolicEdge(i, j, "custom", expr, params, domain, {})


@pytest.mark.parametrize("family", [Sine(), Sine(with_linear=True)])
def test_an_affine_arguments_bound_is_its_formula(family):
    expr = text(family.tree)
    params = {"p0": 0.7, "p1": -3.7, "p2": 0.4, "p3": -1.25}
    params = {k: v for k, v in params.items() if k in expr}
    a, b = (params["p1"], params["p2"]) if "p3" not in params else (params["p2"], params["p3"])
    (call, build), = bounded_calls(edge(expr, params)).items()
    exact = abs(a) * 2.4 + abs(b)
    bounded = build(0)
    assert call.fn == "sin" and isinstance(bounded, BoundedSin)
    assert exact <= float(bounded.args[1]) <= exact * (1 + 1e-15)


def test_each_call_gets_its_own_bound_and_unbounded_ones_none():
    calls = bounded_calls(edge("p0*cos(p1*x) + sin(exp(p2*x)) + p3*sin(p4/x) + exp(p1*x)",
                               {"p0": 1.0, "p1": 2.0, "p2": 1.5, "p3": 1.0, "p4": 0.5}))
    bounds = {(c.fn, type(f(0)).__name__): float(f(0).args[1]) for c, f in calls.items()}
    assert set(bounds) == {("cos", "BoundedCos"), ("sin", "BoundedSin")}  # not 1/x through 0, not exp
    assert 4.8 <= bounds["cos", "BoundedCos"] < 4.8 + 1e-12
    assert np.exp(1.5 * 1.9) <= bounds["sin", "BoundedSin"] < np.exp(1.5 * 1.9) * (1 + 1e-12)
    assert isinstance(next(iter(calls.values()))(0), (BoundedSin, BoundedCos))


EXPRS = [("p0*sin(p1*x + p2)", {"p0": 0.6, "p1": 2.5, "p2": 0.3}),
         ("p0*cos(p1*x + p2)", {"p0": -0.4, "p1": 1.7, "p2": -2.0}),
         ("p0*x + p1*sin(p2*x + p3)", {"p0": 0.3, "p1": 0.5, "p2": 150.0, "p3": 1.0}),  # |argument| <= 451
         ("p0*x**2", {"p0": 0.2})]


def trig_ir(exprs=EXPRS, domain=(-3.0, 3.0)) -> IR:
    """A [5, 3, 2] margin Lite whose edges cycle through ``exprs``, every edge on ``domain``."""
    base = spline_ir((5, 3, 1), seed=1, mask_frac=0.0)
    layers = []
    for layer in base.layers:
        edges = tuple(SymbolicEdge(e.i, e.j, "custom", *exprs[n % len(exprs)], domain, {})
                      for n, e in enumerate(layer.edges))
        layers.append(Layer(layer.in_dim, layer.out_dim, (), tuple(0.1 * np.arange(layer.out_dim)), edges))
    info = ModelInfo(base.model.sha256, base.model.feature_names, (5, 3, 2), base.model.k)
    return IR("lite", base.generator, info, base.normalization, tuple(layers), {}, output="margin")


def f32_and_f64(c: str) -> tuple[str, str]:
    """The float32 and the float64 layer functions of a generated file."""
    f32 = "\n".join(re.findall(r"static void \w+_l\d+_f32\(.*?\n}\n", c, re.S))
    f64 = "\n".join(re.findall(r"static void \w+_l\d+_f64\(.*?\n}\n", c, re.S))
    assert f32 and f64
    return f32, f64


def test_float32_calls_the_inline_functions_within_range_and_libm_beyond():
    c = render(trig_ir(), "c", "tk_trig")["tk_trig.c"]
    f32, f64 = f32_and_f64(c)
    calls = re.findall(r"tk_trig_sin_f32\((?:[^()]|\([^()]*\))*, ([01])u\)", f32)
    assert set(calls) == {"0", "1"} and not re.search(r"\b(sin|cos)f\(", f32)  # sin and cos, no libm
    assert re.search(r"\bsin\(", f64) and re.search(r"\bcos\(", f64) and "_f32(" not in f64  # the reference path: libm
    far = [("p0*sin(p1*x)", {"p0": 0.5, "p1": 400.0}), ("p0*sin(p1/(x - p2))", {"p0": 0.5, "p1": 1.0, "p2": 0.1})]  # 1200; none
    c = render(trig_ir(far), "c", "tk_far")["tk_far.c"]
    f32, _ = f32_and_f64(c)
    assert re.search(r"\bsinf\(", f32) and "_sin_f32" not in c


def build(tmp_path, ir: IR, name: str):
    folder = tmp_path / name
    folder.mkdir()
    files = render(ir, "c", name)
    for fname, text_ in files.items():
        (folder / fname).write_text(text_)
    return files[f"{name}.c"], parity.build_c_model(folder / f"{name}.c", folder / f"{name}.h", name)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_inline_form_matches_libm_form_and_reference_far_outside_too(tmp_path, monkeypatch):
    ir = trig_ir()
    mean, std = np.asarray(ir.normalization.mean), np.asarray(ir.normalization.std)
    rng = np.random.default_rng(0)
    X = mean + std * rng.uniform(-4, 4, (3000, ir.n_in))
    X[::5] = mean + std * rng.choice([-1e3, 1e3, -1e30, 1e30], (600, ir.n_in))  # clamped into every range
    c_inline, inline = build(tmp_path, ir, "tk_inl")
    monkeypatch.setattr(printers, "SIN_F32_ARG_MAX", 0.0)  # the same IR, every call on libm
    c_libm, libm = build(tmp_path, ir, "tk_libm")
    assert "tk_inl_sin_f32(" in c_inline and "tk_libm_sin_f32(" not in c_libm and "sinf(" in c_libm
    ref, _ = reference.forward(ir, X)
    y_inline, y_libm = inline.f32_rows(X)[0], libm.f32_rows(X)[0]
    assert np.all(np.isfinite(y_inline))
    scale = 1.0 + np.abs(ref)
    assert np.max(np.abs(y_inline - y_libm) / scale) <= 2e-5  # two float32 sines of 451-radian arguments
    # float32 rounding of a 150-per-unit frequency's input dominates either form's distance to the reference
    assert np.max(np.abs(y_inline - ref) / scale) <= np.max(np.abs(y_libm - ref) / scale) + 2e-5
    assert np.max(np.abs(inline.f64_rows(X)[0] - ref) / scale) <= 1e-12
