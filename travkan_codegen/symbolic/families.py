"""The primitive library: each family is ``d + sum_m c_m g_m(x; theta)`` with linear c, d.

Each family states its formula once, as an expression tree (ir/tree.py) in x with the parameters
p0, p1, ...: ``tree`` is the manifest's ``expr``, what every evaluator computes (``evaluate``) and
what ``price`` counts. The constant d is never emitted: it is folded into the layer bias.

Variable projection (fit.py) solves c, d by least squares for each theta, so at most two
nonlinear parameters are searched. It fits in the edge's unit coordinate u = (x - m) / s (u in
[-1, 1] on the data), where theta has natural bounds: ``fit_u(ctx)`` is the family as a tree in
u, linear in its coefficients c0, c1, ... with nonlinear parameters t0, t1. The final linear solve
is in x: ``fit_x`` is the tree itself (its first ``n_linear`` parameters are the coefficients)
except where the emitted form is not linear in them (the sinusoid's amplitude and phase) or
evaluates differently (Horner). The least-squares columns g_m are read off these trees by one
visitor (``linear_columns``); the tests check that every form is the emitted function.

Domain guards are built into the parametrisations: an exponential is referenced at the guard
interval's edge, so its argument lies in [-80, 0] there; a pole is parametrised to lie outside
the guard interval plus a margin. ``guard`` re-checks the emitted numbers anyway.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache, reduce
from typing import Any, Mapping, Sequence

import numpy as np

from ..ir.tree import (X, Binary, Call, Const, Neg, Node, Param, Pow, Values, Visitor, call, children, evaluate,
                       param, param_names, text, walk)

EXP_ARG_MAX = 80.0  # float32 exp overflows at 88.7: no emitted exp argument may exceed this
POLE_MARGIN = 0.05  # extra distance (u units) between a pole and the guard interval
# C cost of a call or a division in multiply-adds (one core, f32 libm): the selection prefers the
# cheaper C when errors tie -- polynomial before rational before exp/tanh before sin, whose argument
# reduction also costs ~4 KB of Cortex-M flash (docs/firmware.md).
CALL_COST = {"exp": 20.0, "tanh": 40.0, "sin": 100.0}
DIV_COST = 6.0


def price(tree: Node) -> tuple[int, float]:
    """(operations, weighted C cost) of an edge formula, counting the add into its node: an
    operation costs 1, a division DIV_COST, a call 1 plus its CALL_COST."""
    ops, cost = 1, 1.0
    for n in walk(tree):
        if isinstance(n, Call):
            ops, cost = ops + 1, cost + 1.0 + CALL_COST[n.fn]
        elif isinstance(n, (Neg, Binary, Pow)):
            ops, cost = ops + 1, cost + (DIV_COST if isinstance(n, Binary) and n.op == "/" else 1.0)
    return ops, cost


class _Linear(Visitor):
    """A tree linear in the coefficients ``linear`` as {coefficient: its column}: every basis
    function evaluated once, the coefficient-free parts by the NumPy interpreter."""

    def __init__(self, form: Node, at: Any, bound: Mapping[str, Any], linear: Sequence[str]) -> None:
        self.values = Values(at, bound)
        self.dependent: set[int] = set()
        for n in reversed(list(walk(form))):  # children before parents
            if (isinstance(n, Param) and n.name in linear) or any(id(c) in self.dependent for c in children(n)):
                self.dependent.add(id(n))

    def __call__(self, node: Node) -> dict[str | None, Any]:
        return super().__call__(node) if id(node) in self.dependent else {None: self.values(node)}

    def _Param(self, n: Param):
        return {n.name: 1.0}

    def _Neg(self, n: Neg):
        return {k: -v for k, v in self(n.arg).items()}

    def _Binary(self, n: Binary):
        a, b = self(n.left), self(n.right)
        if n.op in "+-":
            out = dict(a)
            for k, v in b.items():
                out[k] = (out[k] + v if n.op == "+" else out[k] - v) if k in out else (v if n.op == "+" else -v)
            return out
        if n.op == "*" and list(a) == [None]:
            return {k: a[None] * v for k, v in b.items()}
        if n.op in "*/" and list(b) == [None]:
            return {k: v * b[None] if n.op == "*" else v / b[None] for k, v in a.items()}
        return self._Pow(n)

    def _Pow(self, n: Node):
        raise ValueError(f"{text(n)!r} is not linear in its coefficients")

    _Call = _Pow


def linear_columns(form: Node, at: Any, bound: Mapping[str, Any], linear: Sequence[str]) -> np.ndarray:
    """The columns d form / d c of a tree linear in the coefficients ``linear`` (in that order) at
    ``at``, the other parameters ``bound`` (arrays broadcast: theta [T, 1] with u [N] gives
    [T, N]) -> [..., len(linear)]."""
    parts = _Linear(form, at, bound, linear)(form)
    if set(parts) != set(linear):
        raise ValueError(f"{text(form)!r} is not a sum of columns in {list(linear)}")
    shape = np.broadcast_shapes(*(np.shape(parts[c]) for c in linear))
    return np.stack([np.broadcast_to(parts[c], shape) for c in linear], axis=-1)


def coefficients(n: int) -> list[Param]:
    return [Param(f"c{m}") for m in range(n)]


def thetas(n: int) -> list[Param]:
    return [Param(f"t{m}") for m in range(n)]


@dataclass(frozen=True)
class Context:
    """Where an edge lives: data centre m and half-width s, guard interval [gl, gh] in u units."""

    m: float
    s: float
    gl: float
    gh: float

    def u(self, x: np.ndarray) -> np.ndarray:
        return (x - self.m) / self.s


class Family:
    """One primitive family: its tree, and how it is fitted (theta grid and bounds, u and x forms)."""

    name: str = ""
    key: str = ""  # unique within the library (a family may have sign variants)
    group: str = ""  # the paper's term groups (explain.py): linear, quadratic, exponential, sinusoidal, ...
    tree: Node = Const(0)  # the emitted formula in x and p0..p{n-1}
    n_linear: int = 0  # least-squares columns of the fit
    n_theta: int = 0

    @property
    def expr(self) -> str:
        return text(self.tree)

    @property
    def param_names(self) -> list[str]:
        return param_names(self.tree)

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def tier(self) -> int:
        """Complexity rank: the number of emitted parameters."""
        return self.n_params

    @property
    def ops(self) -> int:
        return price(self.tree)[0]

    @property
    def cost(self) -> float:
        return price(self.tree)[1]

    def evaluate(self, x: Any, p: Sequence[Any], xp: Any = np) -> Any:
        """The emitted formula (without d) at array x for the parameters p0.. in order (numbers, or
        arrays that broadcast with x), in NumPy or (xp=torch) torch."""
        return evaluate(self.tree, x, dict(zip(self.param_names, p)), xp)

    def theta_grid(self, ctx: Context) -> np.ndarray:
        return np.zeros((1, 0))

    def theta_bounds(self, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(0), np.zeros(0)

    def fit_u(self, ctx: Context) -> Node:
        """The family in u with coefficients c0.. and nonlinear parameters t0.. (families with theta)."""
        raise NotImplementedError(f"{self.key} has no nonlinear parameters")

    @property
    def fit_x(self) -> Node:
        """The family in x, linear in ``x_names()[0]``, nonlinear in ``x_names()[1]`` (x-space theta)."""
        return self.tree

    def x_names(self) -> tuple[list[str], list[str]]:
        names = self.param_names
        return names[:self.n_linear], names[self.n_linear:]

    def columns_u(self, u: np.ndarray, theta: np.ndarray, ctx: Context) -> np.ndarray:
        """Linear columns (no constant) at u [N] for theta [T, n_theta] -> [T, N, n_linear]."""
        bound = {t.name: theta[:, k:k + 1] for k, t in enumerate(thetas(self.n_theta))}
        return linear_columns(_fit_u(self, ctx), u, bound, [c.name for c in coefficients(self.n_linear)])

    def theta_to_x(self, theta: np.ndarray, ctx: Context) -> np.ndarray:
        """Map u-space theta to the x-space nonlinear parameters of ``fit_x``."""
        return np.zeros(0)

    def columns_x(self, x: np.ndarray, tx: np.ndarray) -> np.ndarray:
        """The same span as columns_u, in x: [N, n_linear]."""
        linear, nonlinear = self.x_names()
        return linear_columns(self.fit_x, x, dict(zip(nonlinear, tx)), linear)

    def params(self, tx: np.ndarray, c: np.ndarray) -> tuple[float, ...]:
        """Emitted parameters p0.. from the x-space theta and linear coefficients."""
        return tuple(float(v) for v in (*c, *tx))

    def guard(self, p: tuple[float, ...], lo: float, hi: float) -> str | None:
        """Reason to reject the emitted numbers on the guard interval [lo, hi], or None."""
        if not all(np.isfinite(p)):
            return "non-finite parameter"
        return None


@lru_cache(maxsize=256)
def _fit_u(fam: Family, ctx: Context) -> Node:
    """One u-form tree per (family, edge): the refinement evaluates it a few hundred times."""
    return fam.fit_u(ctx)


def _log_grid(lo: float, hi: float, n: int) -> np.ndarray:
    return np.exp(np.linspace(np.log(lo), np.log(hi), n))


def _mesh(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aa, bb = np.meshgrid(a, b, indexing="ij")
    return np.stack([aa.ravel(), bb.ravel()], axis=1)


def _sum(terms: Sequence[Node]) -> Node:
    return reduce(lambda a, b: a + b, terms)


class Constant(Family):
    name = key = "constant"
    group = "bias"


class Polynomial(Family):
    """Degree 1..3 without the constant, emitted in Horner form, highest power first; fitted on
    the monomials x**3, x**2, x."""

    NAMES = {1: "linear", 2: "quadratic", 3: "cubic"}

    def __init__(self, degree: int) -> None:
        self.degree = self.n_linear = degree
        self.name = self.key = self.NAMES[degree]
        self.group = "linear" if degree == 1 else "quadratic"
        horner = param(0) * X
        for q in range(1, degree):
            horner = X * (horner + param(q))
        self.tree = horner

    @property
    def fit_x(self) -> Node:
        return _sum([param(q) * (X ** (self.degree - q) if self.degree - q > 1 else X) for q in range(self.degree)])


class Exponential(Family):
    """c*exp(sigma*alpha*(u - r)) with r the guard edge on sigma's side: argument in [-80, 0]."""

    n_theta = 1

    def __init__(self, sign: int, with_linear: bool = False) -> None:
        self.sign, self.with_linear = sign, with_linear
        self.name = "linear_exp" if with_linear else "exp"
        self.key = f"{self.name}{'+' if sign > 0 else '-'}"
        self.group = "composite" if with_linear else "exponential"
        p = [param(n) for n in range(4)]
        self.tree = p[0] * X + p[1] * call("exp", p[2] * X + p[3]) if with_linear else p[0] * call("exp", p[1] * X + p[2])
        self.n_linear = 2 if with_linear else 1

    def _alpha_max(self, ctx: Context) -> float:
        return EXP_ARG_MAX / (ctx.gh - ctx.gl)

    def _ref(self, ctx: Context) -> float:
        return ctx.gh if self.sign > 0 else ctx.gl

    def theta_grid(self, ctx):
        hi = self._alpha_max(ctx)
        return _log_grid(min(0.02, hi / 10), hi, 40)[:, None]

    def theta_bounds(self, ctx):
        hi = self._alpha_max(ctx)
        return np.array([min(0.005, hi / 40)]), np.array([hi])

    def fit_u(self, ctx):
        (t,), c = thetas(1), coefficients(2)
        g = call("exp", self.sign * t * (X - self._ref(ctx)))
        return c[0] * X + c[1] * g if self.with_linear else c[0] * g

    def theta_to_x(self, theta, ctx):
        a = self.sign * theta[0]
        return np.array([a / ctx.s, -a * (ctx.m / ctx.s + self._ref(ctx))])

    def guard(self, p, lo, hi):
        reason = super().guard(p, lo, hi)
        if reason:
            return reason
        a, b = p[-2], p[-1]
        top = max(a * lo + b, a * hi + b)
        return f"exp argument reaches {top:.3g} > {EXP_ARG_MAX:g} on the guard interval" if top > EXP_ARG_MAX else None


class Sine(Family):
    """c1*sin(w u) + c2*cos(w u), emitted as R*sin(a x + b) (phase absorbed)."""

    W_MIN, W_MAX = 0.05, 30.0
    n_theta = 1

    def __init__(self, with_linear: bool = False) -> None:
        self.with_linear = with_linear
        self.name = self.key = "linear_sin" if with_linear else "sin"
        self.group = "composite" if with_linear else "sinusoidal"
        p = [param(n) for n in range(4)]
        self.tree = p[0] * X + p[1] * call("sin", p[2] * X + p[3]) if with_linear else p[0] * call("sin", p[1] * X + p[2])
        self.n_linear = 3 if with_linear else 2

    def _sum_of_waves(self, arg: Node) -> Node:
        c = coefficients(self.n_linear)
        waves = c[-2] * call("sin", arg) + c[-1] * call("cos", arg)
        return c[0] * X + waves if self.with_linear else waves

    def theta_grid(self, ctx):
        return _log_grid(self.W_MIN, self.W_MAX, 64)[:, None]

    def theta_bounds(self, ctx):
        return np.array([self.W_MIN / 2]), np.array([self.W_MAX])

    def fit_u(self, ctx):
        return self._sum_of_waves(thetas(1)[0] * X)

    def theta_to_x(self, theta, ctx):
        return np.array([theta[0] / ctx.s, -theta[0] * ctx.m / ctx.s])

    @property
    def fit_x(self) -> Node:
        t = thetas(2)
        return self._sum_of_waves(t[0] * X + t[1])

    def x_names(self):
        return [c.name for c in coefficients(self.n_linear)], [t.name for t in thetas(2)]

    def params(self, tx, c):
        c1, c2 = c[-2], c[-1]
        amp, phase = float(np.hypot(c1, c2)), float(np.arctan2(c2, c1))
        lead = (float(c[0]),) if self.with_linear else ()
        return (*lead, amp, float(tx[0]), float(tx[1] + phase))


class Sigmoidal(Family):
    """tanh, gaussian and the tanh composites: a column g(a(u - u0)) with (a, u0) searched in 2-D."""

    A_RANGE = {"tanh": (0.05, 40.0), "gaussian": (0.1, 20.0)}
    U0 = 1.5
    n_theta = 2

    def __init__(self, kind: str, combo: str = "") -> None:
        self.kind, self.combo = kind, combo
        p = [param(n) for n in range(4)]
        if combo == "linear":
            self.name = self.key = "linear_tanh"
            self.group, self.tree = "composite", p[0] * X + p[1] * call("tanh", p[2] * X + p[3])
        elif combo == "silu":
            self.name = self.key = "silu"
            self.group, self.tree = "composite", X * (p[0] + p[1] * call("tanh", p[2] * X + p[3]))
        else:
            self.name = self.key = kind
            self.group, self.tree = "exponential", p[0] * self._g(p[1] * X + p[2])
        self.n_linear = 2 if combo else 1

    def _g(self, t: Node) -> Node:
        return call("tanh", t) if self.kind == "tanh" else call("exp", -t**2)

    def theta_grid(self, ctx):
        lo, hi = self.A_RANGE[self.kind]
        return _mesh(_log_grid(lo, hi, 16), np.linspace(-self.U0, self.U0, 17))

    def theta_bounds(self, ctx):
        lo, hi = self.A_RANGE[self.kind]
        return np.array([lo / 2, -2 * self.U0]), np.array([hi, 2 * self.U0])

    def fit_u(self, ctx):
        (a, u0), c = thetas(2), coefficients(2)
        g = self._g(a * (X - u0))
        if self.combo == "linear":
            return c[0] * X + c[1] * g
        if self.combo == "silu":
            xs = X + ctx.m / ctx.s  # x / s: the silu-like column is x*g
            return c[0] * xs + c[1] * (xs * g)
        return c[0] * g

    def theta_to_x(self, theta, ctx):
        a, u0 = theta[0], theta[1]
        return np.array([a / ctx.s, -a * (ctx.m / ctx.s + u0)])


class Rational(Family):
    """c/(u - P) with the pole P = gh + margin + e (sign +) or gl - margin - e (sign -), e > 0;
    emitted as p0/(x + p1), p1 = -P in x units."""

    name = "rational"
    group = "rational"
    tree = param(0) / (X + param(1))
    n_linear = n_theta = 1
    E_RANGE = (1e-3, 1e3)

    def __init__(self, sign: int) -> None:
        self.sign = sign
        self.key = f"rational{'+' if sign > 0 else '-'}"

    def _pole(self, e, ctx: Context):
        """The pole in u for e (a number, or a tree node in ``fit_u``)."""
        return ctx.gh + POLE_MARGIN + e if self.sign > 0 else ctx.gl - POLE_MARGIN - e

    def theta_grid(self, ctx):
        return _log_grid(*self.E_RANGE, 48)[:, None]

    def theta_bounds(self, ctx):
        return np.array([self.E_RANGE[0] / 2]), np.array([self.E_RANGE[1]])

    def fit_u(self, ctx):
        return coefficients(1)[0] / (X - self._pole(thetas(1)[0], ctx))

    def theta_to_x(self, theta, ctx):
        return np.array([-(ctx.m + ctx.s * self._pole(theta[0], ctx))])

    def guard(self, p, lo, hi):
        reason = super().guard(p, lo, hi)
        if reason:
            return reason
        pole = -p[1]
        return f"pole at {pole:.6g} inside the guard interval [{lo:.6g}, {hi:.6g}]" if lo <= pole <= hi else None


def library() -> list[Family]:
    """Every candidate, in the order ties are broken (simplest first)."""
    return [
        Constant(),
        Polynomial(1),
        Polynomial(2),
        Rational(+1),
        Rational(-1),
        Polynomial(3),
        Exponential(+1),
        Exponential(-1),
        Sine(),
        Sigmoidal("tanh"),
        Sigmoidal("gaussian"),
        Sigmoidal("tanh", "linear"),
        Sigmoidal("tanh", "silu"),
        Exponential(+1, with_linear=True),
        Exponential(-1, with_linear=True),
        Sine(with_linear=True),
    ]


FAMILIES: dict[str, Family] = {}
for _f in library():
    FAMILIES.setdefault(_f.name, _f)
