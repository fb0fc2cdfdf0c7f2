"""Training of every baseline: ``BASELINES[name](train, val, cfg=None, quiet=False, options=None, device=None)``.

Each trainer returns the fitted model in eval mode. The neural baselines train with TravKAN's
protocol (``model.training.fit``) on ``device`` and stream a table folder as it does; P-SVM and
XGBoost have their own fits, configured by ``options`` (the fields of their config dataclasses),
on tables in memory: XGBoost on the GPU with ``device`` cuda, P-SVM (libsvm) on the CPU only.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Callable

import torch
from torch import nn

from ...data.table import FeatureTable
from ...errors import InputError, given, param
from ..registry import Model
from ..training import TrainConfig, fit
from .mlp import MLP
from .psvm import PSVM, PSVMConfig
from .transformer import FeatureTokenTransformer
from .xgb import XGBConfig, XGBModel

TRANSFORMER_LR = 5e-4


def _config(cls, options: dict | None, seed: int):
    cfg = cls(seed=seed)
    if options:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise InputError(f"{param('options')}: unknown option(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
        cfg = replace(cfg, **options)
    return cfg


def _train_torch(model: nn.Module, train: FeatureTable, val: FeatureTable, cfg, quiet: bool,
                 device: torch.device | None) -> nn.Module:
    fit(model, train, val, cfg if cfg is not None else TrainConfig(), quiet=quiet, device=device)
    return model.eval()


def _seed(cfg) -> int:
    return int(getattr(cfg, "seed", 0))


def train_mlp(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None,
              device: torch.device | None = None):
    return _train_torch(MLP(train.feature_names, seed=_seed(cfg), **(options or {})), train, val, cfg, quiet, device)


def train_mlp_pp(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None,
                 device: torch.device | None = None):
    return _train_torch(MLP(train.feature_names, plus=True, seed=_seed(cfg), **(options or {})), train, val, cfg, quiet,
                        device)


def train_transformer(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False,
                      options: dict | None = None, device: torch.device | None = None):
    """The protocol, but at learning rate ``TRANSFORMER_LR``: at the protocol's 0.005 (no warm-up) the
    encoder collapsed to predicting one class in our runs (bal. acc. 50.0 %, vs 82.7 % at 5e-4, on 2,000
    simulated cells, 3 epochs)."""
    model = FeatureTokenTransformer(train.feature_names, seed=_seed(cfg), **(options or {}))
    return _train_torch(model, train, val, replace(cfg if cfg is not None else TrainConfig(), lr=TRANSFORMER_LR), quiet,
                        device)


def train_psvm(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None,
               device: torch.device | None = None):
    """``val`` is unused: the recipe has no early stopping (its hyper-parameters are fixed)."""
    if device is not None and device.type != "cpu":
        raise InputError(f"{given('device', device.type)}: P-SVM fits with libsvm (scikit-learn), which runs on the "
                         f"CPU only; use {given('device', 'cpu')}")
    return PSVM.fit(train, _config(PSVMConfig, options, _seed(cfg)))


def train_xgboost(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None,
                  device: torch.device | None = None):
    return XGBModel.fit(train, val, _config(XGBConfig, options, _seed(cfg)), quiet=quiet,
                        device="cuda" if device is not None and device.type == "cuda" else "cpu")


BASELINES: dict[str, Callable[..., Model]] = {
    "mlp": train_mlp,
    "mlp++": train_mlp_pp,
    "transformer": train_transformer,
    "psvm": train_psvm,
    "xgboost": train_xgboost,
}
