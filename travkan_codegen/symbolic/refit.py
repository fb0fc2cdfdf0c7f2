"""Global refit: every continuous parameter of the Lite model jointly, in float64, to the full
model's logits (L-BFGS on the squared logit-margin error plus a light common-mode term),
accepted only when it helps.

Edge families stay fixed; spline-kept edges stay exact; pruned edges stay constants. The
result is kept only if, on held-out rows of the table, the margin RMS error drops, argmax
agreement does not fall, and every edge still passes its domain guards.
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from ..model.kan import b_spline_basis
from .families import FAMILIES
from .fit import remeasure
from .lite_model import Lite, symbolic_groups

FIT_ROWS = 8192
VAL_ROWS = 4096
MAX_ITER = 100
SEED = 1
COMMON_MODE = 0.01


def _onehot(jj: np.ndarray, n_out: int) -> torch.Tensor:
    m = torch.zeros(len(jj), n_out, dtype=torch.float64)
    m[torch.arange(len(jj)), torch.as_tensor(jj)] = 1.0
    return m


class _TorchLite:
    """The Lite forward in torch float64 with the symbolic parameters and biases as leaves."""

    def __init__(self, lite: Lite, z0: np.ndarray) -> None:
        self.lite = lite
        self.groups = []  # per layer: list of (name, ii, onehot, P leaf, fits)
        self.biases = []
        for layer in lite.layers:
            gs = []
            for name, (ii, jj, P) in symbolic_groups(layer).items():
                fits = [f for f in layer.fits if f.status == "symbolic" and f.family == name]
                gs.append((name, torch.as_tensor(ii), _onehot(jj, layer.out_dim),
                           torch.tensor(P, dtype=torch.float64, requires_grad=True), fits))
            self.groups.append(gs)
            self.biases.append(torch.tensor(layer.bias, dtype=torch.float64, requires_grad=True))
        l0 = lite.layers[0]
        self.const0 = np.zeros((z0.shape[0], l0.out_dim))
        for f in l0.fits:
            if f.status == "spline":
                self.const0[:, f.j] += l0.arrays.edges_from(f.i, z0[:, f.i])[:, f.j]
        l1 = lite.layers[1]
        sp = [f for f in l1.fits if f.status == "spline"]
        a = l1.arrays
        self.sp_i = torch.as_tensor([f.i for f in sp], dtype=torch.long)
        self.sp_grid = torch.as_tensor(a.grid[[f.i for f in sp]]) if sp else None
        self.sp_coef = torch.as_tensor(np.array([a.coef[f.i, f.j] for f in sp])) if sp else None
        self.sp_sb = torch.as_tensor(np.array([a.scale_base[f.i, f.j] * a.mask[f.i, f.j] for f in sp]))
        self.sp_ss = torch.as_tensor(np.array([a.scale_sp[f.i, f.j] * a.mask[f.i, f.j] for f in sp]))
        self.sp_onehot = _onehot(np.array([f.j for f in sp], dtype=int), l1.out_dim)
        self.k = a.k

    def leaves(self) -> list[torch.Tensor]:
        return [g[3] for gs in self.groups for g in gs] + self.biases

    def forward(self, z: torch.Tensor, const0: torch.Tensor) -> torch.Tensor:
        h = self._layer(0, z) + const0
        out = self._layer(1, h)
        if len(self.sp_i):
            hs = h[:, self.sp_i]
            spline = (b_spline_basis(hs, self.sp_grid, self.k) * self.sp_coef).sum(-1)
            out = out + (self.sp_sb * torch.nn.functional.silu(hs) + self.sp_ss * spline) @ self.sp_onehot
        return out

    def _layer(self, li: int, z: torch.Tensor) -> torch.Tensor:
        out = self.biases[li].expand(z.shape[0], -1)
        for name, ii, onehot, P, _ in self.groups[li]:
            vals = FAMILIES[name].evaluate(z[:, ii], [P[:, q] for q in range(P.shape[1])], xp=torch)
            out = out + vals @ onehot
        return out

    def write_back(self) -> None:
        for li, layer in enumerate(self.lite.layers):
            layer.bias = self.biases[li].detach().numpy().copy()
            for _, _, _, P, fits in self.groups[li]:
                for f, row in zip(fits, P.detach().numpy()):
                    f.params = tuple(float(v) for v in row)


def _scores(logits: np.ndarray, target: np.ndarray) -> dict[str, float]:
    dm = (logits[:, 1] - logits[:, 0]) - (target[:, 1] - target[:, 0])
    agree = np.mean(np.argmax(logits, 1) == np.argmax(target, 1))
    return {"margin_rms": float(np.sqrt(np.mean(dm * dm))), "agreement": float(agree)}


def refit(lite: Lite, z: np.ndarray, h: np.ndarray) -> dict:
    """Refit in place if it helps; returns what happened (for the report)."""
    full = lite.layers[1].arrays.forward(h)
    order = np.random.default_rng(SEED).permutation(z.shape[0])
    n_fit = min(FIT_ROWS, max(z.shape[0] // 2, 1))
    fit_rows, val_rows = np.sort(order[:n_fit]), np.sort(order[n_fit : n_fit + VAL_ROWS])
    if val_rows.size == 0:
        val_rows = fit_rows
    before = _scores(lite.forward_normalized(z[val_rows]), full[val_rows])
    saved = copy.deepcopy([(layer.bias, [f.params for f in layer.fits]) for layer in lite.layers])
    old_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model = _TorchLite(lite, z[fit_rows])
        zt = torch.as_tensor(z[fit_rows])
        c0 = torch.as_tensor(model.const0)
        target = torch.as_tensor(full[fit_rows])
        leaves = model.leaves()
        opt = torch.optim.LBFGS(leaves, lr=1.0, max_iter=MAX_ITER, history_size=20, line_search_fn="strong_wolfe",
                                tolerance_grad=1e-12, tolerance_change=1e-16)

        def closure() -> torch.Tensor:
            opt.zero_grad()
            d = model.forward(zt, c0) - target
            # the margin decides argmax and both AUCs; a light common-mode term pins the biases
            loss = torch.mean((d[:, 1] - d[:, 0]) ** 2) + COMMON_MODE * torch.mean((d[:, 1] + d[:, 0]) ** 2)
            loss.backward()
            return loss

        opt.step(closure)
        iters = int(opt.state[opt._params[0]].get("n_iter", 0))
        ok = all(torch.isfinite(p).all() for p in leaves)
        if ok:
            model.write_back()
    finally:
        torch.set_num_threads(old_threads)
    problem = None if ok else "non-finite parameters"
    if ok:
        problem = _remeasure_all(lite)
    after = _scores(lite.forward_normalized(z[val_rows]), full[val_rows]) if problem is None else before
    accepted = problem is None and after["margin_rms"] < before["margin_rms"] and after["agreement"] >= before["agreement"]
    if not accepted:
        for layer, (bias, params) in zip(lite.layers, saved):
            layer.bias = bias
            for f, p in zip(layer.fits, params):
                f.params = p
        _remeasure_all(lite)
    return {"accepted": bool(accepted), "iterations": iters, "rows_fit": int(fit_rows.size), "rows_val": int(val_rows.size),
            "before": before, "after": after, "rejected_because": problem or ("" if accepted else "no improvement")}


def _remeasure_all(lite: Lite) -> str | None:
    """Refresh every symbolic edge's fit_error; the first guard failure, or None."""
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
