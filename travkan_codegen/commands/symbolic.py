"""``travkan-codegen symbolic``: the smallest TravKAN-Lite within a validation constraint -> lite IR manifest.

The symbolic pipeline is imported when the verb runs: it pulls in sympy and scipy, a second or
more of start-up that ``--help`` does without. A table folder (data/shards.py) is read once for a
uniform sample of ``api.pipeline.FOLDER_SAMPLE_ROWS`` rows, which the stage then uses as it would a file.
"""

from __future__ import annotations

import argparse
import time

from .. import api
from ..api.pipeline import short
from ..model.device import DEVICES
from ..progress import progress_bar, reporter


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


def run(args: argparse.Namespace) -> int:
    start = time.perf_counter()

    def point(row: dict) -> None:
        if not args.quiet:
            print(point_line(row), flush=True)

    with progress_bar(None, "edges", "edge", args.quiet, leave=False) as bar:
        lite = api.symbolic(args.model, args.data, args.val, args.max_auc_drop, args.max_balacc_drop, args.max_params,
                            max_unsafe=args.max_unsafe, shift_val=args.shift_val, test=args.test, budget=args.budget, best_effort=args.best_effort, jobs=args.jobs,
                            device=args.device, out=args.out, progress=reporter(bar), on_point=point)
    print(summary(lite.report, time.perf_counter() - start))
    if args.budget is None and not lite.met:
        print(f"best effort: no Lite meets the constraint; wrote the closest ({short(lite.report['chosen'])})")
    print(f"wrote {args.out}")
    return 0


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
