"""Training of every baseline: ``BASELINES[name](train, val, cfg=None, quiet=False, options=None)``.

Each trainer returns the fitted model in eval mode. The neural baselines train with TravKAN's
protocol (``model.training.fit``); P-SVM and XGBoost have their own fits, configured by
``options`` (the fields of their config dataclasses).
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Callable

from torch import nn

from ...data.table import FeatureTable
from ...errors import InputError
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
            raise InputError(f"--options: unknown option(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
        cfg = replace(cfg, **options)
    return cfg


def _train_torch(model: nn.Module, train: FeatureTable, val: FeatureTable, cfg, quiet: bool) -> nn.Module:
    fit(model, train, val, cfg if cfg is not None else TrainConfig(), quiet=quiet)
    return model.eval()


def _seed(cfg) -> int:
    return int(getattr(cfg, "seed", 0))


def train_mlp(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None):
    return _train_torch(MLP(train.feature_names, seed=_seed(cfg), **(options or {})), train, val, cfg, quiet)


def train_mlp_pp(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False, options: dict | None = None):
    return _train_torch(MLP(train.feature_names, plus=True, seed=_seed(cfg), **(options or {})), train, val, cfg, quiet)


def train_transformer(train: FeatureTable, val: FeatureTable, cfg=None, quiet: bool = False,
                      options: dict | None = None):
    """The protocol, but at learning rate ``TRANSFORMER_LR``: at the protocol's 0.005 (no warm-up) the
    encoder collapsed to predicting one class in our runs (bal. acc. 50.0 %, vs 82.7 % at 5e-4, on 2,000
    simulated cells, 3 epochs)."""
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
