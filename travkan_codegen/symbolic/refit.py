"""Joint refit: every continuous parameter of the Lite at once, in float64 torch, to the full
model's margin (L-BFGS on the row-weighted squared margin error, sensitivity.row_weights).

Families and breakpoints stay fixed; piecewise cubics move through their B-spline coefficients
(so they stay C2); pruned edges stay constants in the bias. If the new numbers break a domain guard
(an exp argument over 80, a pole inside its guard interval), the step is shortened towards the old
numbers until every guard holds (or undone).
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from .families import FAMILIES
from .fit import remeasure
from .lite_model import Lite, kept_tails, symbolic_groups
from .ppoly import conversion

MAX_ITER = 50
BACKTRACK = (1.0, 0.5, 0.25, 0.125, 0.0)


def _onehot(jj, n_out: int, device: torch.device) -> torch.Tensor:
    m = torch.zeros(len(jj), n_out, dtype=torch.float64, device=device)
    m[torch.arange(len(jj), device=device), torch.as_tensor(np.asarray(jj, dtype=np.int64), device=device)] = 1.0
    return m


class _PPolyGroup:
    """A layer's piecewise cubics padded to [n, P_max]: pieces = M @ spline coefficients."""

    def __init__(self, fits, n_out: int, device: torch.device) -> None:
        self.fits = fits
        width = max(f.ppoly.n_pieces for f in fits)
        n_coef = width + 3
        self.ii = torch.as_tensor([f.i for f in fits], device=device)
        self.onehot = _onehot([f.j for f in fits], n_out, device)
        conv = np.zeros((len(fits), width, 4, n_coef))
        coef = np.zeros((len(fits), n_coef))
        inner = np.full((len(fits), max(width - 1, 1)), np.inf)
        start = np.zeros((len(fits), width))
        for e, f in enumerate(fits):
            b, p = f.ppoly.breaks, f.ppoly.n_pieces
            conv[e, :p, :, :p + 3] = conversion(b)
            coef[e, :p + 3] = f.ppoly.spline
            inner[e, :p - 1] = b[1:-1]
            start[e, :p] = b[:-1]
        self.conv, self.inner, self.start = (torch.as_tensor(a, device=device) for a in (conv, inner, start))
        self.lo = torch.as_tensor([f.ppoly.breaks[0] for f in fits], dtype=torch.float64, device=device)
        self.hi = torch.as_tensor([f.ppoly.breaks[-1] for f in fits], dtype=torch.float64, device=device)
        self.coef = torch.tensor(coef, device=device, requires_grad=True)

    def __call__(self, c: torch.Tensor) -> torch.Tensor:
        x = torch.clamp(c[:, self.ii], self.lo, self.hi)
        m = (x[:, :, None] >= self.inner[None]).sum(dim=2)
        rows = torch.arange(len(self.fits), device=x.device)[None, :]
        u = x - self.start[rows, m]
        pieces = torch.einsum("nwqk,nk->nwq", self.conv, self.coef)[rows, m]  # [B, n, 4]
        acc = pieces[:, :, 3]
        for q in (2, 1, 0):
            acc = acc * u + pieces[:, :, q]
        return acc @ self.onehot

    def numbers(self) -> list[np.ndarray]:
        c = self.coef.detach().cpu().numpy()
        return [c[e, :f.ppoly.n_pieces + 3].copy() for e, f in enumerate(self.fits)]


class _TorchLite:
    """The Lite forward in torch float64 with every parameter a leaf, on ``device``."""

    def __init__(self, lite: Lite, device: torch.device) -> None:
        self.lite = lite
        self.groups = []  # per layer: list of (name, ii, onehot, P leaf, fits)
        self.ppoly = []
        self.biases = []
        # per layer: the fitted input ranges and the kept edges' tails (constants: the refit moves neither)
        self.bounds = [tuple(torch.as_tensor(a, device=device) for a in (b.lo, b.hi, kept_tails(layer, b)))
                       for layer, b in zip(lite.layers, lite.bounds)]
        for layer in lite.layers:
            gs = []
            for name, (ii, jj, P) in symbolic_groups(layer).items():
                fits = [f for f in layer.fits if f.status == "symbolic" and f.family == name]
                gs.append((name, torch.as_tensor(ii, device=device), _onehot(jj, layer.out_dim, device),
                           torch.tensor(P, dtype=torch.float64, device=device, requires_grad=True), fits))
            self.groups.append(gs)
            pp = [f for f in layer.fits if f.status == "ppoly"]
            self.ppoly.append(_PPolyGroup(pp, layer.out_dim, device) if pp else None)
            self.biases.append(torch.tensor(layer.bias, dtype=torch.float64, device=device, requires_grad=True))

    def leaves(self) -> list[torch.Tensor]:
        return ([g[3] for gs in self.groups for g in gs] + [p.coef for p in self.ppoly if p is not None]
                + self.biases)

    def margin(self, z: torch.Tensor) -> torch.Tensor:
        v = z
        for li in range(len(self.biases)):
            lo, hi, tails = self.bounds[li]
            c = torch.clamp(v, lo, hi)
            beyond = torch.where(v == c, torch.zeros_like(v), torch.nn.functional.silu(v) - torch.nn.functional.silu(c))
            out = self.biases[li].expand(v.shape[0], -1) + beyond @ tails
            for name, ii, onehot, P, _ in self.groups[li]:
                vals = FAMILIES[name].evaluate(c[:, ii], [P[:, q] for q in range(P.shape[1])], xp=torch)
                out = out + vals @ onehot
            if self.ppoly[li] is not None:
                out = out + self.ppoly[li](c)
            v = out
        return v[:, 0]


def _numbers(lite: Lite) -> list:
    return copy.deepcopy([(layer.bias, [(f.params, f.ppoly) for f in layer.fits]) for layer in lite.layers])


def _restore(lite: Lite, saved: list) -> None:
    for layer, (bias, numbers) in zip(lite.layers, saved):
        layer.bias = bias
        for f, (params, pp) in zip(layer.fits, numbers):
            f.params, f.ppoly = params, pp


def _blend(lite: Lite, old: list, new: list, t: float) -> None:
    """Numbers old + t (new - old), for every leaf."""
    for layer, (b0, n0), (b1, n1) in zip(lite.layers, old, new):
        layer.bias = b0 + t * (b1 - b0)
        for f, (p0, q0), (p1, q1) in zip(layer.fits, n0, n1):
            if f.status == "symbolic":
                f.params = tuple(float(a + t * (b - a)) for a, b in zip(p0, p1))
            elif f.status == "ppoly":
                f.ppoly = q0.with_spline(q0.spline + t * (q1.spline - q0.spline))


def refit(lite: Lite, z: np.ndarray, target: np.ndarray, rho: np.ndarray, device: torch.device | None = None) -> dict:
    """Refit in place on normalised rows z [n, d] to the full margin target [n] with row weights rho,
    on ``device`` (default the CPU, one thread)."""
    device = device or torch.device("cpu")
    w = rho / rho.sum()
    before = float(np.sum(w * (lite.margin_normalized(z) - target) ** 2))
    old = _numbers(lite)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = _TorchLite(lite, device)
        leaves = model.leaves()
        zt, tt, wt = (torch.as_tensor(a, device=device) for a in (z, target, w))
        opt = torch.optim.LBFGS(leaves, lr=1.0, max_iter=MAX_ITER, history_size=20, line_search_fn="strong_wolfe",
                                tolerance_grad=1e-12, tolerance_change=1e-14)

        def closure() -> torch.Tensor:
            opt.zero_grad()
            loss = torch.sum(wt * (model.margin(zt) - tt) ** 2)
            loss.backward()
            return loss

        opt.step(closure)
        iters = int(opt.state[opt._params[0]].get("n_iter", 0))
        finite = all(bool(torch.isfinite(p).all()) for p in leaves)
        if finite:
            _write_back(model)
    finally:
        torch.set_num_threads(threads)
    new = _numbers(lite)
    step, problem = 0.0, "non-finite parameters"
    if finite:
        for t in BACKTRACK:
            if t == 1.0:
                _restore(lite, new)
            else:
                _blend(lite, old, new, t)
            problem = _remeasure_all(lite)
            if problem is None:
                step = t
                break
    if step == 0.0:
        _restore(lite, old)
        _remeasure_all(lite)
    after = float(np.sum(w * (lite.margin_normalized(z) - target) ** 2))
    if after > before:  # a shortened step may not help
        _restore(lite, old)
        _remeasure_all(lite)
        after, step = before, 0.0
    return {"iterations": iters, "rows": int(z.shape[0]), "step": step, "loss_before": before, "loss_after": after,
            "guard": problem or ""}


def _write_back(model: _TorchLite) -> None:
    for li, layer in enumerate(model.lite.layers):
        layer.bias = model.biases[li].detach().cpu().numpy().copy()
        for _, _, _, P, fits in model.groups[li]:
            for f, row in zip(fits, P.detach().cpu().numpy()):
                f.params = tuple(float(v) for v in row)
        group = model.ppoly[li]
        if group is not None:
            for f, c in zip(group.fits, group.numbers()):
                f.ppoly = f.ppoly.with_spline(c)


def _remeasure_all(lite: Lite) -> str | None:
    """Refresh every symbolic edge's fit errors; the first guard failure, or None."""
    problem = None
    for layer in lite.layers:
        for f in layer.fits:
            if f.status != "symbolic":
                continue
            unit = lite.units[(f.layer, f.i)]
            f.rms, f.linf, f.logit_rms, why = remeasure(f, unit, unit.js.index(f.j), FAMILIES[f.family])
            if why and problem is None:
                problem = f"edge ({f.layer}: {f.i}->{f.j}) {why}"
    return problem
