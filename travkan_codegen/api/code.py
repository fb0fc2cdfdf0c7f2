"""The pipeline's last stages as functions: load a model or Lite, export code, compile it, verify parity.

``export`` writes dependency-free C or NumPy; ``compile`` builds the generated C with the parity
flags and loads it through cffi (``Compiled.predict_proba``), as emlearn's converted models run
their C; ``verify`` returns the parity matrix of ``travkan-codegen verify`` as data.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from ..atomic import check_output
from ..errors import InputError, given, param
from ..ir.manifest import DEFAULT_OOD, IR
from .objects import Compiled, Lite, Model

PathLike = Union[str, os.PathLike]


def _is_path(value) -> bool:
    return isinstance(value, (str, os.PathLike))


def load(path: PathLike) -> Model | Lite:
    """A saved model (TravKAN or baseline checkpoint, XGBoost JSON, P-SVM .npz) or a Lite manifest,
    told apart by content, not by suffix. Every check of the stage readers applies.

    >>> lite = tk.load("lite.json"); model = tk.load("model.pt")           # doctest: +SKIP
    """
    from ..model.baselines.psvm import PSVM
    from ..model.baselines.xgb import XGBModel
    from ..model.checkpoint import load_checkpoint

    p, where = Path(path), given("path", path)
    if not p.is_file():
        raise InputError(f"{where}: no such file")
    try:
        with open(p, "rb") as fh:
            head = fh.read(64)
    except OSError as exc:
        raise InputError(f"{where}: cannot read ({exc.strerror or exc.__class__.__name__})") from None
    if head.startswith(b"PK"):  # a zip: torch's checkpoint archive or NumPy's .npz
        try:
            with zipfile.ZipFile(p) as z:
                torch_archive = any(n.endswith("data.pkl") for n in z.namelist())
        except (OSError, zipfile.BadZipFile):
            raise InputError(f"{where}: not a readable model archive") from None
        return Model(load_checkpoint(p, param("path")) if torch_archive else PSVM.load(p, param("path")))
    if head.lstrip().startswith(b"{"):
        if _is_manifest(p):
            ir = IR.from_json(p, param("path"))
            if ir.form != "lite":
                raise InputError(f"{where}: a spline-form manifest; load the checkpoint it came from")
            return Lite(ir)
        return Model(XGBModel.load(p, param("path")))
    raise InputError(f"{where}: neither a model file nor a Lite manifest")


def _is_manifest(path: Path) -> bool:
    """Whether a JSON file declares an IR format (read up to the IR's own size limit, then parsed)."""
    from ..ir.manifest import MAX_BYTES

    if path.stat().st_size > MAX_BYTES:
        return False  # an XGBoost model may be larger; IR.from_json would refuse the size anyway
    return b'"travkan-ir/' in path.read_bytes()


def _ir(model_or_lite, what: str = "model_or_lite") -> IR:
    """The IR to emit: a Lite's manifest, a TravKAN Model's exact spline form, or an IR as given."""
    from ..ir.lowering import ir_from_model

    if isinstance(model_or_lite, Lite):
        return model_or_lite.ir
    if isinstance(model_or_lite, IR):
        return model_or_lite
    module = model_or_lite.module if isinstance(model_or_lite, Model) else model_or_lite
    if not hasattr(module, "layers") or not hasattr(module, "grid_size"):
        raise InputError(f"{param(what)}: code is generated for TravKAN and its Lite, not for "
                         f"{type(module).__name__}")
    return ir_from_model(module, arg=param(what))


def export(model_or_lite: Model | Lite | IR, target: str = "c", out: PathLike = "generated", name: str | None = None,
           *, precision: str = "float", with_features: bool = False, features_name: str = "travkan", selftest_vectors: int = 8,
           spline_eval: str = "auto", ood: str = DEFAULT_OOD, intensity_scale: float | None = None,
           reflectivity_scale: float | None = None) -> list[Path]:
    """Write dependency-free code into the folder ``out``: ``target`` c (NAME.c, NAME.h) or numpy (NAME.py).

    A Lite is emitted in its symbolic form, a TravKAN Model in its exact spline form; ``name``
    prefixes every C symbol (default travkan_lite / travkan_spline, travkan_lite_fixed). ``precision``
    "float": the C holds float32 and float64 entry points both; "fixed": the Lite as integer-only C and
    NumPy, bit-exact, with a proved error bound (docs/fixed-point.md). ``ood`` decides a cell beyond the model's input domain: "unknown" (never
    traversable, the default) or "decide" (flagged either way). ``with_features`` adds the C feature extractor
    FEATURES_NAME_features.c/.h (``features_name``; ``intensity_scale``/``reflectivity_scale`` bake
    another sensor's full scales into it). Returns the written paths; nothing is written on error.

    >>> tk.export(lite, target="c", out="gen")                              # doctest: +SKIP
    [PosixPath('gen/travkan_lite.c'), PosixPath('gen/travkan_lite.h')]
    """
    from ..data.grid import PolarGrid
    from ..data.intensity import PARAMS, check_scale
    from ..emit import default_name, render, write_files
    from ..emit.env import check_c_identifier
    from ..emit.features import render_features

    ir = _ir(model_or_lite)
    if precision == "fixed" and with_features:
        raise InputError(f"{param('with_features')}: its scan classifier calls a float model's logits; export the "
                         f"extractor with {given('precision', 'float')} (its features feed NAME_quantize_f32 of the "
                         "fixed model)")
    name = check_c_identifier(default_name(ir.form, precision) if name is None else name, param("name"))
    if not 0 <= selftest_vectors <= 4096:
        raise InputError(f"{given('selftest_vectors', selftest_vectors)}: must be in 0..4096")
    if with_features and target != "c":
        raise InputError(f"{param('with_features')}: the feature extractor exists for {param('target')} c only")
    features_name = check_c_identifier(features_name, param("features_name"))
    check_output(out, param("out"), "into")
    overrides = {p: check_scale(v, param(PARAMS[p])) for p, v in (("rem", intensity_scale),
                                                                  ("refl", reflectivity_scale)) if v is not None}
    if overrides and not with_features:
        raise InputError(f"{param(PARAMS[next(iter(overrides))])}: only with {param('with_features')} (the model "
                         "itself has no scale)")
    files = render(ir, target, name, selftest_vectors, spline_eval, ood, precision)
    if with_features:
        files.update(render_features(features_name, PolarGrid(), None, ir, overrides, ood))
    return write_files(files, out, param("out"))


def compile(model_or_lite: Model | Lite | IR, name: str | None = None, precision: str = "f64",
            ood: str = DEFAULT_OOD) -> Compiled:
    """Build the generated C of ``model_or_lite`` (C99, the parity flags) and load it through cffi.

    ``Compiled.predict_proba(X)`` runs one ``NAME_f64_batch`` call (``precision="f32"``: the
    float32 entry point the robot runs); ``.predict(X)`` the C's own classifier at the model's
    threshold and the ``ood`` policy (``export``); ``.save(folder)`` writes the sources. Needs gcc.

    >>> c = tk.compile(lite); c.predict_proba(X)                            # doctest: +SKIP
    """
    from ..emit import DEFAULT_NAMES, render
    from ..emit.env import check_c_identifier
    from ..verify.cffi_build import require_compiler, stage_sources
    from ..verify.model_parity import build_c_model

    if precision not in ("f32", "f64"):
        raise InputError(f"{given('precision', repr(precision))}: must be 'f32' or 'f64'")
    ir = _ir(model_or_lite)
    name = check_c_identifier(DEFAULT_NAMES[ir.form] if name is None else name, param("name"))
    require_compiler()
    files = render(ir, "c", name, ood=ood)
    folder = stage_sources(files)
    return Compiled(name, files, build_c_model(folder / f"{name}.c", folder / f"{name}.h", name), precision)


@dataclass
class ParityReport:
    """The parity matrix of the generated code: one ``ParityRow`` (check, n, measured, bound, unit) per check."""

    rows: list

    @property
    def ok(self) -> bool:
        """Every check within its bound."""
        return all(r.ok for r in self.rows)

    @property
    def failures(self) -> list:
        """The rows outside their bounds."""
        return [r for r in self.rows if not r.ok]

    def table(self) -> str:
        """The matrix as ``travkan-codegen verify`` prints it."""
        from ..verify.model_parity import format_table

        return format_table(self.rows)


def _sources(model, lite):
    """The model and manifest to verify: paths (or None: the packaged default) resolved as the CLI does,
    or objects, checked to belong together."""
    from ..emit.inputs import Sources, resolve
    from ..ir.lowering import check_model_hash

    if (model is None or _is_path(model)) and (lite is None or _is_path(lite)):
        return resolve(None if model is None else str(model), None if lite is None else str(lite), "both")
    module = model.module if isinstance(model, Model) else model
    if module is None or _is_path(module):
        module = resolve(None if module is None else str(module), None, "spline").model
    ir = lite.ir if isinstance(lite, Lite) else IR.from_json(lite, param("lite")) if _is_path(lite) else lite
    if ir is not None:
        check_model_hash(ir, module, arg=param("lite"))
    return Sources(module, ir, param("model"), param("lite"))


def verify(model: Model | PathLike | None = None, lite: Lite | PathLike | None = None, data=None,
           max_cells: int = 5000) -> ParityReport:
    """Compile the generated C (cffi) and check parity with torch; the report as data (``.ok``, ``.rows``).

    The spline form of ``model`` (default: the packaged model) against torch float64/float32, at
    knots, extreme and non-finite inputs, the self-test and the ABI build; with a Lite (default: the
    packaged one) its C and NumPy against the IR's sympy reference. ``data`` (a FeatureTable or path)
    gives the cells, at most ``max_cells`` (default: 2000 synthetic cells).

    >>> report = tk.verify(model, lite, data="t_test.npz"); report.ok      # doctest: +SKIP
    """
    from ..data.table import FeatureTable, check_feature_names, load_table
    from ..verify import cffi_build
    from ..verify import model_parity as parity

    cffi_build.require_compiler()
    if max_cells < 1:
        raise InputError(f"{given('max_cells', max_cells)}: must be >= 1")
    src = _sources(model, lite)
    if data is None:
        mean = src.model.norm_mean.detach().double().numpy()
        std = src.model.norm_std.detach().double().numpy()
        X = mean + std * np.random.default_rng(0).normal(0.0, 1.5, (2000, mean.size))
    else:
        table = data if isinstance(data, FeatureTable) else load_table(data, arg=param("data"))
        check_feature_names(src.model.feature_names, table.feature_names, given("data", data if _is_path(data) else None))
        X = table.X[:max_cells].astype(np.float64)
    with tempfile.TemporaryDirectory(prefix="tk_verify_") as tmp:
        rows = parity.parity_rows(src.model, src.spline_ir(), src.lite, X, Path(tmp))
    return ParityReport(rows)
