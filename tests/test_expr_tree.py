"""One expression tree per symbolic edge: every family (and a manifest's ``custom`` formula) has the
same values in the tree's NumPy and torch interpreter, sympy's lambdify of its sympy form, the
generated C and NumPy and ``explain``; the fitter's forms are the emitted function; the text
parses back to the tree; the op count prices the tree; and ``explain`` evaluates what the manifest
holds, whatever its family label says (the fixture's exp, tanh, cubic and rational edges)."""

from __future__ import annotations

from dataclasses import replace

import shutil

import numpy as np
import pytest
import torch
from irfixtures import lite_ir

from travkan_codegen import __version__
from travkan_codegen.emit import render
from travkan_codegen.ir import expr as grammar
from travkan_codegen.ir import reference
from travkan_codegen.ir.manifest import IR, Layer, ModelInfo, Normalization, SymbolicEdge
from travkan_codegen.ir.tree import (FUNCTIONS, X, Binary, Call, Const, Neg, Param, Pow, evaluate, param_names,
                                     text, walk)
from travkan_codegen.symbolic.explain import edge_values, feature_ranking
from travkan_codegen.symbolic.families import Context, library, price
from travkan_codegen.verify import model_parity as parity

DOMAIN = (-2.0, 2.0)
CTX = Context(0.0, 2.0, -1.1, 1.1)  # the edge's centre and half-width, guard interval in u: x in [-2.2, 2.2]
GUARD = (CTX.m + CTX.s * CTX.gl, CTX.m + CTX.s * CTX.gh)
# every node kind and function of the grammar, as a manifest may write it
CUSTOM = "p0*sqrt(Abs(x) + 1) - log(p1 + x**2)/cos(0.25*x) + tanh(-x)**3 - 2*sin(p2*x)*exp(-x/3) + 0.5*(x + 3)**-2"
CUSTOM_PARAMS = {"p0": 0.75, "p1": 1.5, "p2": -1.25}
FAMILIES = library()


def close(a, b, tol: float = 1e-12) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol * (1.0 + np.abs(b))))


def family_numbers(fam, rng):
    """theta in its bounds and random linear coefficients -> (theta, c, emitted parameters)."""
    lo, hi = fam.theta_bounds(CTX)
    theta = rng.uniform(lo, hi)
    c = rng.normal(0.0, 1.0, fam.n_linear)
    params = fam.params(fam.theta_to_x(theta, CTX), c)
    assert fam.guard(params, *GUARD) is None
    return theta, c, params


def edges() -> list[SymbolicEdge]:
    """Edge i -> logit i: one per family of the library, then the custom formula."""
    rng = np.random.default_rng(0)
    out = []
    for i, fam in enumerate(FAMILIES):
        p = family_numbers(fam, rng)[2]
        out.append(SymbolicEdge(i, i, fam.name, fam.expr, dict(zip(fam.param_names, p)), DOMAIN, {}))
    out.append(SymbolicEdge(len(out), len(out), "custom", CUSTOM, dict(CUSTOM_PARAMS), DOMAIN, {}))
    return out


def one_layer_ir() -> IR:
    """[n, n] logits, normalisation the identity: logit i is edge i's value at input i."""
    es = edges()
    n = len(es)
    info = ModelInfo("0" * 64, tuple(f"f{i}" for i in range(n)), (n, n), 3)
    ir = IR("lite", {"name": "travkan-codegen", "version": __version__}, info,
            Normalization((0.0,) * n, (1.0,) * n, 5.0), (Layer(n, n, (), (0.0,) * n, tuple(es)),), {})
    return IR.from_dict(ir.to_dict())  # through the manifest's checks: every tree below is the parser's


@pytest.fixture(scope="module")
def agreement(tmp_path_factory):
    """Each edge at 400 random in-domain inputs by every path that computes it."""
    ir = one_layer_ir()
    n = ir.n_in
    x = np.random.default_rng(1).uniform(*DOMAIN, (400, n))
    paths: dict[str, np.ndarray] = {}
    es = ir.layers[0].edges
    paths["numpy"] = np.stack([evaluate(e.tree, x[:, e.i], e.params) for e in es], axis=1)
    paths["torch"] = np.stack([evaluate(e.tree, torch.as_tensor(x[:, e.i]), {k: torch.tensor(v, dtype=torch.float64) for k, v in e.params.items()},
                                        xp=torch).numpy() for e in es], axis=1)
    paths["sympy lambdify"] = np.stack([reference.symbolic_edge(e, x[:, e.i]) for e in es], axis=1)
    paths["explain"] = np.stack([edge_values(ir, 0, e, x[:, e.i]) for e in es], axis=1)
    paths["generated numpy"] = parity.load_numpy_source(render(ir, "numpy", "tk_tree")["tk_tree.py"],
                                                        "tk_tree").predict_logits(x)
    if shutil.which("gcc"):
        tmp = tmp_path_factory.mktemp("tree")
        for fname, body in render(ir, "c", "tk_tree").items():
            (tmp / fname).write_text(body)
        paths["generated C f64"] = parity.build_c_model(tmp / "tk_tree.c", tmp / "tk_tree.h", "tk_tree").f64(x)[0]
    return ir, x, paths


CASES = [f.key for f in FAMILIES] + ["custom"]


@pytest.mark.parametrize("case", CASES)
def test_every_path_computes_the_same_edge(agreement, case):
    ir, x, paths = agreement
    e = ir.layers[0].edges[CASES.index(case)]
    want = paths["numpy"][:, e.i]
    assert np.all(np.isfinite(want)) and np.ptp(want) > 0 or case == "constant"
    assert "generated C f64" in paths or shutil.which("gcc") is None
    for name, got in paths.items():
        assert close(got[:, e.i], want), (case, name, np.abs(got[:, e.i] - want).max())


@pytest.mark.parametrize("fam", FAMILIES, ids=lambda f: f.key)
def test_the_family_builds_the_tree_the_manifest_parses(fam):
    tree = grammar.parse(fam.expr, fam.param_names)
    assert tree == fam.tree and text(tree) == fam.expr
    e = next(e for e in one_layer_ir().layers[0].edges if e.expr == fam.expr)
    assert e.tree == fam.tree


@pytest.mark.parametrize("fam", [f for f in FAMILIES if f.n_params], ids=lambda f: f.key)
def test_the_fitters_forms_are_the_emitted_function(fam):
    """The final solve's columns in x, combined with the linear coefficients, are the tree's values
    with the numbers the family emits from them; the grid search's and refinement's columns in u
    span the same functions at the same theta (their coefficients differ by the unit's scale)."""
    rng = np.random.default_rng(2)
    x = rng.uniform(*GUARD, 300)
    for _ in range(5):
        theta, c, params = family_numbers(fam, rng)
        want = fam.evaluate(x, params)
        assert close(fam.columns_x(x, fam.theta_to_x(theta, CTX)) @ c, want, 1e-11)
        if fam.n_theta:
            cols = fam.columns_u(CTX.u(x), theta[None, :], CTX)[0]
            fit = cols @ np.linalg.lstsq(cols, want, rcond=None)[0]
            assert close(fit, want, 1e-9)


def test_the_op_count_prices_the_tree():
    """One operation per arithmetic node and call plus the add into the node; a division costs
    DIV_COST, a call its CALL_COST more (the ladder's C cost, unchanged from the regex count it replaced)."""
    want = {"constant": (1, 1.0), "linear": (2, 2.0), "quadratic": (4, 4.0), "rational+": (3, 8.0), "cubic": (6, 6.0),
            "exp+": (5, 25.0), "sin": (5, 105.0), "tanh": (5, 45.0), "gaussian": (7, 27.0), "linear_tanh": (7, 47.0),
            "silu": (7, 47.0), "linear_exp+": (7, 27.0), "linear_sin": (7, 107.0)}
    got = {f.key: (f.ops, f.cost) for f in FAMILIES}
    assert {k: got[k] for k in want} == want
    assert price(grammar.parse("-x/p0 + x**3", ["p0"])) == (5, 10.0)


def random_tree(rng, depth: int = 0):
    kind = rng.integers(0, 7 if depth < 5 else 3)
    if kind == 0:
        return Const(int(rng.integers(0, 10)) if rng.random() < 0.5 else float(rng.choice([0.25, 1.5, 3e-7, 12.0])))
    if kind == 1:
        return Param(f"p{rng.integers(0, 12)}")
    if kind == 2:
        return X
    if kind == 3:
        return Neg(random_tree(rng, depth + 1))
    if kind == 4:
        return Binary(str(rng.choice(["+", "-", "*", "/"])), random_tree(rng, depth + 1), random_tree(rng, depth + 1))
    if kind == 5:
        base = random_tree(rng, depth + 1)
        while any(isinstance(n, Pow) for n in walk(base)):
            base = random_tree(rng, depth + 1)
        return Pow(base, int(rng.choice([-3, -1, 2, 3, 8])))
    return Call(str(rng.choice(list(FUNCTIONS))), random_tree(rng, depth + 1))


def test_text_parses_back_to_the_same_tree():
    rng = np.random.default_rng(3)
    for _ in range(500):
        tree = random_tree(rng)
        s = text(tree)
        assert grammar.parse(s, param_names(tree)) == tree, s
    assert text(grammar.parse("-(p1*x + p2)**2 - (x - p0) - -x", ["p0", "p1", "p2"])) == "-(p1*x + p2)**2 - (x - p0) - -x"


def test_check_refuses_by_the_tree_and_names_the_subexpression():
    tree = grammar.parse("p0*x + exp(100*x)", ["p0"])
    with pytest.raises(grammar.ExprError, match=r"'exp\(100\*x\)' is not finite within float32"):
        grammar.check(tree, {"p0": 1.0}, (0.0, 1.0))
    grammar.check(tree, {"p0": 1.0}, (-1.0, 0.5))


# -- explain evaluates the manifest's expression -----------------------------------------------------
FIXTURE = lite_ir()


@pytest.mark.parametrize("label", ["exp", "tanh", "cubic", "rational", "linear", "quadratic", "sin"])
def test_explain_values_are_the_manifests_edges(label):
    """The fixture's exp and tanh edges have fewer parameters and its cubic and rational edges another
    form than the library's families of those names: explain evaluates the expression, not the label."""
    x = np.linspace(-2.0, 2.0, 201)
    found = 0
    for li, layer in enumerate(FIXTURE.layers):
        for e in layer.edges_of("symbolic"):
            if e.family == label:
                found += 1
                assert close(edge_values(FIXTURE, li, e, x), reference.symbolic_edge(e, x))
    assert found


def test_explain_ranks_features_of_a_custom_manifest():
    """A manifest whose labels are "custom" or wrong ranks its features exactly as when they are right."""
    X_ = np.asarray(FIXTURE.normalization.mean) + np.random.default_rng(5).normal(0, 1, (300, FIXTURE.n_in)) * np.asarray(
        FIXTURE.normalization.std)
    relabelled = relabel(FIXTURE)
    assert relabelled.layers != FIXTURE.layers
    assert feature_ranking(relabelled, X_) == feature_ranking(FIXTURE, X_)


def relabel(ir: IR) -> IR:
    """Every symbolic edge's label replaced: "linear" where it is not linear, else "custom"."""
    layers = []
    for layer in ir.layers:
        es = tuple(replace(e, family="custom" if e.family == "linear" else "linear") if isinstance(e, SymbolicEdge)
                   else e for e in layer.edges)
        layers.append(replace(layer, edges=es))
    return IR.from_dict(replace(ir, layers=tuple(layers)).to_dict())
