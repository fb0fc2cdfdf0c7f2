"""P(traversable) per valid cell of a scan: by the Python path (features.py, then the torch model or
the Lite manifest's NumPy reference) or by the generated C (feature extractor + model, built
through cffi) over the points, as the robot will compute it; and the decision at the model's
operating threshold on the margin logit1 - logit0 (model/deployment.py; 0 where it carries none),
never traversable for a cell outside the model's domain (ir/monitor.py: unknown, as the generated
code's default out-of-domain policy decides).
A scan must be at the intensity scale the model was trained at, unless the map is ``cross_sensor``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..data.features import EIGEN_CONVENTIONS, FEATURE_SETS, compute_features, feature_names, scan_scales
from ..data.grid import Binning, PolarGrid
from ..data.scan import Scan
from ..emit.c import emit_c
from ..emit.inputs import default_model_dir
from ..errors import InputError, given, param
from ..ir.lowering import ir_from_model
from ..ir.manifest import IR
from ..ir.monitor import Monitor
from ..ir.reference import forward
from ..model.checkpoint import load_checkpoint
from ..model.deployment import check_table_scales, model_scales, model_threshold
from ..verify.feature_parity import build
from ..verify.cffi_build import require_compiler

C_MODEL = "tkmap_model"  # symbol prefix of the model compiled beside the extractor
C_FEATURES = "tkmap"


@dataclass(frozen=True)
class ModelSpec:
    """Which model to map with (picklable, so pool workers can load it themselves)."""

    model: str | None = None  # a checkpoint (.pt)
    lite: str | None = None  # a Lite manifest (.json)

    def label(self) -> str:
        return Path(self.lite).name + " (Lite)" if self.lite else Path(self.model or "default model").name


def feature_spec(names: list[str], arg: str) -> tuple[str, str]:
    """(feature set, eigenvalue convention) whose columns are ``names``."""
    for feature_set in FEATURE_SETS:
        for eigen in EIGEN_CONVENTIONS:
            if feature_names(feature_set, eigen) == names:
                return feature_set, eigen
    raise InputError(f"{arg}: its {len(names)} features ({', '.join(names[:3])}, ...) are not a feature set "
                     f"this tool computes ({', '.join(FEATURE_SETS)})")


class Predictor:
    """The Python path: margins of a checkpoint (torch, float32 as the tables) or a Lite manifest."""

    def __init__(self, spec: ModelSpec):
        if spec.model is not None and spec.lite is not None:
            raise InputError(f"{param('model')}/{param('lite')}: give one of them, not both")
        self.spec = spec
        self.model = self.ir = None
        if spec.lite is not None:
            self.arg = given("lite", spec.lite)
            self.ir = IR.from_json(spec.lite, arg=param("lite"))
            names, source = list(self.ir.model.feature_names), self.ir
        else:
            path = spec.model if spec.model is not None else default_model_dir() / "model.pt"
            self.arg = given("model", path) if spec.model is not None else f"default model {path}"
            if spec.model is None and not Path(path).is_file():
                raise InputError(f"{param('model')}: not given and no default model is packaged ({path} is absent)")
            self.model = load_checkpoint(path, arg=param("model"))
            names, source = list(self.model.feature_names), self.model
        self.feature_set, self.eigen = feature_spec(names, self.arg)
        self.threshold = model_threshold(source)
        self.source = source
        self.monitor = Monitor.of(source, spec.label())  # None: a model without a domain (a baseline)

    def check_scan(self, scan: Scan, cross_sensor: bool) -> dict[str, float]:
        """The scan's intensity scales, refused where they differ from the model's (unless ``cross_sensor``)."""
        scales = scan_scales(scan, self.feature_set)
        check_table_scales(self.source, scales, f"{scan.source}", self.arg, cross_sensor)
        return scales

    def margins(self, X: np.ndarray) -> np.ndarray:
        """logit1 - logit0 (float64 [m]) of float32 feature rows [m, d]."""
        if X.shape[0] == 0:
            return np.empty(0)
        if self.ir is not None:
            logits, _ = forward(self.ir, X.astype(np.float64))
        else:
            with torch.no_grad():
                logits = self.model(torch.from_numpy(np.ascontiguousarray(X, dtype=np.float32))).double().numpy()
        return logits[:, 1] - logits[:, 0]

    def cells(self, scan: Scan, grid: PolarGrid) -> tuple[np.ndarray, np.ndarray, Binning, np.ndarray]:
        """(valid cell ids, margins, the binning, whether each valid cell is outside the model's
        domain) of one scan by the Python path."""
        binning = grid.bin(scan.xyz)
        ids, X = compute_features(scan, grid, self.feature_set, eigen=self.eigen, binning=binning)
        X = X.astype(np.float32)
        outside = self.monitor.outside(X) if self.monitor is not None else np.zeros(ids.size, dtype=bool)
        return ids, self.margins(X), binning, outside

    def model_ir(self):
        """The IR the C backend emits: the Lite manifest, or the checkpoint's exact spline form."""
        if self.ir is not None:
            return self.ir
        if not hasattr(self.model, "layers"):
            raise InputError(f"{given('backend', 'c')}: {self.arg} is not a TravKAN (no C emitter for model_type "
                             f"{self.model.meta().get('model_type')!r}); use {given('backend', 'torch')}")
        return ir_from_model(self.model)


class CBackend:
    """The generated C feature extractor and model in one cffi module, fed float32 points
    (x, y, z, remission[, reflectivity]) as a robot's driver hands them over."""

    def __init__(self, predictor: Predictor, grid: PolarGrid, intensity_scales: dict[str, float] | None = None):
        """``intensity_scales``: the full scales baked into the extractor (default: the model's)."""
        require_compiler()
        ir = predictor.model_ir()
        self.fn = f"{C_MODEL}_f32_batch"
        self.scales = intensity_scales if intensity_scales is not None else model_scales(ir)
        self.lib = build(C_FEATURES, grid, None, ir, model_sources=emit_c(ir, C_MODEL), model_functions=(self.fn,),
                         intensity_scales=self.scales)

    def cells(self, scan: Scan) -> tuple[np.ndarray, np.ndarray]:
        """(valid cell ids, P(traversable) float32) of one scan as the C computes them."""
        channels = [scan.remission] + ([scan.reflectivity] if self.lib.stride == 5 else [])
        if self.lib.stride == 5 and scan.reflectivity is None:
            raise InputError(f"{scan.source}: the model needs a reflectivity channel, which this scan lacks")
        points = self.lib.points(scan.xyz, *channels, dtype=np.float32)
        rc, prob, valid, _ = self.lib.classify(points, self.fn)
        if rc < 0:
            raise InputError(f"{scan.source}: the C extractor refused the scan (error {rc})")
        ids = np.flatnonzero(valid)
        return ids, prob[ids].astype(np.float32)


def sigmoid(margin: np.ndarray | float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.asarray(margin, dtype=np.float64)))
