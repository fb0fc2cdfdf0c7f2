"""``travkan-codegen explain``: a Lite manifest as one grouped formula; with --out also plots of every kept
edge and a markdown report.

The symbolic stage is imported when the verb runs: it pulls in sympy and scipy, a second or
more of start-up that ``--help`` does without.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..atomic import check_output, staged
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
    p.add_argument("--out", help="output folder for the plots and report.md (replaced as a whole: new, empty or an "
                   "earlier explain folder)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..symbolic.explain import grouped_formula

    ir = IR.from_json(args.lite, "--lite")
    if ir.form != "lite":
        raise InputError(f"--lite {args.lite}: form is {ir.form!r}, expected 'lite'")
    if len(ir.layers) != 2:
        raise InputError(f"--lite {args.lite}: the grouped formula needs a [d, hidden, 2] Lite, got widths "
                         f"{list(ir.model.widths)}")
    if args.out is not None and not (args.model and args.data):
        raise InputError(f"--out {args.out}: the plots and report need --model and --data")
    if args.out is None and (args.model or args.data):
        raise InputError("--model/--data: only used with --out (plots and report)")
    report = None if args.out is None else report_inputs(args, ir)  # every refusal before any output
    print(grouped_formula(ir), end="")
    if report is not None:
        write_report(ir, *report)
    return 0


def report_inputs(args: argparse.Namespace, ir: IR) -> tuple[Path, list, np.ndarray]:
    """(output folder, the model's layer arrays, the data) for the report, each input checked."""
    from ..symbolic.model_arrays import model_arrays
    from ..symbolic.pipeline import check_table

    out = check_output(args.out, "--out", "whole", "report.md", "an explain folder")
    model = load_checkpoint(args.model, "--model")
    if not isinstance(model, TravKAN):
        raise InputError(f"--model {args.model}: not a TravKAN checkpoint")
    if ir.model.sha256 != model_sha256(model):
        raise InputError(f"--lite {args.lite}: manifest was made from another model than --model {args.model}")
    data = load_table(args.data, "--data")
    check_table(model, data, f"--data {args.data}")
    layers, _ = model_arrays(model)
    return out, layers, data.X


def write_report(ir: IR, out: Path, layers: list, X: np.ndarray) -> None:
    """Plots and report.md into a temporary folder that replaces ``out`` only when all are written."""
    from ..symbolic.explain import explain

    with staged() as s:
        explain(ir, layers, X, s.whole(out, "--out"))
    kept = sum(1 for layer in ir.layers for e in layer.edges if e.kind != "pruned")
    print(f"wrote {out / 'report.md'} and {kept} edge plots")
