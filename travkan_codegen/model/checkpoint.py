"""Checkpoints: a state dict plus JSON metadata, loaded with ``torch.load(weights_only=True)``.

Only tensors, strings and plain containers are stored, so loading never runs pickled code; a
file carrying code, a corrupt file or a foreign dict is refused with one line naming the file.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import warnings
from pathlib import Path

import torch
from torch import nn

from .. import __version__
from ..atomic import atomic_path
from ..errors import InputError, param
from ..names import check_names
from .deployment import deployment_meta, set_deployment
from .registry import MODEL_TYPES

FORMAT = "travkan-codegen/checkpoint/1"


def model_meta(model: nn.Module, train_config: dict | None = None) -> dict:
    meta = dict(model.meta())
    meta["package_version"] = __version__
    meta["deployment"] = deployment_meta(model)  # intensity scales and threshold: not part of model_sha256
    if train_config is not None:
        meta["train_config"] = train_config
    return meta


def save_checkpoint(model: nn.Module, path: str | os.PathLike, train_config: dict | None = None) -> None:
    payload = {
        "format": FORMAT,
        "meta_json": json.dumps(model_meta(model, train_config), sort_keys=True),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def _empty_model(meta: dict, where: str) -> nn.Module:
    """The registry's torch family named by the metadata, built empty (no weights yet)."""
    kind = meta.get("model_type")
    family = MODEL_TYPES.get(kind) if isinstance(kind, str) else None
    if family is None or family.from_meta is None:
        raise InputError(f"{where}: unknown model_type {kind!r} in checkpoint")
    check_names(meta.get("feature_names"), f"{where}: metadata")
    return family.from_meta(meta)


def load_checkpoint(path: str | os.PathLike, arg: str | None = None) -> nn.Module:
    """Rebuild the model in eval mode; every failure is an InputError naming the file (and ``arg``,
    default the ``model`` parameter)."""
    p = Path(path)
    where = f"{arg or param('model')} {p}"
    if not p.is_file():
        raise InputError(f"{where}: no such file")
    try:
        with warnings.catch_warnings():  # a hostile pickle's protocol warning would be a second line
            warnings.simplefilter("ignore")
            obj = torch.load(p, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise InputError(f"{where}: refused, the file is not a plain-tensor checkpoint (it carries code or objects)") from None
    except Exception:  # torch raises KeyError, RuntimeError, EOFError... for garbage bytes
        raise InputError(f"{where}: not a valid travkan-codegen checkpoint (corrupt or not a torch file)") from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT or not isinstance(obj.get("state_dict"), dict):
        raise InputError(f"{where}: not a travkan-codegen checkpoint (missing format {FORMAT!r})")
    try:
        meta = json.loads(obj["meta_json"])
    except (KeyError, TypeError, json.JSONDecodeError):
        raise InputError(f"{where}: checkpoint metadata is missing or not JSON") from None
    if not isinstance(meta, dict):
        raise InputError(f"{where}: checkpoint metadata is not a JSON object")
    try:
        model = _empty_model(meta, where)
        model.load_state_dict(obj["state_dict"], strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError, IndexError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
        raise InputError(f"{where}: checkpoint does not match its metadata ({first[:200]})") from None
    _check_values(model, where)
    model.train_config = meta.get("train_config")
    set_deployment(model, meta.get("deployment"), where)
    return model.eval()


def _check_values(model: nn.Module, where: str) -> None:
    """Weights finite (NaN would flow silently into every logit) and every stored std > 0."""
    for key, value in model.state_dict().items():
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise InputError(f"{where}: checkpoint holds NaN or Inf in {key}")
        if key.rsplit(".", 1)[-1] in ("norm_std", "std") and not bool((value > 0).all()):
            raise InputError(f"{where}: checkpoint holds a normalisation std <= 0 in {key}")


def model_sha256(model: nn.Module) -> str:
    """Content hash of architecture and weights: sorted keys, floats widened to little-endian
    float64, so ``model`` and ``model.double()`` hash alike."""
    h = hashlib.sha256(json.dumps(model.meta(), sort_keys=True).encode())
    for key, value in sorted(model.state_dict().items()):
        t = value.detach().cpu().contiguous()
        arr = t.double().numpy() if t.is_floating_point() else t.numpy()
        h.update(f"{key}:{tuple(t.shape)}".encode())
        h.update(arr.astype(arr.dtype.newbyteorder("<")).tobytes())
    return h.hexdigest()
