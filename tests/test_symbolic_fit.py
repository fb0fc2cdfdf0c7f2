"""The per-edge fitter on plain NumPy functions: exact recovery, selection, guards, no silent zeros."""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.symbolic.families import FAMILIES, Exponential, Rational, library
from travkan_codegen.symbolic.fit import Unit, fit_family, fit_unit

X = np.linspace(-1.0, 1.0, 1024)

TARGETS = {
    "sin": lambda x: 2 * np.sin(3 * x + 1) + 0.5,
    "quadratic": lambda x: 0.3 * (1.7 * x - 0.4) ** 2 + 0.1,
    "exp": lambda x: np.exp(2 * x),
    "rational": lambda x: 1 / (x + 1.5),
    "tanh": lambda x: np.tanh(4 * x - 1),
}


def _nrmse(fam, params, const, x, y):
    return float(np.sqrt(np.mean((fam.evaluate(x, params) + const - y) ** 2)) / np.std(y))


def _unit(ys: list[np.ndarray], x: np.ndarray = X) -> Unit:
    y = np.stack(ys, axis=1)
    w = np.full(x.size, 1.0 / x.size)
    lo, hi = float(x.min()), float(x.max())
    return Unit(0, 0, x, w, y, np.ones_like(y), list(range(y.shape[1])), lo, hi, lo - 0.2, hi + 0.2)


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_family_recovers_primitive(name):
    y = TARGETS[name](X)
    best = min((fit_family(f, X, y) for f in library() if f.name == name), key=lambda c: c.rms)
    assert best.rejected is None
    assert _nrmse(best.family, best.params, best.const, X, y) <= 1e-6


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_selection_picks_the_generating_family(name):
    y = TARGETS[name](X)
    fit = fit_unit(_unit([y]), tol=1e-9 * np.std(y))[0]
    assert fit.status == "symbolic"
    assert fit.family == name
    assert fit.logit_rms / np.std(y) <= 1e-6
    # the emitted form reproduces the target from the manifest's numbers alone
    assert _nrmse(FAMILIES[fit.family], fit.params, fit.const, X, y) <= 1e-6


def test_simplest_family_within_budget_wins():
    y = 0.7 * X + 0.01 * X**2  # a loose budget accepts the line, a tight one needs the quadratic
    loose = fit_unit(_unit([y]), tol=0.01)[0]
    tight = fit_unit(_unit([y]), tol=1e-8)[0]
    assert (loose.family, tight.family) == ("linear", "quadratic")


def test_negligible_edge_is_pruned_with_reason_and_constant_kept():
    y = 3.0 + 1e-6 * np.sin(5 * X)
    fit = fit_unit(_unit([y]), tol=1e-3)[0]
    assert fit.status == "pruned"
    assert "budget" in fit.reason and fit.contribution <= 1e-3
    assert fit.const == pytest.approx(3.0, abs=1e-5)  # folded into the bias, not dropped


def test_unfittable_edge_stays_spline_never_zero():
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=X.size))  # a random walk: no primitive within a tight budget
    fit = fit_unit(_unit([y]), tol=1e-4)[0]
    assert fit.status == "spline" and fit.reason


def test_every_edge_of_a_unit_gets_its_own_decision():
    """The edges of one node are fitted together (shared columns); each keeps its own target."""
    names = sorted(TARGETS)
    ys = [TARGETS[n](X) for n in names] + [np.zeros_like(X)]
    fits = fit_unit(_unit(ys), tol=1e-6)
    assert [f.j for f in fits] == list(range(len(ys)))
    assert [(f.status, f.family) for f in fits] == [("symbolic", n) for n in names] + [("pruned", "constant")]
    for f, y in zip(fits[:-1], ys):
        assert _nrmse(FAMILIES[f.family], f.params, f.const, X, y) <= 1e-6, f.family
    assert fits[-1].const == 0.0 and fits[-1].contribution == 0.0


def test_pole_inside_domain_is_never_emitted():
    x = np.linspace(-1.0, 1.0, 1024)
    y = np.real(1.0 / (x - 0.3 + 0.05j))  # steep, with a near-pole inside [-1, 1]
    for fam in (Rational(+1), Rational(-1)):
        cand = fit_family(fam, x, y, guard=(-1.2, 1.2))
        pole = -cand.params[1]
        assert not -1.2 <= pole <= 1.2
    assert Rational(+1).guard((1.0, -0.3), -1.2, 1.2) is not None  # pole at 0.3 inside


def test_exp_argument_over_80_is_rejected():
    assert Exponential(+1).guard((1.0, 100.0, 0.0), -1.0, 1.0) is not None
    assert Exponential(+1).guard((1.0, 10.0, 0.0), -1.0, 1.0) is None
    y = np.exp(200 * X)  # would need exp arguments up to 200: the fitter cannot produce them
    cand = fit_family(Exponential(+1), X, y)
    a, b = cand.params[1], cand.params[2]
    assert max(a * -1.2 + b, a * 1.2 + b) <= 80.0 + 1e-9
