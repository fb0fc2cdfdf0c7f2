"""The per-edge fitter and its ladder on plain NumPy functions: exact recovery, priced selection
(attribution, cheaper C on ties, lazy refinement), guards, no silent zeros."""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.symbolic.families import Exponential, Rational, library
from travkan_codegen.symbolic.fit import Unit, fit_family
from travkan_codegen.symbolic.ladder import build_ladders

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


def _choose(ys: list[np.ndarray], lam: float, nu: float = 0.0, x: np.ndarray = X):
    return [lad.choose(lam, nu) for lad in build_ladders(_unit(ys, x))]


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_selection_picks_the_generating_family(name):
    y = TARGETS[name](X)
    rung = _choose([y], lam=1e16 / np.var(y))[0]
    assert rung.kind == "symbolic" and rung.family.name == name
    assert rung.err / np.std(y) <= 1e-6
    # the emitted form reproduces the target from the numbers alone
    assert _nrmse(rung.family, rung.params, rung.const, X, y) <= 1e-6


def test_a_higher_price_of_error_buys_more_parameters():
    y = 0.7 * X + 0.01 * X**2  # a cheap error accepts the line, an expensive one needs the quadratic
    assert [_choose([y], lam)[0].key for lam in (1e2, 1e12)] == ["linear", "quadratic"]


def test_tolerance_follows_attribution():
    """The same shape at two strengths and one price: the weak edge is pruned (its mean kept), the
    strong one must be fitted -- the error an edge may keep grows as its attribution shrinks."""
    shape = np.tanh(3 * X - 0.5)
    weak, strong = _choose([0.01 * shape + 2.0, 3.0 * shape], lam=1e3)
    assert weak.kind == "pruned" and weak.const == pytest.approx(2.0 + 0.01 * np.mean(shape), abs=1e-6)
    assert strong.kind == "symbolic" and strong.err <= 0.03


def test_cheaper_c_wins_when_errors_tie():
    """tanh(1.5x): tanh is exact, a cubic is 1 % off. Where that 1 % costs less than the C cost
    between them (lam 1e3 and 1e4), the cubic wins; priced on error alone, tanh does."""
    y = np.tanh(1.5 * X)
    assert [_choose([y], lam, nu)[0].key for lam in (1e3, 1e4) for nu in (0.0, 0.05)] == ["tanh", "cubic"] * 2
    lad = build_ladders(_unit([y]))[0]
    cubic, tanh = (next(r for r in lad.rungs if r.key == k) for k in ("cubic", "tanh"))
    lad._resolve(tanh)
    assert tanh.err < 1e-12 < 0.005 < cubic.err < 0.02 and cubic.n_params == tanh.n_params and cubic.cost < tanh.cost


def test_unfittable_edge_becomes_a_piecewise_cubic_never_zero():
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=X.size)) * 0.05  # a random walk: no primitive is close
    grid = np.linspace(-1.0, 1.0, 12)  # the trained knots: the near-exact rung
    lad = build_ladders(_unit([y]), grid)[0]
    rung = lad.choose(1e6)
    assert rung.kind == "ppoly" and rung.err < 0.25 * lad.contribution
    assert rung.fit.breaks[0] == -1.0 and rung.fit.breaks[-1] == 1.0
    assert rung.n_params == rung.fit.breaks.size + 4 * rung.fit.n_pieces


def test_only_competitive_candidates_are_refined():
    """At a low price of error the edge is pruned and no nonlinear family is refined at all."""
    lad = build_ladders(_unit([TARGETS["sin"](X) * 1e-3]))[0]
    assert lad.choose(1.0).kind == "pruned"
    assert not any(r.resolved for r in lad.rungs if r.family is not None and r.family.n_theta)


def test_every_edge_of_a_unit_gets_its_own_decision():
    """The edges of one node are fitted together (shared columns); each keeps its own target."""
    names = sorted(TARGETS)
    ys = [TARGETS[n](X) for n in names] + [np.zeros_like(X)]
    rungs = _choose(ys, lam=1e16)
    assert [(r.kind, r.family.name if r.family else r.key) for r in rungs] == [("symbolic", n) for n in names] + [
        ("pruned", "pruned")]
    for r, y in zip(rungs[:-1], ys):
        assert _nrmse(r.family, r.params, r.const, X, y) <= 1e-6, r.key
    assert rungs[-1].const == 0.0 and rungs[-1].err == 0.0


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
