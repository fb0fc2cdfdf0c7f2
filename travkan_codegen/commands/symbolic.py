"""``travkan-codegen symbolic``: fit every KAN edge with a symbolic primitive -> lite IR manifest.

The symbolic pipeline is imported when the verb runs: it pulls in sympy and scipy, a second or
more of start-up that ``--help`` does without.
"""

from __future__ import annotations

import argparse
import time

from tqdm import tqdm

from ..atomic import write_text_atomic
from ..data.table import load_table
from ..errors import InputError
from ..ir.lowering import with_deployment
from ..model.checkpoint import load_checkpoint
from ..model.deployment import check_table_scales
from ..model.kan import TravKAN


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("symbolic", help="fit symbolic primitives to a trained TravKAN (TravKAN-Lite IR)",
                       description="Replace every edge of a trained TravKAN by the simplest primitive within an error "
                       "budget (logit-margin units), refit globally, write the lite IR manifest.")
    p.add_argument("--model", required=True, help="trained TravKAN checkpoint (.pt)")
    p.add_argument("--data", required=True, help="training feature table (.npz): edge domains and sample density")
    p.add_argument("--out", required=True, help="output lite IR manifest (.json)")
    p.add_argument("--budget", type=float, default=None,
                   help="target RMS error of the logit margin for the whole model (default: %(default)s -> "
                   "the package default, see docs/symbolic.md)")
    p.add_argument("--test", help="held-out feature table (.npz) for the Lite-vs-full metrics (default: --data)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes for the per-edge fits (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..symbolic.pipeline import DEFAULT_BUDGET, check_table, run_pipeline

    budget = DEFAULT_BUDGET if args.budget is None else args.budget
    if not budget > 0:
        raise InputError(f"--budget {args.budget}: must be a positive number")
    if args.jobs < 1:
        raise InputError(f"--jobs {args.jobs}: must be >= 1")
    model = load_checkpoint(args.model, "--model")
    if not isinstance(model, TravKAN):
        raise InputError(f"--model {args.model}: not a TravKAN checkpoint")
    data = load_table(args.data, "--data")
    check_table(model, data, f"--data {args.data}")
    check_table_scales(model, data.scales, f"--data {args.data}", f"--model {args.model}")
    test = None
    if args.test:
        test = load_table(args.test, "--test")
        check_table(model, test, f"--test {args.test}")
        check_table_scales(model, test.scales, f"--test {args.test}", f"--model {args.model}")
    n_edges = sum(int(layer.coef.shape[0] * layer.coef.shape[1]) for layer in model.layers)
    start = time.perf_counter()
    with tqdm(total=n_edges, desc="edges", unit="edge", disable=args.quiet) as bar:
        ir = with_deployment(run_pipeline(model, data, f"--data {args.data}", budget, args.jobs, test,
                                          progress=bar.update), model)
    elapsed = time.perf_counter() - start
    write_text_atomic(args.out, ir.to_json())
    print(summary(ir.report, elapsed))
    print(f"wrote {args.out}")
    return 0


def summary(report: dict, elapsed: float | None = None) -> str:
    fam = ", ".join(f"{k} {v}" for k, v in report["families"].items())
    p, ops, cmp_ = report["n_params"], report["ops"], report["lite_vs_full"]
    lines = [f"families: {fam}",
             f"parameters: {p['total']} (symbolic {p['symbolic_edges']}, spline {p['spline_edges']}, bias {p['bias']})",
             f"operations: sympy cse {ops['sympy_cse']}, casadi cse {ops['casadi_cse']} -> {ops['kept']}",
             f"Lite vs full on {cmp_['split']} ({cmp_['rows']} cells): agreement {100 * cmp_['agreement']:.2f} %, "
             f"margin RMS error {cmp_['margin_rms_error']:.4g}"]
    for key, label in (("roc_auc", "ROC AUC"), ("pr_auc", "PR AUC")):
        if key in cmp_:
            m = cmp_[key]
            lines.append(f"{label}: full {100 * m['full']:.2f}, lite {100 * m['lite']:.2f} (drop {m['drop_points']:.2f} points)")
    refit = report["refit"]
    lines.append(f"global refit: {'accepted' if refit.get('accepted') else 'rejected'}"
                 f" ({refit.get('iterations', 0)} L-BFGS iterations)")
    if elapsed is not None:
        lines.append(f"time: {elapsed:.1f} s")
    return "\n".join(lines)
