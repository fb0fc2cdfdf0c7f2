"""The constraint search: the smallest Lite whose validation ROC AUC and balanced-accuracy drops
against the full model stay within the user's limits.

One knob, the error scale tau (price lam = 1/tau^2, ladder.py), walks the front from "everything
pruned" towards "everything near exact", halving tau at each step; the first passing point is then
bisected against the last failing one. Every point is built the same way:

1. each edge takes its cheapest rung at lam against the trained edge, with the full model's
   sensitivities (an isolated choice, but priced by its attribution);
2. joint refit of all numbers to the full model's margin on the fit rows (refit.py);
3. re-selection in context: first-layer sensitivities are recomputed from the Lite's own output
   edges (a hidden node whose output edge was pruned makes its inputs worthless), every edge
   chooses again, and the changed edges are refitted jointly again (at most ROUNDS times);
4. the Lite is judged as it will be exported: its own operating threshold is chosen on the
   validation rows by the rule ``train`` used (best balanced accuracy, or an untraversable recall),
   raised where needed so that on the probe cells (``probes.py``: cells outside the training
   domain, shifted tables) it says go where the parent says stop on at most ``max_unsafe`` percent;
   its ROC AUC and its balanced accuracy at that threshold (the default out-of-domain policy
   applied) are compared with the parent's at the parent's threshold -- on validation rows only,
   never on rows it was fitted on.

The result is the smallest passing point by (parameters, C cost); the report lists every point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from ..errors import InputError
from ..ir.manifest import DEFAULT_OOD
from ..ir.reference import traversable
from ..model.limits import F32_MAX
from ..model.metrics import balanced_accuracy, roc_auc
from ..model.threshold import choose_threshold
from .families import FAMILIES
from .fit import EdgeFit, Unit
from .ladder import C_COST_WEIGHT, EdgeLadder, Rung
from .lite_model import Lite, LiteLayer, edge_values, n_params
from .probes import Probes
from .refit import refit
from .sensitivity import recompute, slope

ROUNDS = 2
STEP = 2.0
BISECT = 2
MAX_POINTS = 40


@dataclass(frozen=True)
class Constraint:
    max_auc_drop: float = 0.5     # ROC AUC points
    max_balacc_drop: float = 1.0  # balanced-accuracy points, each model at its own threshold
    max_params: int | None = None
    max_unsafe: float = 1.0       # percent of probe cells where the Lite says go and the parent stop

    def excess(self, p: "Point") -> float:
        """How far a point misses the limits, in points (0 when it meets them)."""
        return max(p.auc_drop - self.max_auc_drop, p.balacc_drop - self.max_balacc_drop,
                   p.unsafe - self.max_unsafe, 0.0)

    def meets(self, p: "Point") -> bool:
        return self.excess(p) == 0.0 and (self.max_params is None or p.params <= self.max_params)


@dataclass
class Point:
    tau: float
    params: int
    ops: int
    cost: float
    symbolic_edges: int
    ppoly_edges: int
    pruned_edges: int
    auc_drop: float
    balacc_drop: float
    threshold: float = 0.0          # the Lite's own operating threshold on its margin
    threshold_raised: bool = False  # above the validation rule's, for the probes' bound
    unsafe: float = 0.0             # percent of probe cells: Lite go, parent stop
    meets: bool = False
    lite: Lite | None = field(default=None, repr=False)

    def row(self) -> dict:
        return {"tau": self.tau, "params": self.params, "c_ops": self.ops, "c_cost": self.cost,
                "symbolic_edges": self.symbolic_edges, "spline_edges": self.ppoly_edges,
                "pruned_edges": self.pruned_edges, "val_roc_auc_drop": self.auc_drop,
                "val_balanced_accuracy_drop": self.balacc_drop, "threshold": self.threshold,
                "threshold_raised": self.threshold_raised, "probe_unsafe_percent": self.unsafe, "meets": self.meets}


@dataclass
class Rows:
    """Normalised inputs z, the full model's margin and the row weights of a set of rows."""

    z: np.ndarray
    margin: np.ndarray
    rho: np.ndarray
    y: np.ndarray | None = None


@dataclass(frozen=True)
class Decision:
    """How the Lite will decide, to judge it as exported: the parent's threshold, the rule its own
    is chosen by (``operating_point``: None for best balanced accuracy), the validation rows'
    out-of-domain flags, the probes and their bound (percent), and the out-of-domain policy."""

    parent_threshold: float
    operating_point: float | None
    val_flags: np.ndarray
    probes: Probes
    max_unsafe: float
    ood: str = DEFAULT_OOD


class Search:
    """Builds and judges Lites on the front; ``masked`` are edges the model itself masks."""

    def __init__(self, template: Lite, ladders: list[EdgeLadder], masked: list[EdgeFit], fit: Rows, sample: Rows,
                 h_sample: np.ndarray, val: Rows, decision: Decision, nu: float = C_COST_WEIGHT,
                 progress: Callable[[Point], None] | None = None, device: torch.device | None = None) -> None:
        self.template, self.ladders, self.masked = template, ladders, masked
        self.device = device  # where the joint refits run (refit.py); None: the CPU
        self.fit, self.sample, self.h_sample, self.val, self.nu = fit, sample, h_sample, val, nu
        self.decision, self.progress = decision, progress
        self.full_auc = 100.0 * roc_auc(val.y, val.margin)
        self.full_balacc = 100.0 * balanced_accuracy(val.y, val.margin > decision.parent_threshold)
        self.units: list[Unit] = list(template.units.values())
        self.sens_full = {id(u): u.sens2.copy() for u in self.units}
        self.points: list[Point] = []

    # -- one point --------------------------------------------------------------------------
    def build(self, tau: float) -> Lite:
        lam = 1.0 / (tau * tau)
        for u in self.units:
            u.sens2 = self.sens_full[id(u)].copy()
        for lad in self.ladders:
            lad.rescore()
        chosen = {id(lad): lad.choose(lam, self.nu) for lad in self.ladders}
        lite = self._lite(chosen)
        info = {"rounds": [refit(lite, self.fit.z, self.fit.margin, self.fit.rho, self.device)]}
        for _ in range(ROUNDS):
            recompute(self.units, self._output_slope(lite), self.sample.rho)
            changed = {}
            for lad in self.ladders:
                if lad.layer != 0:
                    continue
                lad.rescore()
                rung = lad.choose(lam, self.nu)
                if rung is not chosen[id(lad)]:
                    changed[id(lad)] = rung
            if not changed:
                break
            chosen.update(changed)
            self._replace(lite, changed)
            info["rounds"].append(refit(lite, self.fit.z, self.fit.margin, self.fit.rho, self.device))
        info["reselected"] = len(info["rounds"]) - 1
        lite.refit_info = info
        return lite

    def _lite(self, chosen: dict[int, Rung]) -> Lite:
        t = self.template
        layers = [LiteLayer(layer.in_dim, layer.out_dim, np.zeros(layer.out_dim)) for layer in t.layers]
        fits = [_edge_fit(lad, chosen[id(lad)]) for lad in self.ladders] + list(self.masked)
        for f in fits:
            layers[f.layer].bias[f.j] += f.const
        for li, layer in enumerate(layers):
            layer.fits = sorted((f for f in fits if f.layer == li), key=lambda f: (f.j, f.i))
        return Lite(layers, t.normalization, t.bounds, t.units)

    def _replace(self, lite: Lite, changed: dict[int, Rung]) -> None:
        """Swap the changed edges' decisions, moving constants between the edge and the bias."""
        by_key = {(lad.layer, lad.i, lad.j): lad for lad in self.ladders if id(lad) in changed}
        for layer in lite.layers:
            for n, f in enumerate(layer.fits):
                lad = by_key.get((f.layer, f.i, f.j))
                if lad is not None:
                    new = _edge_fit(lad, changed[id(lad)])
                    layer.bias[f.j] += new.const - f.const
                    layer.fits[n] = new

    def _output_slope(self, lite: Lite) -> np.ndarray:
        """g_j'(h_j) of the Lite's output edges at the sampled rows' (full-model) hidden values."""
        out_layer, bounds = lite.layers[-1], lite.bounds[-1]
        by_input = {f.i: f for f in out_layer.fits}
        return slope(lambda j, x: edge_values(by_input[j], bounds, x), self.h_sample)

    def judge(self, tau: float, lite: Lite) -> Point:
        d = self.decision
        mv = lite.margin_normalized(self.val.z)
        probe_margin = lite.margin_normalized(d.probes.z)
        t, raised = self.lite_threshold(mv, probe_margin)
        auc = 100.0 * roc_auc(self.val.y, mv)
        bal = 100.0 * balanced_accuracy(self.val.y, traversable(mv, d.val_flags, t, d.ood))
        unsafe = 100.0 * float(d.probes.unsafe(probe_margin, t, d.parent_threshold, d.ood).mean())
        fits = [f for layer in lite.layers for f in layer.fits]
        live = [f for f in fits if f.status != "pruned"]
        p = Point(tau, n_params(lite)["total"], sum(_ops(f) for f in live) + sum(1 for la in lite.layers for b in la.bias),
                  float(sum(_cost(f) for f in live)), sum(f.status == "symbolic" for f in fits),
                  sum(f.status == "ppoly" for f in fits), sum(f.status == "pruned" for f in fits),
                  self.full_auc - auc, self.full_balacc - bal, t, raised, unsafe, lite=lite)
        return p

    def lite_threshold(self, val_margin: np.ndarray, probe_margin: np.ndarray) -> tuple[float, bool]:
        """(threshold, raised): the validation rule's threshold, or the lowest float32 above it at
        which at most max_unsafe percent of the probe cells are Lite-go-parent-stop. A Lite no
        threshold of the rule exists for (it calls too few cells traversable) gets the float32
        maximum: it never says go, and fails on balanced accuracy."""
        d = self.decision
        try:
            t = choose_threshold(self.val.y, val_margin, d.operating_point, "validation").threshold
        except InputError:
            return float(np.float32(F32_MAX)), False
        risky = np.sort(probe_margin[d.probes.unsafe(probe_margin, -np.inf, d.parent_threshold, d.ood)])[::-1]
        allowed = int(math.floor(d.max_unsafe / 100.0 * probe_margin.size))
        if risky.size <= allowed or risky[allowed] <= t:
            return t, False
        raised = np.float32(risky[allowed])
        if raised < risky[allowed]:  # the float32 just above, so that "margin > t" leaves that cell out
            raised = np.nextafter(raised, np.float32(np.inf))
        return float(raised), True

    def point(self, tau: float, constraint: Constraint | None) -> Point:
        p = self.judge(tau, self.build(tau))
        p.meets = constraint.meets(p) if constraint is not None else False
        self.points.append(p)
        if self.progress:
            self.progress(p)
        return p

    # -- the walk -----------------------------------------------------------------------------
    def run(self, constraint: Constraint) -> tuple[Point, bool]:
        """(chosen point, whether it meets the constraint); the closest one when none does."""
        tau = max(lad.contribution for lad in self.ladders) if self.ladders else 1.0
        tau = max(tau, 1e-12)
        failing: float | None = None
        passing: float | None = None
        for _ in range(MAX_POINTS):
            p = self.point(tau, constraint)
            if p.meets:
                passing = tau
                break
            over_params = constraint.max_params is not None and p.params > constraint.max_params
            if over_params or self._exhausted(tau):
                break
            failing = tau
            tau /= STEP
        if passing is not None and failing is not None:
            lo, hi = passing, failing  # tau: lo passes, hi fails
            for _ in range(BISECT):
                mid = math.sqrt(lo * hi)
                if self.point(mid, constraint).meets:
                    lo = mid
                else:
                    hi = mid
        winners = [p for p in self.points if p.meets]
        if winners:
            return min(winners, key=lambda p: (p.params, p.cost, -p.tau)), True
        return self.closest(constraint), False

    def _exhausted(self, tau: float) -> bool:
        """Below every edge's finest error nothing changes any more."""
        finest = [min(r.err for r in lad.rungs if r.resolved) for lad in self.ladders]
        return tau < 1e-6 * max(lad.contribution for lad in self.ladders) or (
            len(self.points) >= 2 and self.points[-1].params == self.points[-2].params and tau < 0.01 * min(
                [f for f in finest if f > 0] or [tau]))

    def closest(self, constraint: Constraint) -> Point:
        within = [p for p in self.points if constraint.max_params is None or p.params <= constraint.max_params]
        pool = within or self.points
        return min(pool, key=lambda p: (constraint.excess(p), p.params, p.cost))


def _edge_fit(lad: EdgeLadder, r: Rung) -> EdgeFit:
    base = dict(contribution=lad.contribution, rms=r.rms, linf=r.linf, logit_rms=r.err)
    if r.kind == "pruned":
        why = lad.reason or f"attribution {lad.contribution:.3g} below its price"
        return EdgeFit(lad.layer, lad.i, lad.j, "pruned", "constant", "0", (), r.const, reason=why,
                       contribution=lad.contribution, logit_rms=r.err)
    if r.kind == "ppoly":
        return EdgeFit(lad.layer, lad.i, lad.j, "ppoly", r.key, "", (), 0.0, ppoly=r.fit, **base)
    return EdgeFit(lad.layer, lad.i, lad.j, "symbolic", r.family.name, r.family.expr, r.params, r.const, **base)


def _ops(f: EdgeFit) -> int:
    return FAMILIES[f.family].ops if f.status == "symbolic" else f.ppoly.ops


def _cost(f: EdgeFit) -> float:
    return FAMILIES[f.family].cost if f.status == "symbolic" else f.ppoly.cost
