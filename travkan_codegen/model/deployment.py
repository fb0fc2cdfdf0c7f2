"""What a trained model carries besides its weights, for use on a robot: the intensity scales its
training features were built at (data/intensity.py) and its operating threshold on the margin
logit1 - logit0 (chosen on validation data by ``model/threshold.py``; 0 is the argmax).

Every family keeps them as the attributes ``intensity_scales`` and ``threshold`` and stores them in
its file as the JSON object ``deployment_meta`` returns; a model file written before they existed
reads as scale 1 (raw channel values) and threshold 0.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from ..data.intensity import Scales, check_same, scales_for
from ..errors import InputError, param
from .limits import F32_MAX

KEYS = ("intensity_scales", "threshold", "operating_point")


def threshold_problem(t: Any) -> str | None:
    """Why ``t`` cannot be a model's operating threshold, or None. The generated C compares the float
    margin with a float32 constant: the threshold must be a float32 value (train writes those), else
    a float and a double comparison of one margin could disagree. Model files and manifests alike."""
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) or abs(t) > F32_MAX:
        return "is not a finite number inside the float32 range"
    if float(np.float32(t)) != float(t):
        return "is not a float32 value (train writes float32 thresholds)"
    return None


def model_scales(model: Any) -> Scales:
    """The intensity scale of every channel the features of a model (or an IR manifest) use."""
    names = model.model.feature_names if hasattr(model, "normalization") else model.feature_names
    return scales_for(names, getattr(model, "intensity_scales", None), "model")


def model_threshold(model: Any) -> float:
    """The model's operating threshold on the margin (0 where it carries none)."""
    value = getattr(model, "threshold", None)
    return 0.0 if value is None else float(value)


def model_operating_point(model: Any) -> float | None:
    """The untraversable recall its threshold was chosen for (``train``'s ``operating_point``), or None:
    the threshold maximises balanced accuracy (model/threshold.py)."""
    return getattr(model, "operating_point", None)


def deployment_meta(model: Any) -> dict[str, Any]:
    """{"intensity_scales": {...}, "threshold": t[, "operating_point": r]}, as every model file stores it."""
    r = model_operating_point(model)
    return {"intensity_scales": model_scales(model), "threshold": model_threshold(model),
            **({} if r is None else {"operating_point": float(r)})}


def set_deployment(model: Any, meta: Mapping[str, Any] | None, where: str) -> None:
    """Attach the stored scales and threshold (missing: the legacy 1 and 0); bad values are an
    InputError naming ``where``."""
    if meta is not None and not isinstance(meta, Mapping):
        raise InputError(f"{where}: its deployment metadata is not an object")
    meta = dict(meta or {})
    threshold = meta.get("threshold", 0.0)
    problem = threshold_problem(threshold)
    if problem:
        raise InputError(f"{where}: its threshold {threshold!r} {problem}")
    scales = meta.get("intensity_scales")
    if scales is not None and not isinstance(scales, dict):
        raise InputError(f"{where}: its intensity_scales is not an object")
    r = meta.get("operating_point")
    if r is not None and (isinstance(r, bool) or not isinstance(r, (int, float)) or not 0.0 < r <= 1.0):
        raise InputError(f"{where}: its operating_point {r!r} is not a recall in (0, 1]")
    model.intensity_scales = scales_for(model.feature_names, scales, where)
    model.threshold = float(threshold)
    model.operating_point = None if r is None else float(r)


def check_table_scales(model: Any, table_scales: Mapping[str, float], where: str, model_arg: str,
                       cross_sensor: bool | None = None) -> None:
    """Refuse a table (or scans) at another intensity scale than the model was trained at, unless
    ``cross_sensor`` (``cross_sensor``: the user asserts both scales are right, so the
    [0, 1] features compare); None: the command has no such flag."""
    if cross_sensor:
        return
    hint = " (rebuild it with the model's scale" + (f", or pass {param('cross_sensor')} if both scales are right)"
                                                    if cross_sensor is not None else ")")
    check_same(model_scales(model), table_scales, where, model_arg, hint)
