"""``travkan-codegen train``: fit TravKAN (or a baseline) on feature tables with the paper's protocol."""

from __future__ import annotations

import argparse

import numpy as np
import torch

from ..data.table import load_table
from ..errors import InputError
from ..model.checkpoint import save_checkpoint
from ..model.training import build_travkan, fit, load_config

MODELS = ("travkan", "mlp", "mlp++", "transformer", "psvm", "xgboost")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train TravKAN or a baseline on feature tables",
                       description="Train a model on a feature table (.npz) and keep the best checkpoint.")
    p.add_argument("--train", required=True, help="training feature table (.npz)")
    p.add_argument("--val", required=True, help="validation feature table (.npz): LR plateau and early stopping")
    p.add_argument("--out", required=True, help="output model: .pt (travkan, mlp, mlp++, transformer), .npz (psvm), .json (xgboost)")
    p.add_argument("--config", help="training recipe TOML (default: train/configs/travkan.toml)")
    p.add_argument("--model", default="travkan", choices=MODELS, help="model family (default: travkan)")
    p.add_argument("--hidden", type=int, help="override the hidden width")
    p.add_argument("--seed", type=int, help="override the seed")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def _summary(model: torch.nn.Module, X: np.ndarray, y: np.ndarray) -> str:
    with torch.no_grad():
        pred = model(torch.from_numpy(X).float()).argmax(1).numpy()
    recalls = [float((pred[y == c] == c).mean()) for c in (0, 1) if (y == c).any()]
    return f"val acc {100 * float((pred == y).mean()):.1f} %  bal.acc {100 * float(np.mean(recalls)):.1f} %"


def run(args: argparse.Namespace) -> int:
    cfg = load_config(args.config).with_overrides(hidden=args.hidden, seed=args.seed, model=args.model)
    train = load_table(args.train, "--train")
    val = load_table(args.val, "--val")
    if val.feature_names != train.feature_names:
        raise InputError(f"--val {args.val}: feature set differs from --train {args.train}")
    if args.model != "travkan":
        from ..model.baselines import train_baseline

        return train_baseline(args.model, train, val, cfg, args.out, quiet=args.quiet)
    model = build_travkan(train.feature_names, cfg)
    result = fit(model, train, val, cfg, quiet=args.quiet)
    save_checkpoint(model, args.out, cfg.to_dict())
    print(f"trained TravKAN {model.widths} G={model.grid_size}: best val loss {result.best_val_loss:.4f}, "
          f"{_summary(model, val.X, val.y)} -> {args.out}")
    return 0
