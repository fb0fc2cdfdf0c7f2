"""Per-edge fitting by variable projection, errors in logit-margin units.

The unit of work is one input node with all its outgoing edges: they share the sample points,
so every candidate's columns are built once and the coarse theta search is one batched normal-
equation solve for all edges (``grid_residuals``). A candidate worth refining is refined by
box-bounded Levenberg-Marquardt on theta, linear parameters solved inside (``refine``), then its
linear parameters are re-solved on all points and its emitted numbers guarded (``finish``).
Which candidate an edge takes is ladder.py's business.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .families import Context, Family

RIDGE = 1e-12
REFINE_POINTS = 256
CANCEL_MAX = 1e3  # reject members whose terms exceed the edge's magnitude this much (float32 cancellation)


@dataclass
class Unit:
    """All edges leaving one input node, sampled in float64.

    x [N] sample points, w [N] sampling weights (sum 1), y [N, E] edge values, sens2 [N, E]
    squared logit-margin sensitivity, js the E output indices; [lo, hi] the data domain and
    [glo, ghi] the guard interval, both in x units.
    """

    layer: int
    i: int
    x: np.ndarray
    w: np.ndarray
    y: np.ndarray
    sens2: np.ndarray
    js: list[int]
    lo: float
    hi: float
    glo: float
    ghi: float
    bins: Any = None  # sensitivity.Bins: how sens2 is averaged from rows (recomputed in context)


@dataclass
class Candidate:
    family: Family
    params: tuple[float, ...]
    const: float
    rms: float
    linf: float
    logit_rms: float
    rejected: str | None = None


@dataclass
class EdgeFit:
    """The decision for one edge. status: symbolic | ppoly | pruned."""

    layer: int
    i: int
    j: int
    status: str
    family: str = ""
    expr: str = ""
    params: tuple[float, ...] = ()
    const: float = 0.0
    rms: float = 0.0
    linf: float = 0.0
    logit_rms: float = 0.0
    contribution: float = 0.0
    reason: str = ""
    rejected: dict[str, str] = field(default_factory=dict)
    ppoly: Any = None  # ppoly.PPolyFit of a piecewise-cubic edge


def context(unit: Unit) -> Context:
    m, s = 0.5 * (unit.lo + unit.hi), 0.5 * (unit.hi - unit.lo)
    return Context(m, s, (unit.glo - m) / s, (unit.ghi - m) / s)


def _with_const(a: np.ndarray) -> np.ndarray:
    return np.concatenate([a, np.ones(a.shape[:-1] + (1,))], axis=-1)


def _lstsq(a: np.ndarray, y: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Weighted least squares with column equilibration (scale-free, SVD-based)."""
    r = np.sqrt(omega)
    aw = a * r[:, None]
    norm = np.linalg.norm(aw, axis=0)
    norm[norm == 0] = 1.0
    sol = np.linalg.lstsq(aw / norm, y * r, rcond=None)[0]
    return sol / norm


def grid_residuals(fam: Family, u: np.ndarray, w: np.ndarray, yc: np.ndarray, ctx: Context) -> tuple[np.ndarray, np.ndarray]:
    """Weighted residual energy of the best linear fit at every grid theta for every edge.

    yc [N, E] must be centred; returns (theta grid [T, n_theta], residual energy [T, E]).
    """
    theta = fam.theta_grid(ctx)
    a = _with_const(fam.columns_u(u, theta, ctx))  # [T, N, q]
    aw = a * w[None, :, None]
    gram = np.swapaxes(aw, 1, 2) @ a  # [T, q, q]
    rhs = np.swapaxes(aw, 1, 2) @ yc  # [T, q, E]
    q = gram.shape[1]
    scale = np.trace(gram, axis1=1, axis2=2)[:, None, None] / q
    sol = np.linalg.solve(gram + RIDGE * scale * np.eye(q), rhs)
    energy = (w[:, None] * yc * yc).sum(axis=0)
    return theta, np.maximum(energy[None, :] - (rhs * sol).sum(axis=1), 0.0)


def finish(fam: Family, tx: np.ndarray, x: np.ndarray, y: np.ndarray, w: np.ndarray, omega: np.ndarray, glo: float, ghi: float) -> Candidate:
    """Solve the linear parameters in x for fixed x-space theta, then measure and guard."""
    a = _with_const(fam.columns_x(x, tx))
    sol = _lstsq(a, y, omega)
    params = fam.params(tx, sol[:-1])
    const = float(sol[-1])
    with np.errstate(all="ignore"):
        diff = fam.evaluate(x, params) + const - y
    if not np.all(np.isfinite(diff)):
        return Candidate(fam, params, const, np.inf, np.inf, np.inf, "non-finite values on the samples")
    size = max(float(np.max(np.abs(y))), 1e-300)
    terms = max(float(np.max(np.abs(diff + y - const))), abs(const))
    cancel = f"terms {terms:.3g} cancel to values of size {size:.3g}" if terms > CANCEL_MAX * size else None
    return Candidate(
        fam,
        params,
        const,
        float(np.sqrt(np.sum(w * diff * diff))),
        float(np.max(np.abs(diff))),
        float(np.sqrt(np.sum(omega * diff * diff))),
        fam.guard(params, glo, ghi) or cancel,
    )


def refine(fam: Family, theta0: np.ndarray, u: np.ndarray, y: np.ndarray, omega: np.ndarray, ctx: Context) -> np.ndarray:
    """Variable projection: minimise the weighted residual over theta with c, d solved inside."""
    lo, hi = fam.theta_bounds(ctx)
    if u.size > 2 * REFINE_POINTS:  # theta from a thinned sample; finish() re-solves on all points
        step = u.size // REFINE_POINTS
        u, y, omega = u[::step], y[::step], omega[::step]
    r = np.sqrt(omega)
    scale = np.sqrt(np.sum(omega * (y - np.sum(omega * y) / max(np.sum(omega), 1e-300)) ** 2)) or 1.0
    yr = y * r / scale

    def resid(theta: np.ndarray) -> np.ndarray:
        # normal equations on equilibrated columns: q <= 4, and finish() re-solves by SVD
        a = _with_const(fam.columns_u(u, theta[None, :], ctx)[0]) * r[:, None]
        a = a / np.maximum(np.sqrt(np.einsum("nq,nq->q", a, a)), 1e-300)
        gram = a.T @ a
        c = np.linalg.solve(gram + RIDGE * np.eye(gram.shape[0]), a.T @ yr)
        return a @ c - yr

    return levenberg_marquardt(resid, np.clip(theta0, lo, hi), lo, hi)


def levenberg_marquardt(resid, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_iter: int = 40) -> np.ndarray:
    """Box-projected Levenberg-Marquardt for 1-2 parameters with forward-difference Jacobians.

    scipy's trust-region machinery costs ~20x more per step than the residual itself here.
    """
    r = resid(x)
    cost = float(r @ r)
    lam = 1e-3
    for _ in range(max_iter):
        h = 1e-7 * np.maximum(np.abs(x), 1e-3)
        h = np.where(x + h > hi, -h, h)
        jac = np.stack([(resid(x + h[q] * np.eye(x.size)[q]) - r) / h[q] for q in range(x.size)], axis=1)
        a, g = jac.T @ jac, jac.T @ r
        damp = np.diag(np.maximum(np.diag(a), 1e-300))
        while lam < 1e10:
            try:
                step = np.linalg.solve(a + lam * damp, -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            xn = np.clip(x + step, lo, hi)
            rn = resid(xn)
            cn = float(rn @ rn)
            if cn < cost:
                break
            lam *= 10.0
        else:
            return x
        done = cost - cn <= 1e-13 * cost or np.all(np.abs(xn - x) <= 1e-12 * (np.abs(x) + 1e-12))
        x, r, cost, lam = xn, rn, cn, max(lam / 10.0, 1e-12)
        if done or cost == 0.0:
            break
    return x


def fit_family(fam: Family, x: np.ndarray, y: np.ndarray, w: np.ndarray | None = None, omega: np.ndarray | None = None,
               guard: tuple[float, float] | None = None) -> Candidate:
    """Best member of one family for a single edge (grid, then refinement when it has theta)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    w = np.full(x.shape, 1.0 / x.size) if w is None else np.asarray(w, dtype=np.float64)
    omega = w if omega is None else omega
    lo, hi = float(x.min()), float(x.max())
    glo, ghi = guard if guard is not None else (lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
    unit = Unit(0, 0, x, w, y[:, None], (omega / w)[:, None], [0], lo, hi, glo, ghi)
    ctx = context(unit)
    u = ctx.u(x)
    if fam.n_theta == 0:
        return finish(fam, fam.theta_to_x(np.zeros(0), ctx), x, y, w, omega, glo, ghi)
    yc = y - np.sum(w * y)
    theta, res = grid_residuals(fam, u, w, yc[:, None], ctx)
    best = theta[int(np.argmin(res[:, 0]))]
    t = refine(fam, best, u, y, omega, ctx)
    return finish(fam, fam.theta_to_x(t, ctx), x, y, w, omega, glo, ghi)


def remeasure(fit: EdgeFit, unit: Unit, e: int, fam: Family) -> tuple[float, float, float, str | None]:
    """Errors of a symbolic edge against its spline after parameters moved (best constant
    re-centred), and its guard verdict: (rms, linf, logit_rms, rejection or None)."""
    omega = unit.w * unit.sens2[:, e]
    y = unit.y[:, e]
    with np.errstate(all="ignore"):
        diff = fam.evaluate(unit.x, fit.params) - y
    if not np.all(np.isfinite(diff)):
        return np.inf, np.inf, np.inf, "non-finite values on the samples"
    mass = omega.sum()
    diff = diff - (np.sum(omega * diff) / mass if mass > 0 else np.sum(unit.w * diff))
    size = max(float(np.max(np.abs(y))), 1e-300)
    terms = float(np.max(np.abs(diff + y)))
    cancel = f"terms {terms:.3g} cancel to values of size {size:.3g}" if terms > CANCEL_MAX * size else None
    return (float(np.sqrt(np.sum(unit.w * diff * diff))), float(np.max(np.abs(diff))),
            float(np.sqrt(np.sum(omega * diff * diff))), fam.guard(fit.params, unit.glo, unit.ghi) or cancel)
