"""Baselines beside TravKAN, on the same feature tables: MLP, MLP++, Transformer, P-SVM, XGBoost.

``BASELINES[name](train, val, cfg=None, quiet=False, options=None)`` trains one and returns the
fitted model (``train_baseline`` also saves it: the ``train --model`` verb); ``save_model`` / ``load_model`` store it (torch families as checkpoints through
``checkpoint.py``'s registry, XGBoost as a JSON container, P-SVM as an ``.npz`` of arrays; the
file suffix picks the format), and ``model_scores(model, table)`` gives every model's score on a
table (> 0 predicts traversable). Neural baselines train with TravKAN's protocol
(``training.fit``); P-SVM and XGBoost have their own fits.
"""

from __future__ import annotations

import os
from dataclasses import fields, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
from torch import nn

from ...data.table import FeatureTable
from ...errors import InputError
from ..checkpoint import MODEL_TYPES, load_checkpoint, register_model_type, save_checkpoint
from .common import n_parameters as _torch_params
from .common import torch_scores
from .mlp import MLP
from .psvm import PSVM, PSVMConfig
from .transformer import FeatureTokenTransformer
from .xgb import XGBConfig, XGBModel

register_model_type("mlp", MLP.from_meta)
register_model_type("mlp++", MLP.from_meta)
register_model_type("transformer", FeatureTokenTransformer.from_meta)

DISPLAY_NAMES = {"travkan": "TravKAN", "lite": "TravKAN-Lite", "mlp": "MLP", "mlp++": "MLP++",
                 "transformer": "Transformer", "psvm": "P-SVM", "xgboost": "XGBoost"}
SUFFIX = {"travkan": ".pt", "mlp": ".pt", "mlp++": ".pt", "transformer": ".pt", "psvm": ".npz", "xgboost": ".json"}

Model = Any  # nn.Module (travkan, mlp, mlp++, transformer) | PSVM | XGBModel


def _config(cls, options: dict | None, seed: int):
    cfg = cls(seed=seed)
    if options:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise InputError(f"--options: unknown option(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
        cfg = replace(cfg, **options)
    return cfg


def _train_torch(model: nn.Module, train: FeatureTable, val: FeatureTable, cfg, quiet: bool) -> nn.Module:
    from ..training import TrainConfig, fit

    fit(model, train, val, cfg if cfg is not None else TrainConfig(), quiet=quiet)
    return model.eval()


def _seed(cfg) -> int:
    return int(getattr(cfg, "seed", 0))


def train_mlp(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None):
    return _train_torch(MLP(train.feature_names, seed=_seed(cfg), **(options or {})), train, val, cfg, quiet)


def train_mlp_pp(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None):
    return _train_torch(MLP(train.feature_names, plus=True, seed=_seed(cfg), **(options or {})), train, val, cfg, quiet)


TRANSFORMER_LR = 5e-4


def train_transformer(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False,
                      options: dict | None = None):
    """The protocol, but at learning rate ``TRANSFORMER_LR``: at the protocol's 0.005 (no warm-up) the
    encoder collapsed to predicting one class in our runs (bal. acc. 50.0 %, vs 82.7 % at 5e-4, on 2,000
    simulated cells, 3 epochs)."""
    from ..training import TrainConfig

    model = FeatureTokenTransformer(train.feature_names, seed=_seed(cfg), **(options or {}))
    return _train_torch(model, train, val, replace(cfg if cfg is not None else TrainConfig(), lr=TRANSFORMER_LR), quiet)


def train_psvm(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None):
    """``val`` is unused: the recipe has no early stopping (its hyper-parameters are fixed)."""
    return PSVM.fit(train, _config(PSVMConfig, options, _seed(cfg)))


def train_xgboost(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None):
    return XGBModel.fit(train, val, _config(XGBConfig, options, _seed(cfg)), quiet=quiet)


BASELINES: dict[str, Callable[..., Model]] = {
    "mlp": train_mlp,
    "mlp++": train_mlp_pp,
    "transformer": train_transformer,
    "psvm": train_psvm,
    "xgboost": train_xgboost,
}


def model_type(model: Model) -> str:
    if isinstance(model, nn.Module):
        return model.meta()["model_type"]
    return model.model_type


def save_model(model: Model, path: str | os.PathLike, train_config: dict | None = None) -> None:
    """Write ``model`` in its family's format; the suffix of ``path`` must match (``SUFFIX``)."""
    kind = model_type(model)
    if Path(path).suffix != SUFFIX[kind]:
        raise InputError(f"--out {path}: a {kind} model is saved as a {SUFFIX[kind]} file")
    if isinstance(model, nn.Module):
        save_checkpoint(model, path, train_config)
    else:
        model.save(path)


def load_model(path: str | os.PathLike, arg: str = "--models") -> Model:
    """Load any model this package writes; the suffix picks the reader, errors name the file."""
    p = Path(path)
    readers = {".pt": lambda: load_checkpoint(p, arg), ".json": lambda: XGBModel.load(p, arg),
               ".npz": lambda: PSVM.load(p, arg)}
    if p.suffix not in readers:
        raise InputError(f"{arg} {p}: unknown model file type {p.suffix!r} (expected .pt, .json or .npz)")
    return readers[p.suffix]()


def model_scores(model: Model, table: FeatureTable) -> np.ndarray:
    """Score per row, float64; > 0 predicts traversable."""
    if isinstance(model, nn.Module):
        return torch_scores(model, table.X)
    if isinstance(model, PSVM):
        return model.scores(table)
    return model.scores(table.X)


def train_baseline(name: str, train: FeatureTable, val: FeatureTable, cfg, out: str | os.PathLike,
                   quiet: bool = False, options: dict | None = None) -> int:
    """What ``travkan-codegen train --model NAME`` runs for a baseline: fit, save, one summary line."""
    from ...evaluation.metrics import MetricError, as_percent, compute_metrics

    if name not in BASELINES:
        raise InputError(f"--model: unknown baseline {name!r} (choose {', '.join(BASELINES)})")
    if Path(out).suffix != SUFFIX[name]:
        raise InputError(f"--out {out}: a {name} model is saved as a {SUFFIX[name]} file")
    model = BASELINES[name](train, val, cfg, quiet, options)
    save_model(model, out, cfg.to_dict() if hasattr(cfg, "to_dict") else None)
    try:
        m = as_percent(compute_metrics(val.y, model_scores(model, val)))
        summary = f"val bal.acc {m['bal_acc']:.1f} %  ROC AUC {m['roc_auc']:.1f} %"
    except MetricError as exc:
        summary = f"validation metrics undefined ({exc})"
    print(f"trained {DISPLAY_NAMES[name]} ({n_parameters(model)} parameters): {summary} -> {out}")
    return 0


def n_parameters(model: Model) -> int:
    return _torch_params(model) if isinstance(model, nn.Module) else model.n_parameters()


__all__ = ["BASELINES", "DISPLAY_NAMES", "MODEL_TYPES", "SUFFIX", "MLP", "FeatureTokenTransformer", "PSVM",
           "PSVMConfig", "XGBModel", "XGBConfig", "load_model", "model_scores", "model_type", "n_parameters",
           "save_model", "train_baseline"]
