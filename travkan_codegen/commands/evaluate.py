"""``travkan-codegen evaluate``: the paper's metric table for several models on one test table.

The model readers and the comparison are imported when the verb runs: they pull in xgboost,
scikit-learn, scipy and sympy, seconds of start-up that ``--help`` and the other verbs do without.
"""

from __future__ import annotations

import argparse
import sys

from ..atomic import check_output, staged
from ..data.shards import labels, open_table
from ..errors import InputError
from ..model.device import DEVICES, resolve_device
from ..model.registry import DISPLAY_NAMES, model_type


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="Bal. Acc., mIoU, F1, ROC AUC, PR AUC of models on a test table",
                       description="Score trained models (.pt checkpoints, XGBoost .json, P-SVM .npz) and "
                       "optionally a TravKAN-Lite manifest (built as C) on the same test cells, at logit 0 and, "
                       "as a second row 'NAME @ t', at each model's own operating threshold t.")
    p.add_argument("--test", required=True, help="test feature table (.npz, or a folder of shards: scored shard by shard)")
    p.add_argument("--models", default="", help="comma-separated model files (.pt, .json, .npz)")
    p.add_argument("--lite", help="TravKAN-Lite IR manifest (.json): compiled to C and scored")
    p.add_argument("--json", help="write {'models': {NAME: metrics}} here")
    p.add_argument("--md", help="write the Markdown table here")
    p.add_argument("--plots", help="folder for roc.png and pr.png")
    p.add_argument("--cross-sensor", action="store_true",
                   help="score models on a table at another intensity scale than they were trained at (both "
                   "scales right: the features are channel / scale in [0, 1] for both sensors)")
    p.add_argument("--device", default="cpu", choices=DEVICES,
                   help="where the torch models score: cpu (default), cuda or auto (CUDA when available)")
    p.add_argument("--quiet", action="store_true", help="do not print the table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..evaluation.compare import lite_entry, markdown_table, metric_rows, plot_curves, score_models, write_outputs
    from ..ir.monitor import warning
    from ..model.files import load_model

    paths = [s.strip() for s in args.models.split(",") if s.strip()]
    if not paths and not args.lite:
        raise InputError("--models: give at least one model file (or --lite)")
    outputs = [check_output(path, arg, kind) for path, arg, kind in
               ((args.json, "--json", "file"), (args.md, "--md", "file"), (args.plots, "--plots", "into"))
               if path is not None]
    if len({p.resolve() for p in outputs}) < len(outputs):
        raise InputError("--json/--md/--plots: two outputs name the same path")
    device = resolve_device(args.device)
    table = open_table(args.test, "--test")
    if len(table) == 0:
        raise InputError(f"--test {args.test}: the test table is empty")
    loaded = []
    for path in paths:
        model = load_model(path, "--models")
        loaded.append((DISPLAY_NAMES.get(model_type(model), model_type(model)), model, path))
    where = f"--test {args.test}"
    entries = score_models(table, loaded, table_arg=where, cross_sensor=args.cross_sensor, device=device)
    if args.lite:
        entries.append(lite_entry(args.lite, table, {e.name for e in entries}, where, args.cross_sensor))
    y = labels(table)
    rows = metric_rows(y, entries, f"--test {args.test}")
    with staged() as s:
        write_outputs(rows, args.json and s.file(args.json, "--json"), args.md and s.file(args.md, "--md"))
        if args.plots:
            plot_curves(y, entries, s.into(args.plots, "--plots"), title=f"({len(table)} test cells)")
    if not args.quiet:
        print(markdown_table(rows), end="")
    for e in entries:
        if e.outside is not None:
            if not args.quiet:
                print(f"{e.name}: {int(e.outside.sum())} of {e.outside.size} test cells "
                      f"({100 * e.outside.mean():.1f} %) outside its domain")
            message = warning(e.domain_shares, e.name)
            if message:
                print(f"travkan-codegen: warning: {message}", file=sys.stderr)
    return 0
