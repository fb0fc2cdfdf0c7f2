"""Emitters: IR -> generated C / NumPy text through templates/ (see docs/codegen.md).

Library entry points: ``render(ir, target, name)`` (text per file name, nothing written) and
``export(ir, target, name, out_dir)`` (all files or none, ``write_files``); model resolution for the CLI lives in
``emit.inputs``.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..atomic import check_output, staged
from ..errors import InputError, given, param
from ..ir.manifest import DEFAULT_OOD, OOD_POLICIES, validate
from .env import check_c_identifier
from .literals import LiteralError

TARGETS = ("c", "numpy")
PRECISIONS = ("float", "fixed")  # float: the float32 and float64 paths; fixed: the integer model (emit/integer.py)
DEFAULT_NAMES = {"lite": "travkan_lite", "spline": "travkan_spline"}
DEFAULT_FIXED_NAME = "travkan_lite_fixed"


def default_name(form: str, precision: str = "float") -> str:
    return DEFAULT_FIXED_NAME if precision == "fixed" else DEFAULT_NAMES[form]


def render(ir, target: str, name: str, selftest_vectors: int = 8, spline_eval: str = "auto",
           ood: str = DEFAULT_OOD, precision: str = "float") -> dict[str, str]:
    """All files of one target, as {file name: text}; byte-deterministic for a given IR.

    ``spline_eval`` (C only): "auto", "basis" or "ppoly", see emit.plan.SPLINE_EVALS; ``ood``: the
    decision for a cell out of the model's domain, "unknown" (not traversable) or "decide";
    ``precision``: "float" (float32 and float64 entry points) or "fixed" (integer only, lite form)."""
    check_c_identifier(name)
    if target not in TARGETS:
        raise InputError(f"{given('target', repr(target))}: must be one of {', '.join(TARGETS)}")
    if ood not in OOD_POLICIES:
        raise InputError(f"{given('ood', repr(ood))}: must be one of {', '.join(OOD_POLICIES)}")
    if precision not in PRECISIONS:
        raise InputError(f"{given('precision', repr(precision))}: must be one of {', '.join(PRECISIONS)}")
    problem = validate(ir)  # an IR built in memory has not met the manifest checks yet
    if problem:
        raise InputError(f"model: invalid IR: {problem}")
    # the emitters import sympy (~0.25 s), and the CLI imports this package at every start
    from .c import emit_c
    from .integer import emit_fixed_c, emit_fixed_numpy
    from .numpy import emit_numpy

    try:
        if precision == "fixed":
            return (emit_fixed_c(ir, name, selftest_vectors, ood) if target == "c" else emit_fixed_numpy(ir, name, ood))
        if target == "c":
            return emit_c(ir, name, selftest_vectors, spline_eval, ood)
        return emit_numpy(ir, name, ood)
    except LiteralError as exc:  # e.g. coef * scale_sp beyond float32: the checks bound each factor
        raise InputError(f"model: a generated constant has no literal ({exc})") from None


def write_files(files: dict[str, str], out_dir: str | os.PathLike, arg: str | None = None) -> list[Path]:
    """Write {file name: text} into ``out_dir`` all-or-nothing: every file is staged, then all are moved."""
    arg = arg or param("out")
    out = check_output(out_dir, arg, "into")
    with staged() as s:
        folder = s.into(out, arg)
        for fname, text in files.items():
            (folder / fname).write_bytes(text.encode("utf-8"))
    return [out / fname for fname in sorted(files)]


def export(ir, target: str, name: str, out_dir: str | os.PathLike, selftest_vectors: int = 8,
           spline_eval: str = "auto", ood: str = DEFAULT_OOD, precision: str = "float") -> list[Path]:
    """Render first (a failure writes nothing), then write every file (``write_files``)."""
    return write_files(render(ir, target, name, selftest_vectors, spline_eval, ood, precision), out_dir)
