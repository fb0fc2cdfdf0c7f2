"""Every way one edge can be written, each with its price: the ladder the constraint search climbs.

Rungs: pruned (its weighted mean goes to the bias), each primitive family (variable projection,
fit.py), coarse piecewise cubics on 2-8 quantile pieces and, last, a piecewise cubic on the trained
grid's own knots (near exact). Each rung has a parameter count, a C cost (families.CALL_COST) and
an error in logit-margin units (RMS of the sensitivity-weighted difference to the trained edge).

Choosing at a price ``lam`` minimises n_params + nu*cost + lam*err^2 per edge: the error an edge
may keep follows from its attribution -- an edge whose whole contribution a (the pruned rung's
error) is below 1/sqrt(lam) is pruned, a stronger edge must reach a relative error ~ 1/(a sqrt(lam)),
so the tolerance on an edge's own fit is inversely proportional to its attribution. ``nu`` makes the
cheaper C win when errors tie. Nonlinear families are refined lazily (``choose``), and piecewise
cubics are fitted only when their parameter count can compete.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import ppoly
from .families import Family, library
from .fit import Unit, context, finish, grid_residuals, refine

OPTIMISM = 3.0
TOP_REFINE = 2
PPOLY_PIECES = (2, 3, 4, 6, 8)
C_COST_WEIGHT = 0.05  # nu: one parameter is worth 20 multiply-adds of C


@dataclass
class Rung:
    kind: str                    # pruned | symbolic | ppoly
    key: str                     # family key, ppoly<P>, ppoly_knots, pruned
    n_params: int
    ops: int
    cost: float
    err: float                   # margin-weighted RMS error; a grid estimate until resolved
    resolved: bool
    family: Family | None = None
    theta0: np.ndarray | None = None
    params: tuple[float, ...] = ()
    const: float = 0.0
    rms: float = 0.0
    linf: float = 0.0
    fit: ppoly.PPolyFit | None = None
    breaks: np.ndarray | None = None
    rejected: str | None = None

    def score(self, lam: float, nu: float) -> float:
        err = self.err if self.resolved else self.err / OPTIMISM
        return self.n_params + nu * self.cost + lam * err * err


@dataclass
class EdgeLadder:
    """The rungs of edge (unit.layer, unit.i) -> unit.js[e]."""

    unit: Unit
    e: int
    contribution: float
    mass: float  # total margin weight of the samples (unresolved estimates scale with its root)
    rungs: list[Rung] = field(default_factory=list)
    reason: str = ""

    @property
    def layer(self) -> int:
        return self.unit.layer

    @property
    def i(self) -> int:
        return self.unit.i

    @property
    def j(self) -> int:
        return self.unit.js[self.e]

    def omega(self) -> np.ndarray:
        return self.unit.w * self.unit.sens2[:, self.e]

    def choose(self, lam: float, nu: float = C_COST_WEIGHT) -> Rung:
        """The cheapest rung at price lam, resolving first every candidate that could win: one whose
        parameters and C cost alone are below the best resolved score, and that either is among its
        tier's TOP_REFINE grid estimates (a coarse grid can be far off) or would win were its
        estimate OPTIMISM times better."""
        while True:
            best = min((r for r in self.rungs if r.resolved), key=lambda r: (r.score(lam, nu), r.n_params, r.cost))
            bound = best.score(lam, nu)
            leaders = self._tier_leaders()
            open_ = [r for r in self.rungs if not r.resolved and r.n_params + nu * r.cost < bound
                     and (id(r) in leaders or r.score(lam, nu) < bound)]
            if not open_:
                return best
            self._resolve(min(open_, key=lambda r: r.score(lam, nu)))

    def _tier_leaders(self) -> set[int]:
        by_tier: dict[int, list[Rung]] = {}
        for r in self.rungs:
            if r.kind == "symbolic" and r.family.n_theta:
                by_tier.setdefault(r.n_params, []).append(r)
        return {id(r) for rs in by_tier.values() for r in sorted(rs, key=lambda r: r.err)[:TOP_REFINE]}

    def _resolve(self, r: Rung) -> None:
        u = self.unit
        y, omega = u.y[:, self.e], self.omega()
        if r.kind == "ppoly":
            r.fit = ppoly.fit(u.x, y, u.w, omega, r.breaks)
            diff = ppoly.evaluate(r.fit.breaks, r.fit.pieces, u.x) - y
            r.err, r.rms, r.linf = _errors(diff, u.w, omega)
        else:
            ctx = context(u)
            t = refine(r.family, r.theta0, ctx.u(u.x), y, omega, ctx)
            cand = finish(r.family, r.family.theta_to_x(t, ctx), u.x, y, u.w, omega, u.glo, u.ghi)
            _take(r, cand)
        r.resolved = True

    def rescore(self) -> None:
        """Errors of the resolved rungs under the unit's current sensitivities (parameters kept,
        best constant re-centred); unresolved estimates scale with the new weight."""
        u = self.unit
        y, omega = u.y[:, self.e], self.omega()
        mass = float(omega.sum())
        ratio = np.sqrt(mass / self.mass) if self.mass > 0 else 1.0
        self.mass = mass
        for r in self.rungs:
            if not r.resolved:
                r.err *= ratio
            elif r.kind == "pruned":
                r.const = float(np.sum(omega * y) / mass) if mass > 0 else float(np.sum(u.w * y))
                r.err = float(np.sqrt(np.sum(omega * (y - r.const) ** 2)))
            elif r.rejected is None:
                if r.kind == "ppoly":
                    diff = ppoly.evaluate(r.fit.breaks, r.fit.pieces, u.x) - y
                else:
                    with np.errstate(all="ignore"):
                        diff = r.family.evaluate(u.x, r.params) - y
                    r.const = -float(np.sum(omega * diff) / mass) if mass > 0 else -float(np.sum(u.w * diff))
                    diff = diff + r.const
                r.err, r.rms, r.linf = _errors(diff, u.w, omega)
        self.contribution = self.rungs[0].err


def _errors(diff: np.ndarray, w: np.ndarray, omega: np.ndarray) -> tuple[float, float, float]:
    return (float(np.sqrt(np.sum(omega * diff * diff))), float(np.sqrt(np.sum(w * diff * diff))),
            float(np.max(np.abs(diff))))


def _take(r: Rung, cand) -> None:
    r.params, r.const, r.rms, r.linf = cand.params, cand.const, cand.rms, cand.linf
    r.rejected = cand.rejected
    r.err = np.inf if cand.rejected else cand.logit_rms


def _ppoly_rung(key: str, breaks: np.ndarray) -> Rung:
    n = breaks.size - 1
    return Rung("ppoly", key, breaks.size + 4 * n, ppoly.ops(n), ppoly.cost(n), 0.0, False, breaks=breaks)


def build_ladders(unit: Unit, grid: np.ndarray | None = None, families: list[Family] | None = None) -> list[EdgeLadder]:
    """The ladders of every edge leaving one input node; ``grid`` the trained knots of that input
    (for the near-exact rung). Grid estimates of every nonlinear family are one batched solve for
    all edges of the unit."""
    fams = [f for f in (families if families is not None else library()) if f.n_params > 0]
    x, w = unit.x, unit.w
    omegas = w[:, None] * unit.sens2
    mass = omegas.sum(axis=0)
    safe = np.where(mass > 0, mass, 1.0)
    means = np.where(mass > 0, (omegas * unit.y).sum(axis=0) / safe, (w[:, None] * unit.y).sum(axis=0))
    contrib = np.sqrt((omegas * (unit.y - means) ** 2).sum(axis=0))
    degenerate = not unit.hi - unit.lo > 1e-12 * max(1.0, abs(unit.lo), abs(unit.hi))
    ladders = []
    for e in range(unit.y.shape[1]):
        pruned = Rung("pruned", "pruned", 0, 0, 0.0, float(contrib[e]), True, const=float(means[e]))
        ladders.append(EdgeLadder(unit, e, float(contrib[e]), float(mass[e]), [pruned],
                                  "input constant on the training data" if degenerate else ""))
    if degenerate:
        return ladders
    ctx = context(unit)
    u = ctx.u(x)
    yc = unit.y - (w[:, None] * unit.y).sum(axis=0)
    sens_rms = np.sqrt(mass)
    breaks = [(f"ppoly{p}", ppoly.quantile_breaks(x, w, p, unit.lo, unit.hi)) for p in PPOLY_PIECES]
    if grid is not None:
        breaks.append(("ppoly_knots", ppoly.clean_breaks(grid, unit.lo, unit.hi)))
    seen = set()
    breaks = [(k, b) for k, b in breaks if not (b.size in seen or seen.add(b.size))]
    for fam in fams:
        if fam.n_theta:
            theta, res = grid_residuals(fam, u, w, yc, ctx)
            best = np.argmin(res, axis=0)
            est = np.sqrt(res[best, np.arange(yc.shape[1])]) * sens_rms
            for lad in ladders:
                lad.rungs.append(Rung("symbolic", fam.key, fam.n_params, fam.ops, fam.cost, float(est[lad.e]), False,
                                      family=fam, theta0=theta[best[lad.e]]))
        else:
            for lad in ladders:
                cand = finish(fam, fam.theta_to_x(np.zeros(0), ctx), x, unit.y[:, lad.e], w, omegas[:, lad.e],
                              unit.glo, unit.ghi)
                r = Rung("symbolic", fam.key, fam.n_params, fam.ops, fam.cost, 0.0, True, family=fam)
                _take(r, cand)
                lad.rungs.append(r)
    for lad in ladders:
        lad.rungs.extend(_ppoly_rung(k, b) for k, b in breaks)
    return ladders
