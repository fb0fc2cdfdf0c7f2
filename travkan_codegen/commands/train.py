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
import math
from pathlib import Path

from ..atomic import check_output
from ..data.intensity import check_same, describe
from ..data.shards import AnyTable, open_table
from ..data.shards import labels as table_labels
from ..data.table import FeatureTable
from ..errors import InputError
from ..model.threshold import Choice, check_operating_point, check_two_classes, choose_threshold
from ..model.checkpoint import save_checkpoint
from ..model.deployment import model_threshold
from ..model.device import DEVICES, resolve_device
from ..model.metrics import MetricError, as_percent, compute_metrics
from ..model.registry import DISPLAY_NAMES, MODEL_TYPES, SUFFIX, Model
from ..model.scores import table_scores
from ..model.training import DEFAULT_CONFIG, build_travkan, check_size, fit, load_config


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


def validation_summary(model: Model, scores, labels) -> str:
    """Balanced accuracy at logit 0 and at the model's threshold, and ROC AUC, on the validation table."""
    try:
        m = as_percent(compute_metrics(labels, scores))
        t = model_threshold(model)
        at_t = as_percent(compute_metrics(labels, scores, t))
    except MetricError as exc:
        return f"validation metrics undefined ({exc})"
    return (f"val bal.acc {m['bal_acc']:.1f} % at 0, {at_t['bal_acc']:.1f} % at threshold {t:+.4g}; "
            f"ROC AUC {m['roc_auc']:.1f} %")


def set_operating_threshold(model: Model, scores, labels, operating_point: float | None, where: str) -> Choice:
    """Choose the threshold on the validation scores and attach it to the model."""
    choice = choose_threshold(labels, scores, operating_point, where)
    model.threshold = choice.threshold
    model.operating_point = operating_point  # symbolic chooses the Lite's threshold by the same rule
    return choice


IN_MEMORY_FAMILIES = ("psvm", "xgboost")  # their fits take arrays, not a stream of batches


def train_baseline(args: argparse.Namespace, cfg, train: AnyTable, val: AnyTable, device):
    from ..model.baselines.training import BASELINES

    if Path(args.out).suffix != SUFFIX[args.model]:  # before minutes of training
        raise InputError(f"--out {args.out}: a {args.model} model is saved as a {SUFFIX[args.model]} file")
    for arg, table in (("--train", train), ("--val", val)):
        if args.model in IN_MEMORY_FAMILIES and not isinstance(table, FeatureTable):
            raise InputError(f"{arg} {getattr(args, arg[2:])}: {DISPLAY_NAMES[args.model]} trains on a table in "
                             "memory, not a folder of shards (the torch families stream one)")
    return BASELINES[args.model](train, val, cfg, args.quiet, None, device)


def run(args: argparse.Namespace) -> int:
    check_output(args.out, "--out")
    operating_point = check_operating_point(args.operating_point)
    cfg = load_config(args.config).with_overrides("--hidden/--seed", hidden=args.hidden, seed=args.seed,
                                                  model=args.model)
    auto_cpu = args.model == "psvm" and args.device == "auto"  # libsvm runs on the CPU only
    device = resolve_device("cpu" if auto_cpu else args.device)
    train = open_table(args.train, "--train")
    val = open_table(args.val, "--val")
    if val.feature_names != train.feature_names:
        raise InputError(f"--val {args.val}: feature set differs from --train {args.train}")
    check_same(train.scales, val.scales, f"--val {args.val}", f"--train {args.train}")
    if isinstance(val, FeatureTable):  # before training (a folder's labels are read once, after it)
        check_two_classes(val.y, f"--val {args.val}")
    if args.model != "travkan":
        model = train_baseline(args, cfg, train, val, device)
    else:
        recipe = args.config or DEFAULT_CONFIG
        check_size(cfg, train.n_features, f"--config {recipe}")
        model = build_travkan(train.feature_names, cfg)
        result = fit(model, train, val, cfg, quiet=args.quiet, device=device)
        if not math.isfinite(result.best_val_loss):
            raise InputError(f"--config {recipe}: training diverged (the validation loss was never finite); lower lr")
    model.intensity_scales = dict(train.scales)
    if args.model == "travkan" and result.val_margins is not None:  # the best epoch scored the table already
        scores, labels = result.val_margins.double().numpy(), table_labels(val)
    else:
        scores, labels = table_scores(model, val, device)
    choice = set_operating_threshold(model, scores, labels, operating_point, f"--val {args.val}")
    if args.model != "travkan":
        from ..evaluation.sizes import n_parameters
        from ..model.files import save_model

        save_model(model, args.out, cfg.to_dict())
        what = f"{DISPLAY_NAMES[args.model]} ({n_parameters(model)} parameters):"
    else:
        save_checkpoint(model, args.out, cfg.to_dict())
        pruned = ""
        if result.pruned is not None:
            p = result.pruned
            pruned = (f", pruned to {p['inputs_kept']} inputs, {p['hidden_kept']} hidden nodes, "
                      f"{p['edges_kept'][0]} + {p['edges_kept'][1]} edges")
        what = f"TravKAN {model.widths} G={model.grid_size}{pruned}: best val loss {result.best_val_loss:.4f},"
    print(f"trained {what} {validation_summary(model, scores, labels)} ({choice.rule}; intensity "
          f"{describe(train.scales)}; {device.type}) -> {args.out}")
    return 0
