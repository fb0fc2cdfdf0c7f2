"""The generated C and NumPy of an IR as models to score, time and size like any other.

``generated(ir, target)`` renders the IR's files under the export's default name; the loaders
stage them in the verify package's build cache (``cffi_build.stage_sources``) and return the
loaded model: the C through its cffi builder (with the parity flags), the NumPy module through
its loader.
"""

from __future__ import annotations

from ..emit import DEFAULT_NAMES, render
from ..verify.cffi_build import stage_sources
from ..verify.model_parity import CModel, build_c_model, load_numpy_source


def generated(ir, target: str) -> tuple[str, dict[str, str]]:
    """(name, {file name: text}) of the IR's ``target`` code, named as ``export`` names it."""
    name = DEFAULT_NAMES[ir.form]
    return name, render(ir, target, name)


def load_c(name: str, files: dict[str, str]) -> CModel:
    """NAME.c/NAME.h built through cffi; calling the result runs one ``NAME_f32_batch`` call."""
    folder = stage_sources(files)
    return build_c_model(folder / f"{name}.c", folder / f"{name}.h", name)


def load_numpy(name: str, files: dict[str, str]):
    """NAME.py executed from its rendered text (``predict_logits(X)``)."""
    return load_numpy_source(files[f"{name}.py"], name)


def c_model(ir) -> CModel:
    """The IR's generated C, built and loaded."""
    return load_c(*generated(ir, "c"))
