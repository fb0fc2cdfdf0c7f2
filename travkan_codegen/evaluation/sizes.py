"""How big each model is: learned numbers, bytes of its saved file, bytes of its object code.

Parameter counts count learned numbers only (torch parameters, not buffers such as the
normaliser; XGBoost tree nodes; P-SVM support vectors, duals, normaliser and PCA; in an IR,
spline coefficients and scales, symbolic parameters and non-zero biases).
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path
from typing import Callable, Sequence

from torch import nn

from ..model.registry import Model
from ..verify.cffi_build import compile_object, stage_sources


def n_parameters(model: Model) -> int:
    if isinstance(model, nn.Module):
        return int(sum(p.numel() for p in model.parameters()))
    return model.n_parameters()


def ir_parameters(ir) -> int:
    """Learned numbers in a manifest (see the module docstring)."""
    n = 0
    for layer in ir.layers:
        n += sum(1 for b in layer.bias if b != 0.0)
        for e in layer.edges:
            n += len(e.coef) + 2 if hasattr(e, "coef") else len(getattr(e, "params", {}))
    return n


def file_size(save: Callable[[Path], None], suffix: str) -> int:
    """Bytes of the file ``save(path)`` writes (a model saved in its family's format)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"model{suffix}"
        save(path)
        return path.stat().st_size


def object_size(files: dict[str, str], c_name: str, extra: Sequence[str] = ()) -> int | None:
    """text + data bytes of the generated ``c_name`` compiled alone with the parity flags (and
    ``extra``: a peer runtime's include folder), what firmware links; None where no compiler or
    ``size`` tool runs."""
    c_path = stage_sources(files) / c_name
    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / c_path.with_suffix(".o").name
        try:
            compile_object(c_path, obj, extra=extra)
            fields_ = subprocess.run(["size", str(obj)], check=True, capture_output=True, text=True).stdout.split("\n")[1]
            text, data = fields_.split()[:2]
            return int(text) + int(data)
        except (OSError, RuntimeError, subprocess.CalledProcessError, IndexError, ValueError):
            return None


def human_bytes(n: int | None) -> str:
    if n is None:
        return "—"
    for unit, scale in (("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} B"
