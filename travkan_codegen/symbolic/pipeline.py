"""The TravKAN-Lite pipeline: trained model + training table -> "lite" IR manifest.

Steps: float64 layer inputs of the table; per-input sample sets with margin sensitivities;
per-edge fits (process pool over input nodes); constants folded into the biases; global
float64 refit; report (family counts, parameters, operation counts, Lite-vs-full metrics).
Same model + table + options -> identical manifest bytes: every choice is deterministic and
the report holds no timings.
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable

import numpy as np
import torch

from ..data.table import FeatureTable, check_feature_names
from ..errors import InputError
from ..evaluation.metrics import MetricError, average_precision, roc_auc
from ..ir.lowering import generator, lowered_edge, lowered_grids, model_info
from ..ir.manifest import IR, Layer, PrunedEdge, SymbolicEdge
from .assemble import count_ops
from .fit import EdgeFit, Unit, fit_unit
from .lite_model import Lite, LiteLayer, n_params
from .model_arrays import LayerArrays, model_arrays
from .refit import refit
from .sensitivity import build_units

MIN_ROWS = 50
MAX_SAMPLE_ROWS = 20000
DEFAULT_BUDGET = 0.3
SEED = 0


# -- inputs ------------------------------------------------------------------------------------
def check_table(model, table: FeatureTable, where: str) -> None:
    """The model's feature set, and finite values (an in-memory table skips load_table's check)."""
    check_feature_names(model.feature_names, table.feature_names, where)
    if not np.isfinite(table.X).all():
        raise InputError(f"{where}: X contains NaN or Inf")


def _hidden(l0: LayerArrays, z: np.ndarray, chunk: int = 8192) -> np.ndarray:
    return np.concatenate([l0.forward(z[s : s + chunk]) for s in range(0, z.shape[0], chunk)])


# -- fitting -----------------------------------------------------------------------------------
def _fit_one(args: tuple[Unit, float]) -> list[EdgeFit]:
    return fit_unit(*args)


def fit_units(units: list[Unit], tol: float, jobs: int = 1, progress: Callable[[int], None] | None = None) -> list[EdgeFit]:
    """Fit every unit; results come back in unit order whatever the number of workers."""
    fits: list[EdgeFit] = []
    if jobs <= 1:
        for unit in units:
            fits.extend(fit_unit(unit, tol))
            if progress:
                progress(len(unit.js))
        return fits
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=_single_thread) as pool:
        for unit, res in zip(units, pool.map(_fit_one, [(u, tol) for u in units])):
            fits.extend(res)
            if progress:
                progress(len(unit.js))
    return fits


def _single_thread() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["OPENBLAS_NUM_THREADS"] = "1"


def _masked(fits: list[EdgeFit], layers: list[LayerArrays]) -> list[EdgeFit]:
    """An edge masked in the model is exactly 0: listed as pruned, never silently absent."""
    out = []
    for f in fits:
        if layers[f.layer].mask[f.i, f.j] == 0.0:
            f = EdgeFit(f.layer, f.i, f.j, "pruned", "constant", "0", (), 0.0, reason="masked in the model")
        out.append(f)
    return out


def extract(model, table: FeatureTable, where: str = "--data", budget: float = DEFAULT_BUDGET, jobs: int = 1,
            progress: Callable[[int], None] | None = None, refit_global: bool = True) -> Lite:
    """Fit every edge of a [d, hidden, 2] TravKAN on the table's real input ranges."""
    check_table(model, table, where)
    if len(table) < MIN_ROWS:
        raise InputError(f"{where}: {len(table)} rows are too few to cover the edge domains (need >= {MIN_ROWS})")
    layers, norm = model_arrays(model)
    if len(layers) != 2 or layers[1].coef.shape[1] != 2:
        raise InputError(f"{where}: symbolic extraction needs a [d, hidden, 2] TravKAN")
    lite = Lite([LiteLayer(a, np.zeros(a.coef.shape[1])) for a in layers], norm)
    z = lite.normalize(table.X)
    h = _hidden(layers[0], z)
    if not np.isfinite(h).all():
        raise InputError(f"{where}: the model produces non-finite hidden values on this table")
    rows = _sample_rows(len(table))
    units = build_units(layers, z[rows], h[rows], (z.min(0), z.max(0)), (h.min(0), h.max(0)), norm.clip)
    for u in units:
        if not (np.isfinite(u.y).all() and np.isfinite(u.sens2).all()):
            raise InputError(f"{where}: non-finite edge samples on layer {u.layer} input {u.i}")
    n_edges = sum(len(u.js) for u in units)
    tol = budget / np.sqrt(n_edges)
    fits = _masked(fit_units(units, tol, jobs, progress), layers)
    for f in fits:
        lite.layers[f.layer].bias[f.j] += f.const
    for li, layer in enumerate(lite.layers):
        layer.fits = sorted((f for f in fits if f.layer == li), key=lambda f: (f.j, f.i))
    lite.tol = tol
    lite.units = {(u.layer, u.i): u for u in units}
    if refit_global:
        lite.refit_info = refit(lite, z, h)
    return lite


def _sample_rows(n: int) -> np.ndarray:
    if n <= MAX_SAMPLE_ROWS:
        return np.arange(n)
    return np.sort(np.random.default_rng(SEED).choice(n, MAX_SAMPLE_ROWS, replace=False))


# -- the IR ------------------------------------------------------------------------------------
def to_ir(lite: Lite, model, report: dict) -> IR:
    layers = []
    for layer in lite.layers:
        edges = []
        for f in layer.fits:
            if f.status == "symbolic":
                params = {f"p{n}": float(v) for n, v in enumerate(f.params)}
                edges.append(SymbolicEdge(f.i, f.j, f.family, f.expr, params, _domain(lite, f),
                                          {"rms": f.rms, "linf": f.linf, "logit_rms": f.logit_rms}))
            elif f.status == "pruned":
                edges.append(PrunedEdge(f.i, f.j, f.reason, float(f.contribution)))
            else:
                a = layer.arrays
                edges.append(lowered_edge(f.i, f.j, a.coef, a.scale_base, a.scale_sp, a.mask))
        layers.append(Layer(layer.in_dim, layer.out_dim, lowered_grids(layer.arrays.grid),
                            tuple(float(b) for b in layer.bias), tuple(edges)))
    widths = [layers[0].in_dim] + [la.out_dim for la in layers]
    return IR("lite", generator(), model_info(model, widths, lite.layers[0].arrays.k), lite.normalization,
              tuple(layers), report)


def _domain(lite: Lite, f: EdgeFit) -> tuple[float, float]:
    unit = lite.units[(f.layer, f.i)]
    return float(unit.lo), float(unit.hi)


# -- report --------------------------------------------------------------------------------------
def compare(lite_logits: np.ndarray, full_logits: np.ndarray, y: np.ndarray) -> dict:
    """Lite vs full on the same cells: argmax agreement, ROC/PR AUC of both and the drops (points)."""
    ml = lite_logits[:, 1] - lite_logits[:, 0]
    mf = full_logits[:, 1] - full_logits[:, 0]
    out: dict = {"rows": int(y.size), "agreement": float(np.mean(np.argmax(lite_logits, 1) == np.argmax(full_logits, 1))),
                 "margin_rms_error": float(np.sqrt(np.mean((ml - mf) ** 2))),
                 "margin_max_error": float(np.max(np.abs(ml - mf)))}
    try:
        for key, fn in (("roc_auc", roc_auc), ("pr_auc", average_precision)):
            full, lt = fn(y, mf), fn(y, ml)
            out[key] = {"full": float(full), "lite": float(lt), "drop_points": float(100 * (full - lt))}
    except MetricError as exc:
        out["auc_undefined"] = str(exc)
    return out


def full_logits(model, X: np.ndarray) -> np.ndarray:
    """The trained model's float64 logits (a copy: the caller's model keeps its dtype)."""
    ref = copy.deepcopy(model).double().eval()
    with torch.no_grad():
        return ref(torch.as_tensor(np.asarray(X, dtype=np.float64))).numpy()


def build_report(lite: Lite, budget: float, comparison: dict, ops: dict) -> dict:
    fits = [f for layer in lite.layers for f in layer.fits]
    families: dict[str, int] = {}
    for f in fits:
        key = f.family if f.status == "symbolic" else f.status
        families[key] = families.get(key, 0) + 1
    return {
        "budget": {"margin_rms": float(budget), "per_edge_logit_rms": float(lite.tol), "n_edges": len(fits),
                   "error_unit": "logit margin (logit1 - logit0), sensitivity-weighted"},
        "formula_inputs": "normalised features z_i = clamp((x_i - mean_i)/std_i, -clip, clip)",
        "families": dict(sorted(families.items())),
        "n_params": n_params(lite),
        "ops": ops,
        "pruned": [{"layer": f.layer, "i": f.i, "j": f.j, "reason": f.reason, "contribution": float(f.contribution)}
                   for f in fits if f.status == "pruned"],
        "spline_kept": [{"layer": f.layer, "i": f.i, "j": f.j, "reason": f.reason, "contribution": float(f.contribution)}
                        for f in fits if f.status == "spline"],
        "refit": lite.refit_info,
        "lite_vs_full": comparison,
    }


def run_pipeline(model, table: FeatureTable, where: str, budget: float, jobs: int = 1, test: FeatureTable | None = None,
                 progress: Callable[[int], None] | None = None) -> IR:
    """extract -> IR with the full report (ops counted on the manifest itself)."""
    lite = extract(model, table, where, budget, jobs, progress)
    evaluation = test if test is not None else table
    comparison = compare(lite.logits(evaluation.X), full_logits(model, evaluation.X), evaluation.y)
    comparison["split"] = "--test" if test is not None else "--data"
    bare = to_ir(lite, model, {})
    cse = count_ops(bare)
    ops = {"sympy_cse": cse.sympy_ops, "casadi_cse": cse.casadi_ops, "casadi_instructions": cse.casadi_instructions,
           "sympy_no_cse": cse.sympy_ops_no_cse, "kept": cse.best,
           "note": "kept spline edges counted in their piecewise-cubic form; normalisation not counted"}
    return to_ir(lite, model, build_report(lite, budget, comparison, ops))
