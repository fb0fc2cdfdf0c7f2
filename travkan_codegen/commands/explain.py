"""``travkan-codegen explain``: plots of every kept edge and a markdown report of a Lite manifest.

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
    p = sub.add_parser("explain", help="plot every kept Lite edge and write a markdown report of the formula",
                       description="Plot learned spline vs symbolic fit vs data histogram for every kept edge and write "
                       "report.md with the formula grouped by term type and a feature ranking.")
    p.add_argument("--model", required=True, help="the trained TravKAN checkpoint (.pt) the manifest came from")
    p.add_argument("--lite", required=True, help="lite IR manifest (.json) from `travkan-codegen symbolic`")
    p.add_argument("--data", required=True, help="feature table (.npz) for histograms and the feature ranking")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..symbolic.explain import explain
    from ..symbolic.model_arrays import model_arrays
    from ..symbolic.pipeline import check_table

    model = load_checkpoint(args.model, "--model")
    if not isinstance(model, TravKAN):
        raise InputError(f"--model {args.model}: not a TravKAN checkpoint")
    ir = IR.from_json(args.lite, "--lite")
    if ir.form != "lite":
        raise InputError(f"--lite {args.lite}: form is {ir.form!r}, expected 'lite'")
    if ir.model.sha256 != model_sha256(model):
        raise InputError(f"--lite {args.lite}: manifest was made from another model than --model {args.model}")
    data = load_table(args.data, "--data")
    check_table(model, data, f"--data {args.data}")
    layers, _ = model_arrays(model)
    path = explain(ir, layers, data.X, args.out)
    print(f"wrote {path} and {sum(1 for layer in ir.layers for e in layer.edges if e.kind != 'pruned')} edge plots")
    return 0
