"""Resolve what to emit: the model checkpoint and/or the lite manifest, defaults included.

The default model is the packaged ``travkan_codegen.default_model`` (train/default/model.pt and
lite.json), so an installed wheel can export without arguments.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import InputError, given, param
from ..ir.lowering import check_model_hash, extrapolation, ir_from_model
from ..ir.manifest import IR
from ..model.checkpoint import load_checkpoint


def default_model_dir() -> Path:
    return Path(str(resources.files("travkan_codegen.default_model")))


@dataclass
class Sources:
    model: object | None      # the TravKAN, when known
    lite: IR | None           # the lite manifest, when known
    model_arg: str
    lite_arg: str

    def spline_ir(self) -> IR:
        if self.model is None:
            raise InputError(f"{self.model_arg}: the spline form needs the trained model")
        return ir_from_model(self.model, arg=self.model_arg)

    def lite_ir(self) -> IR:
        if self.lite is None:
            raise InputError(f"{self.lite_arg}: the lite form needs a symbolic manifest (travkan-codegen symbolic)")
        return self.lite


def resolve(model_path: str | None, lite_path: str | None, need: str) -> Sources:
    """Load what ``need`` ('spline', 'lite' or 'both') requires; refuse a manifest from another model.

    Without ``model`` (and, for lite, without ``lite``) the packaged default model is used; the hash
    check runs whenever both a model and a manifest are known.
    """
    defaults = default_model_dir()
    model = lite = None
    model_arg = given("model", model_path) if model_path else f"default model {defaults / 'model.pt'}"
    lite_arg = given("lite", lite_path) if lite_path else f"default manifest {defaults / 'lite.json'}"
    use_default_model = model_path is None and (need != "lite" or lite_path is None)
    if model_path is not None:
        model = load_checkpoint(model_path, arg=param("model"))
    elif use_default_model:
        if not (defaults / "model.pt").is_file():
            raise InputError(f"{param('model')}: not given and no default model is packaged ({defaults / 'model.pt'} "
                             f"is absent); train one (train/make_default.sh) or pass {param('model')}")
        model = load_checkpoint(defaults / "model.pt", arg="default model")
    if model is not None and not hasattr(model, "layers"):
        raise InputError(f"{model_arg}: not a TravKAN checkpoint (model_type {model.meta().get('model_type')!r})")
    parent = None if model is None else extrapolation(model)  # migrates a format-1/2 manifest of this model
    if need in ("lite", "both"):
        if lite_path is not None:
            lite = IR.from_json(lite_path, arg=param("lite"), parent=parent)
        elif (defaults / "lite.json").is_file():
            lite = IR.from_json(defaults / "lite.json", arg="default manifest", parent=parent)
        elif need == "lite":
            raise InputError(f"{param('lite')}: not given and no default manifest is packaged ({defaults / 'lite.json'} is absent)")
    if model is not None and lite is not None:
        check_model_hash(lite, model, arg=lite_arg)
    return Sources(model, lite, model_arg, lite_arg)
