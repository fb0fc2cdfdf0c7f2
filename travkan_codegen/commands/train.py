"""``travkan-codegen train``: fit TravKAN (or a baseline) on feature tables with a TOML recipe.

After the fit the operating threshold is chosen on the validation table (model/threshold.py)
and stored with the model, beside the intensity scales of the training table. A table may be a
folder of shards (data/shards.py), streamed by the torch families; ``--device`` picks CPU or CUDA.

What only a baseline needs (its trainers, file formats and size count) is imported when one is
trained: it pulls in xgboost, scikit-learn and scipy, seconds of start-up that ``--help`` and
TravKAN training do without.
"""

from __future__ import annotations

import argparse

from .. import api
from ..data.intensity import describe
from ..model.device import DEVICES
from ..model.metrics import as_percent
from ..model.registry import DISPLAY_NAMES, MODEL_TYPES


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train TravKAN or a baseline on feature tables",
                       description="Train a model on a feature table (.npz) and keep the best checkpoint, with the "
                       "operating threshold chosen on the validation table.")
    p.add_argument("--train", required=True, help="training feature table (.npz, or a folder of shards: streamed)")
    p.add_argument("--val", required=True, help="validation feature table (.npz or folder): LR plateau, early "
                   "stopping and the operating threshold")
    p.add_argument("--out", required=True, help="output model: .pt (travkan, mlp, mlp++, transformer), .npz (psvm), .json (xgboost)")
    p.add_argument("--config", help="training recipe TOML (default: train/configs/travkan-coarse.toml; the paper's "
                   "protocol is train/configs/travkan.toml)")
    p.add_argument("--model", default="travkan", choices=tuple(MODEL_TYPES), help="model family (default: travkan)")
    p.add_argument("--hidden", type=int, help="override the hidden width")
    p.add_argument("--seed", type=int, help="override the seed")
    p.add_argument("--operating-point", type=float, metavar="R",
                   help="choose the threshold that keeps at least R (0..1, e.g. 0.99) of the untraversable validation "
                   "cells (default: the threshold of the best validation balanced accuracy)")
    p.add_argument("--device", default="auto", choices=DEVICES,
                   help="where to train: auto (CUDA when available, default), cpu or cuda (XGBoost too; P-SVM: cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def validation_summary(model: api.Model) -> str:
    """Balanced accuracy at logit 0 and at the model's threshold, and ROC AUC, on the validation table."""
    t = model.training
    if t.metrics_undefined is not None:
        return f"validation metrics undefined ({t.metrics_undefined})"
    m, at_t = as_percent(t.at_zero), as_percent(t.at_threshold)
    return (f"val bal.acc {m['bal_acc']:.1f} % at 0, {at_t['bal_acc']:.1f} % at threshold {model.threshold:+.4g}; "
            f"ROC AUC {m['roc_auc']:.1f} %")


def run(args: argparse.Namespace) -> int:
    model = api.train(args.train, args.val, args.config, args.model, args.device, hidden=args.hidden, seed=args.seed,
                      operating_point=args.operating_point, out=args.out, quiet=args.quiet)
    t = model.training
    if args.model != "travkan":
        from ..evaluation.sizes import n_parameters

        what = f"{DISPLAY_NAMES[args.model]} ({n_parameters(model.module)} parameters):"
    else:
        module, pruned = model.module, ""
        if t.pruned is not None:
            p = t.pruned
            pruned = (f", pruned to {p['inputs_kept']} inputs, {p['hidden_kept']} hidden nodes, "
                      f"{p['edges_kept'][0]} + {p['edges_kept'][1]} edges")
        what = f"TravKAN {module.widths} G={module.grid_size}{pruned}: best val loss {t.best_val_loss:.4f},"
    print(f"trained {what} {validation_summary(model)} ({t.rule}; intensity "
          f"{describe(model.module.intensity_scales)}; {t.device}) -> {args.out}")
    return 0
