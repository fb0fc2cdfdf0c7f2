"""Saving and loading a model of any family; the file suffix picks the format.

Torch families are checkpoints (``model.checkpoint``), XGBoost a JSON container, P-SVM an ``.npz``
of arrays; ``registry.SUFFIX`` names each family's suffix.
"""

from __future__ import annotations

import os
from pathlib import Path

from torch import nn

from ..errors import InputError, param
from .baselines.psvm import PSVM
from .baselines.xgb import XGBModel
from .checkpoint import load_checkpoint, save_checkpoint
from .registry import SUFFIX, Model, model_type


def save_model(model: Model, path: str | os.PathLike, train_config: dict | None = None, arg: str | None = None) -> None:
    """Write ``model`` in its family's format; the suffix of ``path`` must match (``SUFFIX``)."""
    kind = model_type(model)
    if Path(path).suffix != SUFFIX[kind]:
        raise InputError(f"{arg or param('out')} {path}: a {kind} model is saved as a {SUFFIX[kind]} file")
    if isinstance(model, nn.Module):
        save_checkpoint(model, path, train_config)
    else:
        model.save(path)


def load_model(path: str | os.PathLike, arg: str | None = None) -> Model:
    """Load any model this package writes; the suffix picks the reader, errors name the file."""
    p, arg = Path(path), arg or param("models")
    readers = {".pt": lambda: load_checkpoint(p, arg), ".json": lambda: XGBModel.load(p, arg),
               ".npz": lambda: PSVM.load(p, arg)}
    if p.suffix not in readers:
        raise InputError(f"{arg} {p}: unknown model file type {p.suffix!r} (expected .pt, .json or .npz)")
    return readers[p.suffix]()
