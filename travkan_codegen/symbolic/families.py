"""The primitive library: each family is ``d + sum_m c_m g_m(x; theta)`` with linear c, d.

A family fits in the edge's unit coordinate u = (x - m) / s (u in [-1, 1] on the data), where its
nonlinear parameters theta have natural bounds, and is emitted in x with every parameter as a
number (``expr`` names them p0, p1, ...). The constant d is never emitted: it is folded into the
layer bias. Variable projection (fit.py) solves c, d by least squares for each theta, so at most
two nonlinear parameters are searched.

Domain guards are built into the parametrisations: an exponential is referenced at the guard
interval's edge, so its argument lies in [-80, 0] there; a pole is parametrised to lie outside
the guard interval plus a margin. ``guard`` re-checks the emitted numbers anyway.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

EXP_ARG_MAX = 80.0  # float32 exp overflows at 88.7: no emitted exp argument may exceed this
POLE_MARGIN = 0.05  # extra distance (u units) between a pole and the guard interval
# C cost of a call or a division in multiply-adds (one core, f32 libm): the selection prefers the
# cheaper C when errors tie -- polynomial before rational before exp/tanh before sin, whose argument
# reduction also costs ~4 KB of Cortex-M flash (docs/firmware.md).
CALL_COST = {"exp": 20.0, "tanh": 40.0, "sin": 100.0}
DIV_COST = 6.0


def expr_ops(expr: str) -> tuple[int, float]:
    """(operations, weighted C cost) of an edge expression, counting the add into its node."""
    ops = len(re.findall(r"(?<!\*)\*(?!\*)|\*\*|[-+/]", expr)) + 1
    calls = re.findall(r"\b(exp|tanh|sin)\(", expr)
    cost = ops + len(calls) + sum(CALL_COST[c] for c in calls) + (DIV_COST - 1) * expr.count("/")
    return ops + len(calls), float(cost)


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
    """One primitive family; subclasses define the columns, grids and the emitted form."""

    name: str = ""
    key: str = ""  # unique within the library (a family may have sign variants)
    group: str = ""  # the paper's term groups (explain.py): linear, quadratic, exponential, sinusoidal, ...
    expr: str = ""  # sympy-parsable in x and p0..p{n-1}
    n_theta: int = 0

    @property
    def n_params(self) -> int:
        return len(_param_names(self.expr))

    @property
    def tier(self) -> int:
        """Complexity rank: the number of emitted parameters."""
        return self.n_params

    @property
    def ops(self) -> int:
        return expr_ops(self.expr)[0]

    @property
    def cost(self) -> float:
        return expr_ops(self.expr)[1]

    def theta_grid(self, ctx: Context) -> np.ndarray:
        return np.zeros((1, 0))

    def theta_bounds(self, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(0), np.zeros(0)

    def columns_u(self, u: np.ndarray, theta: np.ndarray, ctx: Context) -> np.ndarray:
        """Linear columns (no constant) at u [N] for theta [T, n_theta] -> [T, N, p]."""
        raise NotImplementedError

    def theta_to_x(self, theta: np.ndarray, ctx: Context) -> np.ndarray:
        """Map u-space theta to the x-space nonlinear parameters the columns_x use."""
        return np.zeros(0)

    def columns_x(self, x: np.ndarray, tx: np.ndarray) -> np.ndarray:
        """The same span as columns_u, in x: [N, p]."""
        raise NotImplementedError

    def params(self, tx: np.ndarray, c: np.ndarray) -> tuple[float, ...]:
        """Emitted parameters p0.. from the x-space theta and linear coefficients."""
        raise NotImplementedError

    def evaluate(self, x: Any, p: Any, xp: Any = np) -> Any:
        """The emitted expression (without d) for array x and parameter sequence p."""
        raise NotImplementedError

    def guard(self, p: tuple[float, ...], lo: float, hi: float) -> str | None:
        """Reason to reject the emitted numbers on the guard interval [lo, hi], or None."""
        if not all(np.isfinite(p)):
            return "non-finite parameter"
        return None


def _param_names(expr: str) -> list[str]:
    return sorted(set(re.findall(r"p\d+", expr)))


def _log_grid(lo: float, hi: float, n: int) -> np.ndarray:
    return np.exp(np.linspace(np.log(lo), np.log(hi), n))


def _mesh(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aa, bb = np.meshgrid(a, b, indexing="ij")
    return np.stack([aa.ravel(), bb.ravel()], axis=1)


class Constant(Family):
    name = key = "constant"
    group = "bias"
    expr = "0"

    def columns_u(self, u, theta, ctx):
        return np.zeros((theta.shape[0], u.shape[0], 0))

    def columns_x(self, x, tx):
        return np.zeros((x.shape[0], 0))

    def params(self, tx, c):
        return ()

    def evaluate(self, x, p, xp=np):
        return 0.0 * x


class Polynomial(Family):
    """Degree 1..3 without the constant, emitted in Horner form, highest power first."""

    EXPRS = {1: "p0*x", 2: "x*(p0*x + p1)", 3: "x*(x*(p0*x + p1) + p2)"}
    NAMES = {1: "linear", 2: "quadratic", 3: "cubic"}

    def __init__(self, degree: int) -> None:
        self.degree = degree
        self.name = self.key = self.NAMES[degree]
        self.group = "linear" if degree == 1 else "quadratic"
        self.expr = self.EXPRS[degree]

    def columns_u(self, u, theta, ctx):
        cols = np.stack([u**q for q in range(1, self.degree + 1)], axis=1)
        return np.broadcast_to(cols, (theta.shape[0],) + cols.shape)

    def columns_x(self, x, tx):
        return np.stack([x**q for q in range(self.degree, 0, -1)], axis=1)

    def params(self, tx, c):
        return tuple(float(v) for v in c)

    def evaluate(self, x, p, xp=np):
        acc = p[0] * x
        for q in p[1:]:
            acc = x * (acc + q)
        return acc


class _Affine2:
    """Helpers for an inner a(u - u0) -> p_slope*x + p_offset map."""

    @staticmethod
    def to_x(a: float, u0: float, ctx: Context) -> tuple[float, float]:
        return a / ctx.s, -a * (ctx.m / ctx.s + u0)


class Exponential(Family):
    """c*exp(sigma*alpha*(u - r)) with r the guard edge on sigma's side: argument in [-80, 0]."""

    group = "exponential"

    def __init__(self, sign: int, with_linear: bool = False) -> None:
        self.sign, self.with_linear = sign, with_linear
        self.name = "linear_exp" if with_linear else "exp"
        self.key = f"{self.name}{'+' if sign > 0 else '-'}"
        self.group = "composite" if with_linear else "exponential"
        self.expr = "p0*x + p1*exp(p2*x + p3)" if with_linear else "p0*exp(p1*x + p2)"
        self.n_theta = 1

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

    def columns_u(self, u, theta, ctx):
        g = np.exp(self.sign * theta[:, :1] * (u[None, :] - self._ref(ctx)))[..., None]
        if self.with_linear:
            return np.concatenate([np.broadcast_to(u[None, :, None], g.shape), g], axis=2)
        return g

    def theta_to_x(self, theta, ctx):
        a = self.sign * theta[0]
        return np.array([a / ctx.s, -a * (ctx.m / ctx.s + self._ref(ctx))])

    def columns_x(self, x, tx):
        g = np.exp(tx[0] * x + tx[1])
        return np.stack([x, g], axis=1) if self.with_linear else g[:, None]

    def params(self, tx, c):
        return tuple(float(v) for v in (*c, tx[0], tx[1]))

    def evaluate(self, x, p, xp=np):
        if self.with_linear:
            return p[0] * x + p[1] * xp.exp(p[2] * x + p[3])
        return p[0] * xp.exp(p[1] * x + p[2])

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

    def __init__(self, with_linear: bool = False) -> None:
        self.with_linear = with_linear
        self.name = self.key = "linear_sin" if with_linear else "sin"
        self.group = "composite" if with_linear else "sinusoidal"
        self.expr = "p0*x + p1*sin(p2*x + p3)" if with_linear else "p0*sin(p1*x + p2)"
        self.n_theta = 1

    def theta_grid(self, ctx):
        return _log_grid(self.W_MIN, self.W_MAX, 64)[:, None]

    def theta_bounds(self, ctx):
        return np.array([self.W_MIN / 2]), np.array([self.W_MAX])

    def columns_u(self, u, theta, ctx):
        t = theta[:, :1] * u[None, :]
        cols = [np.sin(t), np.cos(t)]
        if self.with_linear:
            cols.insert(0, np.broadcast_to(u[None, :], t.shape))
        return np.stack(cols, axis=2)

    def theta_to_x(self, theta, ctx):
        return np.array([theta[0] / ctx.s, -theta[0] * ctx.m / ctx.s])

    def columns_x(self, x, tx):
        t = tx[0] * x + tx[1]
        cols = [np.sin(t), np.cos(t)]
        if self.with_linear:
            cols.insert(0, x)
        return np.stack(cols, axis=1)

    def params(self, tx, c):
        c1, c2 = c[-2], c[-1]
        amp, phase = float(np.hypot(c1, c2)), float(np.arctan2(c2, c1))
        lead = (float(c[0]),) if self.with_linear else ()
        return (*lead, amp, float(tx[0]), float(tx[1] + phase))

    def evaluate(self, x, p, xp=np):
        if self.with_linear:
            return p[0] * x + p[1] * xp.sin(p[2] * x + p[3])
        return p[0] * xp.sin(p[1] * x + p[2])


class Sigmoidal(Family):
    """tanh, gaussian and the tanh composites: a column g(a(u - u0)) with (a, u0) searched in 2-D."""

    A_RANGE = {"tanh": (0.05, 40.0), "gaussian": (0.1, 20.0)}
    U0 = 1.5

    def __init__(self, kind: str, combo: str = "") -> None:
        self.kind, self.combo = kind, combo
        self.n_theta = 2
        if combo == "linear":
            self.name = self.key = "linear_tanh"
            self.group, self.expr = "composite", "p0*x + p1*tanh(p2*x + p3)"
        elif combo == "silu":
            self.name = self.key = "silu"
            self.group, self.expr = "composite", "x*(p0 + p1*tanh(p2*x + p3))"
        elif kind == "tanh":
            self.name = self.key = "tanh"
            self.group, self.expr = "exponential", "p0*tanh(p1*x + p2)"
        else:
            self.name = self.key = "gaussian"
            self.group, self.expr = "exponential", "p0*exp(-(p1*x + p2)**2)"

    def _g(self, t):
        return np.tanh(t) if self.kind == "tanh" else np.exp(-(t * t))

    def theta_grid(self, ctx):
        lo, hi = self.A_RANGE[self.kind]
        return _mesh(_log_grid(lo, hi, 16), np.linspace(-self.U0, self.U0, 17))

    def theta_bounds(self, ctx):
        lo, hi = self.A_RANGE[self.kind]
        return np.array([lo / 2, -2 * self.U0]), np.array([hi, 2 * self.U0])

    def columns_u(self, u, theta, ctx):
        g = self._g(theta[:, :1] * (u[None, :] - theta[:, 1:2]))
        if self.combo == "linear":
            return np.stack([np.broadcast_to(u[None, :], g.shape), g], axis=2)
        if self.combo == "silu":
            xs = (u + ctx.m / ctx.s)[None, :]  # x / s: the silu-like column is x*g
            return np.stack([np.broadcast_to(xs, g.shape), xs * g], axis=2)
        return g[..., None]

    def theta_to_x(self, theta, ctx):
        return np.array(_Affine2.to_x(theta[0], theta[1], ctx))

    def columns_x(self, x, tx):
        g = self._g(tx[0] * x + tx[1])
        if self.combo == "linear":
            return np.stack([x, g], axis=1)
        if self.combo == "silu":
            return np.stack([x, x * g], axis=1)
        return g[:, None]

    def params(self, tx, c):
        return tuple(float(v) for v in (*c, tx[0], tx[1]))

    def evaluate(self, x, p, xp=np):
        if self.combo == "linear":
            return p[0] * x + p[1] * xp.tanh(p[2] * x + p[3])
        if self.combo == "silu":
            return x * (p[0] + p[1] * xp.tanh(p[2] * x + p[3]))
        t = p[1] * x + p[2]
        return p[0] * (xp.tanh(t) if self.kind == "tanh" else xp.exp(-(t * t)))


class Rational(Family):
    """c/(u - P) with the pole P = gh + margin + e (sign +) or gl - margin - e (sign -), e > 0."""

    name = "rational"
    group = "rational"
    expr = "p0/(x + p1)"
    n_theta = 1
    E_RANGE = (1e-3, 1e3)

    def __init__(self, sign: int) -> None:
        self.sign = sign
        self.key = f"rational{'+' if sign > 0 else '-'}"

    def _pole(self, e, ctx: Context):
        return ctx.gh + POLE_MARGIN + e if self.sign > 0 else ctx.gl - POLE_MARGIN - e

    def theta_grid(self, ctx):
        return _log_grid(*self.E_RANGE, 48)[:, None]

    def theta_bounds(self, ctx):
        return np.array([self.E_RANGE[0] / 2]), np.array([self.E_RANGE[1]])

    def columns_u(self, u, theta, ctx):
        return (1.0 / (u[None, :] - self._pole(theta[:, :1], ctx)))[..., None]

    def theta_to_x(self, theta, ctx):
        return np.array([ctx.m + ctx.s * self._pole(theta[0], ctx)])

    def columns_x(self, x, tx):
        return (1.0 / (x - tx[0]))[:, None]

    def params(self, tx, c):
        return (float(c[0]), float(-tx[0]))

    def evaluate(self, x, p, xp=np):
        return p[0] / (x + p[1])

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
