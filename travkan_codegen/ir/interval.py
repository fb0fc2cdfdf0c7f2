"""Outward-rounded interval arithmetic: the ranges a formula's parts take over an input range.

An ``Interval`` holds NumPy arrays ``lo <= hi`` (one enclosure per element, so many sub-intervals
evaluate at once); every operation rounds its result one float64 ulp outwards, so an enclosure
computed in float64 contains the exact real range (NumPy's exp, sin and tanh are within an ulp).
A ``Dual`` carries a value enclosure and a derivative enclosure (forward-mode differentiation).
Both plug into the expression tree's one interpreter, ``ir.tree.Values``, through the namespaces
``INTERVALS`` and ``DUALS`` (what NumPy is to it for numbers): the emitter bounds a sine's argument over
an edge's fitted range (emit/plan.py), and the integer model's error bound evaluates an edge's formula and
its slope over sub-intervals (quant/bound.py), with the same visitor that computes the edge's values.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

_INF = np.inf


def _arr(v: Any) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)


class _Arithmetic:
    """The operators that follow from ``_lift``, ``+``, unary ``-`` and ``*`` (Interval, Dual)."""

    def __radd__(self, other):
        return self + other

    def __sub__(self, other):
        return self + (-self._lift(other))

    def __rsub__(self, other):
        return self._lift(other) + (-self)

    def __rmul__(self, other):
        return self * other


@dataclass(frozen=True)
class Interval(_Arithmetic):
    """[lo, hi] element-wise; NaN never appears (an undefined operation widens to the whole line)."""

    lo: np.ndarray
    hi: np.ndarray
    __array_ufunc__ = None  # a NumPy scalar on the left defers to the reflected operator, not to an object array

    @staticmethod
    def of(lo: Any, hi: Any | None = None) -> "Interval":
        lo = _arr(lo)
        return Interval(lo, lo if hi is None else _arr(hi))

    @staticmethod
    def outward(lo: Any, hi: Any) -> "Interval":
        lo, hi = _arr(lo), _arr(hi)
        bad = np.isnan(lo) | np.isnan(hi)
        return Interval(np.where(bad, -_INF, np.nextafter(lo, -_INF)), np.where(bad, _INF, np.nextafter(hi, _INF)))

    @property
    def mag(self) -> np.ndarray:
        """max |v| over the interval."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))

    def contains_zero(self) -> np.ndarray:
        return (self.lo <= 0.0) & (self.hi >= 0.0)

    def _lift(self, other: Any) -> "Interval":
        return other if isinstance(other, Interval) else Interval.of(other)

    def __add__(self, other):
        o = self._lift(other)
        return Interval.outward(self.lo + o.lo, self.hi + o.hi)

    def __neg__(self):
        return Interval(-self.hi, -self.lo)

    def __mul__(self, other):
        o = self._lift(other)
        with np.errstate(invalid="ignore"):  # 0 * inf: the product's enclosure is then the whole line
            p = np.stack([self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi])
        return Interval.outward(np.min(p, axis=0), np.max(p, axis=0))

    def reciprocal(self) -> "Interval":
        zero = self.contains_zero()
        with np.errstate(divide="ignore", over="ignore"):
            lo, hi = 1.0 / self.hi, 1.0 / self.lo
        return Interval.outward(np.where(zero, -_INF, lo), np.where(zero, _INF, hi))

    def __truediv__(self, other):
        return self * self._lift(other).reciprocal()

    def __rtruediv__(self, other):
        return self._lift(other) * self.reciprocal()

    def __pow__(self, n: int):
        if n == 0:
            return Interval.of(np.ones_like(self.lo))
        if n < 0:
            return (self ** -n).reciprocal()
        with np.errstate(over="ignore"):
            a, b = self.lo ** n, self.hi ** n
        if n % 2:
            return Interval.outward(a, b)
        lo = np.where(self.contains_zero(), 0.0, np.minimum(a, b))
        return Interval.outward(lo, np.maximum(a, b))


def _monotone(fn, x: Interval) -> Interval:
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return Interval.outward(fn(x.lo), fn(x.hi))


def _sin(x: Interval) -> Interval:
    """sin over [lo, hi]: the ends, and +-1 where the interval holds pi/2 + 2 pi k (-pi/2 + 2 pi k)."""
    with np.errstate(invalid="ignore"):
        a, b = np.sin(x.lo), np.sin(x.hi)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    turn = 2.0 * np.pi
    k_max = np.floor((x.hi - np.pi / 2) / turn)  # the last pi/2 + 2 pi k at or below hi
    k_min = np.floor((x.hi + np.pi / 2) / turn)
    slack = 1e-12 * (1.0 + np.abs(x.lo))  # the rounding of k's multiple: err towards the wider result
    has_max = np.pi / 2 + turn * k_max >= x.lo - slack
    has_min = -np.pi / 2 + turn * k_min >= x.lo - slack
    wide = ~np.isfinite(x.lo) | ~np.isfinite(x.hi) | (x.hi - x.lo >= turn)
    hi = np.where(has_max | wide, 1.0, hi)
    lo = np.where(has_min | wide, -1.0, lo)
    return Interval.outward(np.maximum(lo, -1.0), np.minimum(hi, 1.0))


# pi/2 is no float64: the interval of the two around it (adding np.pi / 2 alone, rounded outwards, misses
# cos's range by an ulp where x + pi/2 is near 0 and exact)
_HALF_PI = Interval.of(np.nextafter(np.pi / 2, -_INF), np.nextafter(np.pi / 2, _INF))


def _cos(x: Interval) -> Interval:
    return _sin(x + _HALF_PI)


def _abs(x: Interval) -> Interval:
    lo = np.where(x.contains_zero(), 0.0, np.minimum(np.abs(x.lo), np.abs(x.hi)))
    return Interval(lo, x.mag)


def _sqrt(x: Interval) -> Interval:
    return _monotone(np.sqrt, Interval(np.maximum(x.lo, 0.0), x.hi))


def _log(x: Interval) -> Interval:
    return _monotone(np.log, Interval(np.maximum(x.lo, 0.0), x.hi))


# the array namespace ir.tree.Values evaluates a formula in (an entry per NumPy name in tree.FUNCTIONS)
INTERVALS = SimpleNamespace(
    float64=np.float64, asarray=lambda v, dtype=None: Interval.of(v),
    exp=lambda x: _monotone(np.exp, x), tanh=lambda x: _monotone(np.tanh, x), sin=_sin, cos=_cos,
    sqrt=_sqrt, log=_log, abs=_abs,
)


@dataclass(frozen=True)
class Dual(_Arithmetic):
    """A value enclosure and its derivative's enclosure, d/dx of the expression at every point of the value's x."""

    v: Interval
    d: Interval

    @staticmethod
    def variable(x: Interval) -> "Dual":
        return Dual(x, Interval.of(np.ones_like(x.lo)))

    def _lift(self, other: Any) -> "Dual":
        return other if isinstance(other, Dual) else Dual(Interval.of(other), Interval.of(0.0))

    def __add__(self, other):
        o = self._lift(other)
        return Dual(self.v + o.v, self.d + o.d)

    def __neg__(self):
        return Dual(-self.v, -self.d)

    def __mul__(self, other):
        o = self._lift(other)
        return Dual(self.v * o.v, self.d * o.v + self.v * o.d)

    def __truediv__(self, other):
        o = self._lift(other)
        r = o.v.reciprocal()
        return Dual(self.v * r, (self.d * o.v - self.v * o.d) * (r * r))

    def __rtruediv__(self, other):
        return self._lift(other) / self

    def __pow__(self, n: int):
        if n == 0:
            return Dual(self.v ** 0, Interval.of(0.0))
        return Dual(self.v ** n, n * (self.v ** (n - 1)) * self.d)


def _dual_exp(x: Dual) -> Dual:
    e = INTERVALS.exp(x.v)
    return Dual(e, e * x.d)


def _dual_tanh(x: Dual) -> Dual:
    t = INTERVALS.tanh(x.v)
    return Dual(t, (1.0 - t ** 2) * x.d)


def _dual_abs(x: Dual) -> Dual:
    sign = Interval(np.where(x.v.hi < 0, -1.0, np.where(x.v.lo > 0, 1.0, -1.0)),
                    np.where(x.v.lo > 0, 1.0, np.where(x.v.hi < 0, -1.0, 1.0)))
    return Dual(_abs(x.v), sign * x.d)


def _dual_sqrt(x: Dual) -> Dual:
    s = _sqrt(x.v)
    return Dual(s, x.d / (2.0 * s))


DUALS = SimpleNamespace(
    float64=np.float64, asarray=lambda v, dtype=None: Dual(Interval.of(v), Interval.of(0.0)),
    exp=_dual_exp, tanh=_dual_tanh, abs=_dual_abs, sqrt=_dual_sqrt,
    sin=lambda x: Dual(_sin(x.v), _cos(x.v) * x.d), cos=lambda x: Dual(_cos(x.v), -_sin(x.v) * x.d),
    log=lambda x: Dual(_log(x.v), x.d / x.v),
)


def subintervals(lo: float, hi: float, n: int) -> Interval:
    """[lo, hi] cut into n equal pieces (their ends computed in float64, then widened by an ulp)."""
    edges = np.linspace(lo, hi, n + 1)
    edges[0], edges[-1] = lo, hi
    return Interval.outward(edges[:-1], edges[1:])
