"""``travkan-codegen symbolic``: the smallest TravKAN-Lite within a validation constraint -> lite IR manifest.

The symbolic pipeline is imported when the verb runs: it pulls in sympy and scipy, a second or
more of start-up that ``--help`` does without. A table folder (data/shards.py) is read once for a
uniform sample of ``FOLDER_SAMPLE_ROWS`` rows, which the stage then uses as it would a file.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ..atomic import check_output, write_text_atomic
from ..data.shards import open_table, sample
from ..data.table import FeatureTable
from ..errors import InputError, check_count
from ..model.checkpoint import load_checkpoint
from ..model.deployment import check_table_scales
from ..model.device import DEVICES, resolve_device
from ..model.kan import TravKAN
from ..progress import progress_bar


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("symbolic", help="find the smallest TravKAN-Lite within an accuracy constraint (lite IR)",
                       description="Replace the edges of a trained TravKAN by primitives, piecewise cubics or "
                       "nothing, refit jointly, and return the smallest Lite (parameters, then C cost) whose ROC AUC "
                       "and balanced-accuracy drops against the full model on the validation rows stay within the "
                       "limits. Without --val, every 5th frame of --data is held out for validation.")
    p.add_argument("--model", required=True, help="trained TravKAN checkpoint (.pt)")
    p.add_argument("--data", required=True, help="training feature table (.npz, or a folder of shards: a sample of it): "
                   "edge domains, sample density, refit rows")
    p.add_argument("--val", help="validation feature table (.npz or folder) the constraint is checked on "
                   "(default: whole frames of --data held out)")
    p.add_argument("--out", required=True, help="output lite IR manifest (.json)")
    p.add_argument("--max-auc-drop", type=float, default=0.5,
                   help="largest ROC AUC drop against the full model, points (default %(default)s)")
    p.add_argument("--max-balacc-drop", type=float, default=1.0,
                   help="largest balanced-accuracy drop against the full model, points (default %(default)s)")
    p.add_argument("--max-params", type=int, help="largest number of parameters the Lite may carry")
    p.add_argument("--max-unsafe", type=float, default=1.0,
                   help="largest share of probe cells (outside the training domain, and --shift-val rows) where the "
                   "Lite says traversable and the full model does not, percent (default %(default)s); the Lite's "
                   "threshold is raised to meet it where its validation rule leaves more")
    p.add_argument("--shift-val", action="append", default=[], metavar="TABLE",
                   help="a shifted feature table (.npz or folder: another sensor, another scene; labels unused) whose "
                   "cells join the probes of --max-unsafe; repeat for several")
    p.add_argument("--best-effort", action="store_true",
                   help="when nothing meets the constraint, write the closest Lite instead of failing")
    p.add_argument("--budget", type=float, default=None,
                   help="expert knob instead of the search: target RMS error of the logit margin for the whole "
                   "model (one Lite at that error scale; the constraint is reported, not enforced)")
    p.add_argument("--test", help="held-out feature table (.npz or folder) for the Lite-vs-full figures in the report")
    p.add_argument("--jobs", type=int, default=1, help="worker processes for the per-edge fits (default 1)")
    p.add_argument("--device", default="cpu", choices=DEVICES,
                   help="where the joint refits run (float64 L-BFGS): cpu (default, one thread), cuda or auto")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


FOLDER_SAMPLE_ROWS = 100_000  # the edge fits use 20,000 of them; the stage's memory grows with rows x edges


def table_or_sample(path: str, arg: str) -> FeatureTable:
    """The table of a file, or a uniform row sample of a table folder (read shard by shard)."""
    table = open_table(path, arg)
    if isinstance(table, FeatureTable):
        return table
    return sample(table, FOLDER_SAMPLE_ROWS, np.random.default_rng(0))


def _limit(value: float, arg: str) -> float:
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"{arg} {value}: must be a finite number >= 0 (points)")
    return value


def check_args(args: argparse.Namespace):
    """The constraint from the arguments; every bad value is one line naming its argument."""
    from ..symbolic.search import Constraint

    if args.budget is not None and not (math.isfinite(args.budget) and args.budget > 0):
        raise InputError(f"--budget {args.budget}: must be a positive number")
    check_count(args.jobs, "--jobs")
    if args.max_params is not None and args.max_params < 1:
        raise InputError(f"--max-params {args.max_params}: must be >= 1")
    if not (math.isfinite(args.max_unsafe) and 0.0 <= args.max_unsafe <= 100.0):
        raise InputError(f"--max-unsafe {args.max_unsafe}: must be a share of probe cells in 0..100 (percent)")
    return Constraint(_limit(args.max_auc_drop, "--max-auc-drop"), _limit(args.max_balacc_drop, "--max-balacc-drop"),
                      args.max_params, args.max_unsafe)


def run(args: argparse.Namespace) -> int:
    from ..symbolic.pipeline import check_table, run_pipeline

    constraint = check_args(args)
    device = resolve_device(args.device)
    check_output(args.out, "--out")
    model = load_checkpoint(args.model, "--model")
    if not isinstance(model, TravKAN):
        raise InputError(f"--model {args.model}: not a TravKAN checkpoint")
    data = table_or_sample(args.data, "--data")
    check_table(model, data, f"--data {args.data}")
    check_table_scales(model, data.scales, f"--data {args.data}", f"--model {args.model}")
    tables = {}
    for arg in ("val", "test"):
        path = getattr(args, arg)
        if path:
            tables[arg] = table_or_sample(path, f"--{arg}")
            check_table(model, tables[arg], f"--{arg} {path}")
            check_table_scales(model, tables[arg].scales, f"--{arg} {path}", f"--model {args.model}")
    shift = []
    for path in args.shift_val:  # any intensity scale: probes, compared with the parent's own margins
        where = f"--shift-val {path}"
        table = table_or_sample(path, "--shift-val")
        check_table(model, table, where)
        if len(table) == 0:
            raise InputError(f"{where}: no rows")
        shift.append((where, table))
    n_edges = int(model.layers[0].coef.shape[0] * model.layers[0].coef.shape[1] + model.layers[1].coef.shape[0])
    start = time.perf_counter()

    def point(p) -> None:
        if not args.quiet:
            print(point_line(p.row()), flush=True)

    with progress_bar(n_edges, "edges", "edge", args.quiet, leave=False) as bar:
        ir, outcome = run_pipeline(model, data, f"--data {args.data}", tables.get("val"), tables.get("test"),
                                   constraint, args.budget, args.jobs, bar.update, point, args.best_effort,
                                   f"--val {args.val}", device, shift)
    elapsed = time.perf_counter() - start
    if args.budget is None and not outcome.met and not args.best_effort:
        raise InputError(f"no Lite meets the constraint on {outcome.validation}; closest: {short(outcome.point.row())}; "
                         f"nothing written to --out {args.out} (--best-effort writes it)")
    write_text_atomic(args.out, ir.to_json())
    print(summary(ir.report, elapsed))
    if args.budget is None and not outcome.met:
        print(f"best effort: no Lite meets the constraint; wrote the closest ({short(outcome.point.row())})")
    print(f"wrote {args.out}")
    return 0


def short(row: dict) -> str:
    return (f"{row['params']} parameters, validation ROC AUC drop {row['val_roc_auc_drop']:.2f} pt, "
            f"balanced-accuracy drop {row['val_balanced_accuracy_drop']:.2f} pt, probe cells Lite-go-parent-stop "
            f"{row['probe_unsafe_percent']:.2f} %")


def point_line(row: dict) -> str:
    return (f"tau {row['tau']:.4g}: {row['params']} parameters, {row['c_ops']} C ops, {row['symbolic_edges']} symbolic "
            f"/ {row['spline_edges']} piecewise / {row['pruned_edges']} pruned edges, validation drop ROC AUC "
            f"{row['val_roc_auc_drop']:.2f} pt, bal-acc {row['val_balanced_accuracy_drop']:.2f} pt, threshold "
            f"{row['threshold']:+.4g}{' (raised)' if row['threshold_raised'] else ''}, probes unsafe "
            f"{row['probe_unsafe_percent']:.2f} %{'  meets' if row['meets'] else ''}")


def summary(report: dict, elapsed: float | None = None) -> str:
    fam = ", ".join(f"{k} {v}" for k, v in report["families"].items())
    p, ops, c = report["n_params"], report["ops"], report["constraint"]
    lines = [f"chosen: {point_line(report['chosen'])}",
             f"constraint: ROC AUC drop <= {c['max_roc_auc_drop_points']:g} pt, balanced-accuracy drop <= "
             f"{c['max_balanced_accuracy_drop_points']:g} pt, probe cells Lite-go-parent-stop <= "
             f"{c['max_unsafe_percent']:g} %" + (f", <= {c['max_params']} parameters" if c["max_params"] else "")
             + f" on {report['validation']['source']} ({report['validation']['rows']} rows): "
             + ("met" if c["met"] else "NOT met"),
             f"families: {fam}",
             f"parameters: {p['total']} (symbolic {p['symbolic_edges']}, piecewise cubic {p['ppoly_edges']}, "
             f"bias {p['bias']})",
             f"operations: sympy cse {ops['sympy_cse']}, casadi cse {ops['casadi_cse']} -> {ops['kept']}",
             f"threshold: Lite {report['threshold']['lite']:+.4g} ({report['threshold']['rule']}"
             f"{', raised for the probes' if report['threshold']['raised_for_probes'] else ''}), full model "
             f"{report['threshold']['parent']:+.4g}",
             "probes (Lite go, full model stop): " + ", ".join(
                 f"{name} {v['unsafe_percent']:.2f} % of {v['rows']}" for name, v in report["probes"]["sources"].items())]
    cmp_ = report.get("lite_vs_full")
    if cmp_:
        lines.append(f"Lite vs full on {cmp_['split']} ({cmp_['rows']} cells): agreement {100 * cmp_['agreement']:.2f} %, "
                     f"Lite go where full stop {cmp_['lite_go_full_stop_percent']:.2f} %, "
                     f"margin RMS error {cmp_['margin_rms_error']:.4g}")
        for key, label in (("roc_auc", "ROC AUC"), ("pr_auc", "PR AUC"), ("balanced_accuracy", "balanced accuracy")):
            if key in cmp_:
                m = cmp_[key]
                lines.append(f"{label}: full {100 * m['full']:.2f}, lite {100 * m['lite']:.2f} "
                             f"(drop {m['drop_points']:.2f} points)")
    if elapsed is not None:
        lines.append(f"time: {elapsed:.1f} s")
    return "\n".join(lines)
