"""ir/interval.py through ir/tree.py's interpreter: every operation and function encloses the values
it bounds (checked on dense samples of random intervals), sin and cos find their turning points, an
undefined operation widens to the whole line, and call_arguments gives each call's argument range."""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.ir.expr import parse
from travkan_codegen.ir.interval import INTERVALS, Interval
from travkan_codegen.ir.tree import FUNCTIONS, Values, call, call_arguments, X, param

RNG = np.random.default_rng(0)


def random_intervals(n: int, scale: float, positive: bool = False) -> tuple[Interval, np.ndarray]:
    """n intervals and 257 points of each (ends included)."""
    a, b = RNG.uniform(-scale, scale, (2, n))
    if positive:
        a, b = np.abs(a) + 1e-3, np.abs(b) + 1e-3
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    t = np.linspace(0.0, 1.0, 257)[:, None]
    return Interval.of(lo, hi), np.clip(lo + t * (hi - lo), lo, hi)  # lo + (hi - lo) may round past hi


def assert_encloses(got: Interval, values: np.ndarray) -> None:
    assert np.all(got.lo <= values.min(axis=0)) and np.all(got.hi >= values.max(axis=0))


@pytest.mark.parametrize("fn", sorted(FUNCTIONS))
def test_every_grammar_function_encloses_its_values(fn):
    box, points = random_intervals(4000, 12.0, positive=fn in ("sqrt", "log"))
    if fn == "exp":
        box, points = random_intervals(4000, 30.0)
    numpy_fn = getattr(np, FUNCTIONS[fn])
    assert_encloses(getattr(INTERVALS, FUNCTIONS[fn])(box), numpy_fn(points))


def test_sin_and_cos_reach_their_extremes_and_no_further():
    box = Interval.of([0.0, 1.0, -0.1, 3.0], [np.pi, 2.0, 0.1, 3.0 + 2 * np.pi])
    s = INTERVALS.sin(box)
    np.testing.assert_allclose(s.hi, [1.0, 1.0, np.sin(0.1), 1.0], rtol=1e-15)
    np.testing.assert_allclose(s.lo, [0.0, np.sin(1.0), -np.sin(0.1), -1.0], rtol=1e-15, atol=1e-300)
    c = INTERVALS.cos(Interval.of(-0.5, 0.25))
    assert abs(c.hi - 1.0) < 1e-15 and abs(c.lo - np.cos(0.5)) < 1e-15


@pytest.mark.parametrize("op", ["+", "-", "*", "/"])
def test_arithmetic_encloses_its_values(op):
    (a, pa), (b, pb) = random_intervals(3000, 5.0), random_intervals(3000, 5.0)
    fn = {"+": np.add, "-": np.subtract, "*": np.multiply, "/": np.divide}[op]
    got = {"+": a + b, "-": a - b, "*": a * b, "/": a / b}[op]
    with np.errstate(divide="ignore", invalid="ignore"):
        values = fn(pa, pb)
    finite = np.all(np.isfinite(values), axis=0)  # b's points may hit 0: then the enclosure is the line
    assert_encloses(Interval(got.lo[finite], got.hi[finite]), values[:, finite])
    if op == "/":
        through_zero = b.contains_zero()
        assert np.all(np.isneginf(got.lo[through_zero])) and np.all(np.isposinf(got.hi[through_zero]))


def test_powers_and_python_numbers_on_either_side():
    box, points = random_intervals(2000, 3.0)
    for n in (2, 3, -2):
        with np.errstate(divide="ignore"):
            values = points ** float(n)
        ok = np.all(np.isfinite(values), axis=0)
        got = box ** n
        assert_encloses(Interval(got.lo[ok], got.hi[ok]), values[:, ok])
    got = 2.0 - np.float64(3.0) * box  # a NumPy scalar on the left defers to Interval, not to an object array
    assert isinstance(got, Interval)
    assert_encloses(got, 2.0 - 3.0 * points)


def test_outward_rounding_and_nan_widen():
    third = Interval.of(1.0) / 3.0
    assert third.lo < 1.0 / 3.0 < third.hi
    inf = Interval.of(np.inf) * 0.0  # inf * 0: undefined, so the whole line
    assert inf.lo == -np.inf and inf.hi == np.inf


def test_the_tree_interpreter_bounds_a_formula():
    tree = parse("p0*x + p1*sin(p2*x + p3)", ["p0", "p1", "p2", "p3"])
    params = {"p0": 1.0, "p1": -2.0, "p2": 3.0, "p3": 0.5}
    x = np.linspace(-2.0, 1.5, 100001)
    got = Values(Interval.of(-2.0, 1.5), params, INTERVALS)(tree)
    values = Values(x, params)(tree)
    assert got.lo <= values.min() and got.hi >= values.max()


def test_call_arguments_gives_each_calls_range():
    p = [param(n) for n in range(4)]
    inner = call("cos", p[2] * X)
    tree = p[0] * call("sin", p[1] * X + p[3]) + call("exp", inner)
    args = call_arguments(tree, Interval.of(-2.0, 3.0), {"p0": 1.0, "p1": -4.0, "p2": 0.5, "p3": 1.0}, INTERVALS)
    assert set(args) == {call("sin", p[1] * X + p[3]), inner, call("exp", inner)}
    sin_arg = args[call("sin", p[1] * X + p[3])]
    assert sin_arg.lo <= -11.0 and -11.0 - sin_arg.lo < 1e-12 and 9.0 <= sin_arg.hi < 9.0 + 1e-12
    exp_arg = args[call("exp", inner)]  # cos over [-1, 1.5]: [cos 1.5, 1]
    assert exp_arg.hi >= 1.0 and abs(exp_arg.lo - np.cos(1.5)) < 1e-12
    plain = call_arguments(tree, np.array([0.5]), {"p0": 1.0, "p1": -4.0, "p2": 0.5, "p3": 1.0})
    np.testing.assert_allclose(plain[inner], [0.25])
