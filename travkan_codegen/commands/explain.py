"""``travkan-codegen explain``: a Lite manifest as one grouped formula; with --out also plots of every kept
edge and a markdown report.

The symbolic stage is imported when the verb runs: it pulls in sympy and scipy, a second or
more of start-up that ``--help`` does without.
"""

from __future__ import annotations

import argparse

from ..data.table import load_table
from ..errors import InputError
from ..ir.manifest import IR
from ..model.checkpoint import load_checkpoint, model_sha256
from ..model.kan import TravKAN


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("explain", help="print a Lite as one grouped formula; --out adds edge plots and a report",
                       description="Print the whole Lite as one formula in the seed paper's groups (linear, "
                       "quadratic, exponential, sinusoidal, rational, composite, bias). With --out, also plot learned "
                       "spline vs Lite term vs data histogram for every kept edge and write report.md with the "
                       "formula and a feature ranking (needs --model and --data).")
    p.add_argument("--lite", required=True, help="lite IR manifest (.json) from `travkan-codegen symbolic`")
    p.add_argument("--model", help="the trained TravKAN checkpoint (.pt) the manifest came from (for --out)")
    p.add_argument("--data", help="feature table (.npz) for histograms and the feature ranking (for --out)")
    p.add_argument("--out", help="output folder for the plots and report.md")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..symbolic.explain import grouped_formula

    ir = IR.from_json(args.lite, "--lite")
    if ir.form != "lite":
        raise InputError(f"--lite {args.lite}: form is {ir.form!r}, expected 'lite'")
    if len(ir.layers) != 2:
        raise InputError(f"--lite {args.lite}: the grouped formula needs a [d, hidden, 2] Lite, got widths "
                         f"{list(ir.model.widths)}")
    if args.out and not (args.model and args.data):
        raise InputError(f"--out {args.out}: the plots and report need --model and --data")
    if not args.out and (args.model or args.data):
        raise InputError("--model/--data: only used with --out (plots and report)")
    print(grouped_formula(ir), end="")
    if args.out:
        write_report(args, ir)
    return 0


def write_report(args: argparse.Namespace, ir: IR) -> None:
    from ..symbolic.explain import explain
    from ..symbolic.model_arrays import model_arrays
    from ..symbolic.pipeline import check_table

    model = load_checkpoint(args.model, "--model")
    if not isinstance(model, TravKAN):
        raise InputError(f"--model {args.model}: not a TravKAN checkpoint")
    if ir.model.sha256 != model_sha256(model):
        raise InputError(f"--lite {args.lite}: manifest was made from another model than --model {args.model}")
    data = load_table(args.data, "--data")
    check_table(model, data, f"--data {args.data}")
    layers, _ = model_arrays(model)
    path = explain(ir, layers, data.X, args.out)
    print(f"wrote {path} and {sum(1 for layer in ir.layers for e in layer.edges if e.kind != 'pruned')} edge plots")
