"""One expression tree per symbolic edge: the manifest's text parses to the typed tree and prints
back to the same text, the tree's NumPy and torch interpreter and sympy's lambdify of its sympy
form agree, and the manifest check refuses by the tree, naming the subexpression."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from travkan_codegen.ir import expr as grammar
from travkan_codegen.ir import reference
from travkan_codegen.ir.manifest import SymbolicEdge
from travkan_codegen.ir.tree import FUNCTIONS, X, Binary, Call, Const, Neg, Param, Pow, evaluate, param_names, text, walk

DOMAIN = (-2.0, 2.0)
# every node kind and function of the grammar, as a manifest may write it
CUSTOM = "p0*sqrt(Abs(x) + 1) - log(p1 + x**2)/cos(0.25*x) + tanh(-x)**3 - 2*sin(p2*x)*exp(-x/3) + 0.5*(x + 3)**-2"
CUSTOM_PARAMS = {"p0": 0.75, "p1": 1.5, "p2": -1.25}


def close(a, b, tol: float = 1e-12) -> bool:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol * (1.0 + np.abs(b))))


def test_a_custom_formula_has_one_value_in_numpy_torch_and_sympy():
    e = SymbolicEdge(0, 0, "custom", CUSTOM, dict(CUSTOM_PARAMS), DOMAIN, {})
    x = np.random.default_rng(1).uniform(*DOMAIN, 400)
    want = evaluate(e.tree, x, e.params)
    got = evaluate(e.tree, torch.as_tensor(x), {k: torch.tensor(v, dtype=torch.float64) for k, v in e.params.items()},
                   xp=torch).numpy()
    assert np.ptp(want) > 0 and close(got, want) and close(reference.symbolic_edge(e, x), want)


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
