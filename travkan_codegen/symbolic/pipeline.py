"""The TravKAN-Lite pipeline: trained model + training table (+ validation table) -> "lite" IR manifest.

Steps: the output layer in margin form (one edge g_j = phi_j1 - phi_j0 per hidden node); float64
layer inputs of the table; per-input sample sets with margin sensitivities and row weights; every
edge's ladder of rungs (ladder.py); the constraint search (search.py) on validation rows -- the
``val`` table, or whole frames of ``data`` held out, never rows the Lite is fitted on; the chosen Lite
written in margin form with its report (the front walked, the chosen point, the ``test`` figures).
Same model + tables + options -> identical manifest bytes: every choice is deterministic and the
report holds no timings.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import torch

from ..data.table import FeatureTable, check_feature_names
from ..errors import InputError, param
from ..ir.lowering import extrapolation, generator, model_info, with_deployment
from ..ir.manifest import IR, Layer, PPolyEdge, PrunedEdge, SymbolicEdge
from ..ir.reference import FLAG_OUT_OF_DOMAIN, normalize, out_of_domain
from ..model.deployment import model_operating_point, model_threshold
from ..model.metrics import MetricError, average_precision, balanced_accuracy, roc_auc
from ..data.workers import worker_pool
from .assemble import count_ops
from .fit import EdgeFit, Unit
from .ladder import EdgeLadder, build_ladders
from .lite_model import Bounds, Lite, LiteLayer, n_params
from .model_arrays import LayerArrays, margin_layer, model_arrays
from .probes import PUSH, Probes, pushed
from .search import Constraint, Decision, Point, Rows, Search
from .sensitivity import build_units, row_weights

MIN_ROWS = 50
MAX_SAMPLE_ROWS = 20000
FIT_ROWS = 8192
VAL_SHARE = 0.2  # without ``val``: every 5th frame of ``data`` validates
SEED = 0


# -- inputs ------------------------------------------------------------------------------------
def check_table(model, table: FeatureTable, where: str) -> None:
    """The model's feature set, and finite values (an in-memory table skips load_table's check)."""
    check_feature_names(model.feature_names, table.feature_names, where)
    if not np.isfinite(table.X).all():
        raise InputError(f"{where}: X contains NaN or Inf")


def check_validation(table: FeatureTable, where: str) -> None:
    """Rows of both classes: without them neither ROC AUC nor balanced accuracy exists."""
    if len(table) == 0:
        raise InputError(f"{where}: no rows")
    classes = np.unique(table.y)
    if classes.size < 2:
        raise InputError(f"{where}: every row has class {int(classes[0])}; validation needs both classes")


def hold_out_frames(table: FeatureTable, where: str) -> tuple[FeatureTable, FeatureTable, list[str]]:
    """(fit rows, validation rows, validation frames): every 5th frame (sorted ids) held out whole."""
    frames = sorted(set(str(f) for f in table.frame_id))
    if len(frames) < 2:
        raise InputError(f"{where}: all rows come from one frame; pass {param('val')} with held-out frames")
    step = max(2, int(round(1 / VAL_SHARE)))
    held = frames[step - 1::step] or frames[-1:]
    mask = np.isin(table.frame_id.astype(str), held)
    val = table.subset(np.flatnonzero(mask))
    check_validation(val, f"{where} (held-out frames {', '.join(held[:3])}{'...' if len(held) > 3 else ''})")
    return table.subset(np.flatnonzero(~mask)), val, held


def _hidden(l0: LayerArrays, z: np.ndarray, chunk: int = 8192) -> np.ndarray:
    return np.concatenate([l0.forward(z[s : s + chunk]) for s in range(0, z.shape[0], chunk)])


def _sample(n: int, size: int, seed: int) -> np.ndarray:
    if n <= size:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size, replace=False))


# -- the ladders ----------------------------------------------------------------------------------
def _ladders_of(args: tuple[Unit, np.ndarray]) -> list[EdgeLadder]:
    return build_ladders(*args)


def all_ladders(units: list[Unit], grids: list[np.ndarray], jobs: int = 1,
                progress: Callable[[int], None] | None = None) -> list[EdgeLadder]:
    """Ladders of every unit, in unit order whatever the number of workers."""
    out: list[EdgeLadder] = []
    if jobs <= 1:
        results = map(_ladders_of, zip(units, grids))
        for res in results:
            out.extend(res)
            if progress:
                progress(len(res))
        return out
    with worker_pool(jobs, initializer=_single_thread) as pool:
        for res in pool.map(_ladders_of, list(zip(units, grids))):
            out.extend(res)
            if progress:
                progress(len(res))
    return out


def _single_thread() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["OPENBLAS_NUM_THREADS"] = "1"


# -- the search -------------------------------------------------------------------------------------
@dataclass
class Outcome:
    lite: Lite
    point: Point
    met: bool
    search: Search
    validation: str
    budget: float | None = None


@dataclass(frozen=True)
class SymbolicOptions:
    """How the symbolic stage searches, and how its messages and report name the tables."""

    constraint: Constraint = Constraint()
    budget: float | None = None  # the expert knob: one Lite at this RMS margin error, no search
    jobs: int = 1
    best_effort: bool = False  # recorded in the report: the closest Lite was written although none met it
    data_where: str = field(default_factory=lambda: param("data"))
    val_where: str = field(default_factory=lambda: param("val"))
    test_where: str = field(default_factory=lambda: param("test"))
    device: torch.device | None = None  # where the joint refits run (default the CPU)
    shift: tuple[tuple[str, FeatureTable], ...] = ()  # (name, table): shifted tables whose cells join the probes


def prepare(model, data: FeatureTable, options: SymbolicOptions, val: FeatureTable | None = None,
            progress: Callable[[int], None] | None = None,
            on_point: Callable[[Point], None] | None = None) -> tuple[Search, str]:
    """Everything the search needs: units, ladders, fit/sample/validation rows, how the Lite will
    decide and the probes it is checked on (``options.shift``: (name, table) of shifted tables); and
    where the validation rows come from."""
    where = options.data_where
    check_table(model, data, where)
    layers, norm = model_arrays(model)
    if len(layers) != 2 or layers[1].coef.shape[1] != 2:
        raise InputError(f"{where}: symbolic extraction needs a [d, hidden, 2] TravKAN")
    if val is None:
        fit_table, val, held = hold_out_frames(data, where)
        source = f"{where}: {len(held)} of {len(set(data.frame_id.astype(str)))} frames held out"
    else:
        val_where = options.val_where
        check_table(model, val, val_where)
        check_validation(val, val_where)
        fit_table, source = data, val_where
    if len(fit_table) < MIN_ROWS:
        raise InputError(f"{where}: {len(fit_table)} rows to fit on are too few to cover the edge domains "
                         f"(need >= {MIN_ROWS})")
    l0, l1 = layers[0], margin_layer(layers[1])
    z = normalize(norm, fit_table.X)[0]
    h = _hidden(l0, z)
    if not np.isfinite(h).all():
        raise InputError(f"{where}: the model produces non-finite hidden values on this table")
    bounds = (Bounds(z.min(0), z.max(0), l0.scale_base * l0.mask), Bounds(h.min(0), h.max(0), l1.scale_base * l1.mask))
    template = Lite([LiteLayer(l0.coef.shape[0], l0.coef.shape[1], np.zeros(l0.coef.shape[1])),
                     LiteLayer(l1.coef.shape[0], 1, np.zeros(1))], norm, bounds)
    margin = l1.forward(h)[:, 0]
    rho = row_weights(margin)
    rows = _sample(len(fit_table), MAX_SAMPLE_ROWS, SEED)
    units = build_units(l0, l1, z[rows], h[rows], rho[rows], (bounds[0].lo, bounds[0].hi), (bounds[1].lo, bounds[1].hi),
                        norm.clip)
    for u in units:
        if not (np.isfinite(u.y).all() and np.isfinite(u.sens2).all()):
            raise InputError(f"{where}: non-finite edge samples on layer {u.layer} input {u.i}")
    grids = [(l0 if u.layer == 0 else l1).grid[u.i] for u in units]
    ladders = all_ladders(units, grids, options.jobs, progress)
    units = list({id(lad.unit): lad.unit for lad in ladders}.values()) if options.jobs > 1 else units
    template.units = {(u.layer, u.i): u for u in units}
    masks = (l0.mask, l1.mask)
    live = [lad for lad in ladders if masks[lad.layer][lad.i, lad.j] != 0.0]
    masked = [EdgeFit(lad.layer, lad.i, lad.j, "pruned", "constant", "0", (), 0.0, reason="masked in the model")
              for lad in ladders if masks[lad.layer][lad.i, lad.j] == 0.0]
    fit_rows = _sample(len(fit_table), FIT_ROWS, SEED + 1)
    zv = normalize(norm, val.X)[0]
    mv = l1.forward(_hidden(l0, zv))[:, 0]
    domain = extrapolation(model).domain
    parts = [("validation rows, one input pushed past the domain", pushed(zv, domain, norm.clip))]
    for name, table in options.shift:
        check_table(model, table, name)
        parts.append((name, normalize(norm, table.X)[0]))
    probes = Probes.build(parts, lambda zp: l1.forward(_hidden(l0, zp))[:, 0], domain)
    decision = Decision(model_threshold(model), model_operating_point(model),
                        np.where(out_of_domain(domain, zv), FLAG_OUT_OF_DOMAIN, 0), probes, options.constraint.max_unsafe)
    search = Search(template, live, masked, Rows(z[fit_rows], margin[fit_rows], rho[fit_rows]),
                    Rows(z[rows], margin[rows], rho[rows]), h[rows], Rows(zv, mv, row_weights(mv), val.y), decision,
                    progress=on_point, device=options.device)
    return search, source


def run_search(model, data: FeatureTable, options: SymbolicOptions | None = None, val: FeatureTable | None = None,
               progress: Callable[[int], None] | None = None,
               on_point: Callable[[Point], None] | None = None) -> Outcome:
    """The smallest Lite meeting the constraint on validation (or the closest); with ``options.budget``
    (the expert knob: target RMS margin error of the whole model) one point at tau = budget/sqrt(E)."""
    o = options or SymbolicOptions()
    search, source = prepare(model, data, o, val, progress, on_point)
    if o.budget is not None:
        tau = o.budget / np.sqrt(max(len(search.ladders), 1))
        p = search.point(tau, o.constraint)
        return Outcome(p.lite, p, p.meets, search, source, o.budget)
    p, met = search.run(o.constraint)
    return Outcome(p.lite, p, met, search, source)


def extract(model, table: FeatureTable, options: SymbolicOptions | None = None,
            val: FeatureTable | None = None) -> Lite:
    """The Lite the search picks (the closest one when nothing meets the constraint)."""
    return run_search(model, table, options, val).lite


# -- the IR ------------------------------------------------------------------------------------
def to_ir(lite: Lite, model, report: dict, threshold: float | None = None) -> IR:
    """The Lite as a lite manifest; ``threshold``: its own operating threshold (default: the model's)."""
    layers = []
    for layer, bounds in zip(lite.layers, lite.bounds):
        edges = []
        for f in layer.fits:
            tail = float(bounds.tail[f.i, f.j])
            if f.status == "symbolic":
                params = {f"p{n}": float(v) for n, v in enumerate(f.params)}
                edges.append(SymbolicEdge(f.i, f.j, f.family, f.expr, params, (float(bounds.lo[f.i]), float(bounds.hi[f.i])),
                                          {"rms": f.rms, "linf": f.linf, "logit_rms": f.logit_rms}, tail))
            elif f.status == "ppoly":
                edges.append(PPolyEdge(f.i, f.j, tuple(float(b) for b in f.ppoly.breaks),
                                       tuple(tuple(float(c) for c in row) for row in f.ppoly.pieces), tail))
            else:
                edges.append(PrunedEdge(f.i, f.j, f.reason, float(f.contribution)))
        layers.append(Layer(layer.in_dim, layer.out_dim, (), tuple(float(b) for b in layer.bias), tuple(edges)))
    widths = [layers[0].in_dim, layers[0].out_dim, 2]
    ir = with_deployment(IR("lite", generator(), model_info(model, widths, model.layers[0].k), lite.normalization,
                            tuple(layers), report, output="margin", domain=extrapolation(model).domain), model)
    return ir if threshold is None else replace(ir, threshold=threshold)


# -- report --------------------------------------------------------------------------------------
def compare(lite_margin: np.ndarray, full_margin: np.ndarray, y: np.ndarray, lite_threshold: float = 0.0,
            full_threshold: float = 0.0) -> dict:
    """Lite vs full on the same cells, each deciding at its own threshold: decision agreement, the
    share where the Lite says go and the full model stop, margin errors, ROC/PR AUC and balanced
    accuracy of both and the drops (points)."""
    lite_go, full_go = lite_margin > lite_threshold, full_margin > full_threshold
    out: dict = {"rows": int(y.size), "agreement": float(np.mean(lite_go == full_go)),
                 "lite_go_full_stop_percent": float(100 * np.mean(lite_go & ~full_go)),
                 "margin_rms_error": float(np.sqrt(np.mean((lite_margin - full_margin) ** 2))),
                 "margin_max_error": float(np.max(np.abs(lite_margin - full_margin)))}
    try:
        for key, fn in (("roc_auc", roc_auc), ("pr_auc", average_precision)):
            full, lt = fn(y, full_margin), fn(y, lite_margin)
            out[key] = {"full": float(full), "lite": float(lt), "drop_points": float(100 * (full - lt))}
        full, lt = balanced_accuracy(y, full_go), balanced_accuracy(y, lite_go)
        out["balanced_accuracy"] = {"full": float(full), "lite": float(lt), "drop_points": float(100 * (full - lt))}
    except MetricError as exc:
        out["auc_undefined"] = str(exc)
    return out


def full_logits(model, X: np.ndarray, chunk: int = 8192) -> np.ndarray:
    """The trained model's float64 logits (a copy: the caller's model keeps its dtype), in chunks:
    the torch basis of a G = 48 model is ~12 KB a row."""
    ref = copy.deepcopy(model).double().eval()
    X = np.asarray(X, dtype=np.float64)
    with torch.no_grad():
        return np.concatenate([ref(torch.as_tensor(X[s:s + chunk])).numpy() for s in range(0, max(len(X), 1), chunk)])


def full_margin(model, X: np.ndarray) -> np.ndarray:
    logits = full_logits(model, X)
    return logits[:, 1] - logits[:, 0]


def build_report(outcome: Outcome, constraint: Constraint, ops: dict, test: dict | None, best_effort: bool) -> dict:
    lite, search = outcome.lite, outcome.search
    d = search.decision
    fits = [f for layer in lite.layers for f in layer.fits]
    families: dict[str, int] = {}
    for f in fits:
        key = f.family if f.status == "symbolic" else f.status
        families[key] = families.get(key, 0) + 1
    report = {
        "output": "margin: the last layer is m = logit1 - logit0, one edge per hidden node",
        "formula_inputs": "normalised features z_i = clamp((x_i - mean_i)/std_i, -clip, clip)",
        "constraint": {"max_roc_auc_drop_points": constraint.max_auc_drop,
                       "max_balanced_accuracy_drop_points": constraint.max_balacc_drop,
                       "max_params": constraint.max_params, "max_unsafe_percent": constraint.max_unsafe,
                       "met": bool(outcome.met), "best_effort": bool(best_effort and not outcome.met)},
        "validation": {"rows": int(search.val.z.shape[0]), "source": outcome.validation,
                       "full_roc_auc_points": search.full_auc, "full_balanced_accuracy_points": search.full_balacc},
        "threshold": {"lite": outcome.point.threshold, "parent": d.parent_threshold,
                      "rule": "balanced accuracy" if d.operating_point is None
                      else f"untraversable recall >= {d.operating_point:g}",
                      "raised_for_probes": outcome.point.threshold_raised,
                      "note": "each model decides at its own threshold; the Lite's is chosen on the validation "
                              "rows by the parent's rule, raised if the probes need it"},
        "probes": {"policy": d.ood, "push_units": PUSH, "unsafe_percent": outcome.point.unsafe,
                   "sources": d.probes.shares(d.probes.unsafe(outcome.lite.margin_normalized(d.probes.z),
                                                               outcome.point.threshold, d.parent_threshold, d.ood)),
                   "note": "cells where the Lite (its threshold, the default out-of-domain policy) says go and the "
                           "parent (its threshold) says stop"},
        "front": [p.row() for p in search.points],
        "chosen": outcome.point.row(),
        "families": dict(sorted(families.items())),
        "n_params": n_params(lite),
        "ops": ops,
        "pruned": [{"layer": f.layer, "i": f.i, "j": f.j, "reason": f.reason, "contribution": float(f.contribution)}
                   for f in fits if f.status == "pruned"],
        "spline_kept": [{"layer": f.layer, "i": f.i, "j": f.j, "pieces": f.ppoly.n_pieces, "rung": f.family,
                         "contribution": float(f.contribution)} for f in fits if f.status == "ppoly"],
        "refit": lite.refit_info,
    }
    if outcome.budget is not None:
        report["budget"] = {"margin_rms": outcome.budget, "tau": outcome.point.tau,
                            "note": "expert knob: one point at tau = budget / sqrt(edges), no search"}
    if test is not None:
        report["lite_vs_full"] = test
    return report


def run_pipeline(model, data: FeatureTable, options: SymbolicOptions | None = None, val: FeatureTable | None = None,
                 test: FeatureTable | None = None, progress: Callable[[int], None] | None = None,
                 on_point: Callable[[Point], None] | None = None) -> tuple[IR, Outcome]:
    """search -> IR with the full report (ops counted on the manifest itself); the joint refits on
    ``options.device``."""
    o = options or SymbolicOptions()
    outcome = run_search(model, data, o, val, progress, on_point)
    lite = outcome.lite
    test_cmp = None
    if test is not None:
        test_cmp = compare(lite.margin(test.X), full_margin(model, test.X), test.y, outcome.point.threshold,
                           model_threshold(model))
        test_cmp["split"] = o.test_where
    cse = count_ops(to_ir(lite, model, {}))
    ops = {"sympy_cse": cse.sympy_ops, "casadi_cse": cse.casadi_ops, "casadi_instructions": cse.casadi_instructions,
           "sympy_no_cse": cse.sympy_ops_no_cse, "kept": cse.best,
           "note": "piecewise cubics counted in their if-else form; normalisation not counted"}
    return (to_ir(lite, model, build_report(outcome, o.constraint, ops, test_cmp, o.best_effort), outcome.point.threshold),
            outcome)
