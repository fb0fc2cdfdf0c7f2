"""The embedded peers: what a firmware team would ship instead of TravKAN-Lite, as C.

* ``tl2cgen_xgboost``: the XGBoost baseline (its recipe: early stopping on the validation table),
  compiled to C by tl2cgen through treelite;
* ``emlearn_mlp``: a scikit-learn MLP (ReLU, ``MLP_HIDDEN``) on the z-scores our models see,
  early-stopped on the validation table, converted to C by emlearn.

Each peer's generated C is built with our C's flags (``FLAGS_PARITY``) through verify's cffi
builder, beside a fixed batch loop (templates/verify/peer_*.c) so that one call classifies a
whole frame, as ``NAME_f32_batch`` does for ours. The packages are the optional ``peers`` extra
(``pip install 'travkan-codegen[peers]'``); without them the entry points raise ``NotMeasured``
naming the missing package. Each peer also has its Python reference (``xgboost_margin``,
``MLPPeer.proba``) that its C must agree with.
"""

from __future__ import annotations

import copy
import importlib
import os
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Callable

import numpy as np
import torch

from ..data.table import FeatureTable
from ..emit.env import templates_dir
from ..model.baselines.xgb import XGBModel
from ..model.kan import normalization_stats
from ..verify.cffi_build import build_cffi, cdef_of, stage_sources
from .runners import NotMeasured
from .sizes import object_size

EXTRA = "pip install 'travkan-codegen[peers]'"
MLP_HIDDEN = (32, 16)  # two ReLU layers, ~1.5 k weights at d = 29: a network a microcontroller runs per cell
MLP_MAX_EPOCHS = 200
MLP_PATIENCE = 10


def require(package: str) -> ModuleType:
    """Import an optional peer package, or NotMeasured saying how to install it. NumPy's
    floating-point error handling is kept as it was: importing emlearn 0.23.2 sets
    ``numpy.seterr(all='raise')`` for the whole process (emlearn/bayes.py)."""
    errors = np.geterr()
    try:
        return importlib.import_module(package)
    except ImportError:
        raise NotMeasured(f"{package} not installed (optional peer: {EXTRA})") from None
    finally:
        np.seterr(**errors)


@dataclass
class CompiledPeer:
    """A peer's generated C, built and loaded; ``bind`` prepares one batch call over a frame."""

    name: str  # bench id: tl2cgen_xgboost / emlearn_mlp
    lib: Any
    ffi: Any
    entry: str  # the batch function (templates/verify/peer_*.h)
    n_in: int  # features per row
    leading: tuple  # arguments before (x, out, n): emlearn's normaliser and feature count
    probability: bool  # the C returns P(traversable), not a margin
    n_params: int
    size_bytes: int | None
    sources: Path  # the staged folder: the peer's generated C and the glue
    extra: dict = field(default_factory=dict)

    def bind(self, X: np.ndarray) -> tuple[Callable[[], int], np.ndarray]:
        """(call, out): ``call()`` runs ONE batch over ``X`` into ``out``; buffers are made here, once.
        The C reads ``n_in`` floats per row, so any other width is refused before it runs."""
        X = np.ascontiguousarray(X, dtype=np.float32)
        if X.ndim != 2 or X.shape[1] != self.n_in:
            raise ValueError(f"{self.name}: expects rows of {self.n_in} features, got an array of shape {X.shape}")
        out = np.empty(X.shape[0], dtype=np.float32)
        xp, op = self.ffi.from_buffer("float[]", X), self.ffi.from_buffer("float[]", out, require_writable=True)
        fn, lead, n = getattr(self.lib, self.entry), self.leading, X.shape[0]
        return (lambda: fn(*lead, xp, op, n)), out

    def outputs(self, X: np.ndarray) -> np.ndarray:
        """The C's float32 output per row (margin, or P(traversable))."""
        call, out = self.bind(X)
        if call() != 0:
            raise RuntimeError(f"{self.entry} rejected a {np.shape(X)} input")
        return out

    def scores(self, X: np.ndarray) -> np.ndarray:
        """float64 per row, > 0 predicts traversable (a probability is shifted by one half)."""
        out = self.outputs(X).astype(np.float64)
        return out - 0.5 if self.probability else out


@contextmanager
def _working_dir(path: str):
    """emlearn's ``convert`` compiles a test program under ./tmp (a fixed folder of its
    CompiledClassifier): run it elsewhere, so nothing lands in the caller's working directory."""
    previous = os.getcwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(previous)


def _glue(name: str) -> dict[str, str]:
    folder = templates_dir() / "verify"
    return {f"{name}{ext}": (folder / f"{name}{ext}").read_text() for ext in (".c", ".h")}


def _build(glue: str, model_c: str, files: dict[str, str], include_dirs: tuple[str, ...] = ()):
    """(lib, ffi, object size of ``model_c``, staged folder): the peer's sources and glue staged,
    built and loaded."""
    texts = {**files, **_glue(glue)}
    folder = stage_sources(texts)
    ffi, lib, _ = build_cffi([folder / model_c, folder / f"{glue}.c"], [folder / f"{glue}.h"],
                             cdef_of(texts[f"{glue}.h"], glue), tag=glue, include_dirs=include_dirs)
    extra = tuple(arg for d in include_dirs for arg in ("-I", d))
    return lib, ffi, object_size(texts, model_c, extra), folder


# --- tl2cgen: XGBoost as C --------------------------------------------------------------------
def xgboost_margin(model: XGBModel, X: np.ndarray) -> np.ndarray:
    """xgboost's own float32 margin of the used trees: the reference the tl2cgen C must match."""
    return np.asarray(model.booster.inplace_predict(np.ascontiguousarray(X, dtype=np.float32),
                                                    iteration_range=(0, model.n_trees), predict_type="margin"))


def tl2cgen_xgboost(model: XGBModel) -> CompiledPeer:
    """The model's used trees (``n_trees``: early stopping's best iteration) as tl2cgen C, default
    code-generation parameters (what a firmware team gets without tuning)."""
    tl2cgen, treelite = require("tl2cgen"), require("treelite")
    forest = treelite.frontend.from_xgboost(model.booster[: model.n_trees])
    with tempfile.TemporaryDirectory() as tmp:
        tl2cgen.generate_c_code(forest, dirpath=tmp, params={})
        files = {name: (Path(tmp) / name).read_text() for name in ("main.c", "header.h")}
    lib, ffi, size, folder = _build("peer_tl2cgen", "main.c", files)
    return CompiledPeer("tl2cgen_xgboost", lib, ffi, "peer_tl2cgen_f32_batch", len(model.feature_names), (), False,
                        model.n_parameters(), size, folder, {"trees": model.n_trees, "size": "object code text+data",
                                                             "peer": f"tl2cgen {tl2cgen.__version__}, treelite {treelite.__version__}"})


# --- emlearn: an MLP as C ---------------------------------------------------------------------
@dataclass
class MLPPeer:
    """A scikit-learn MLP on z = (x - mean) * inv_std (float32, as the C computes it)."""

    clf: Any  # sklearn.neural_network.MLPClassifier
    mean: np.ndarray
    inv_std: np.ndarray
    epochs: int

    def z(self, X: np.ndarray) -> np.ndarray:
        return (np.asarray(X, dtype=np.float32) - self.mean) * self.inv_std

    def proba(self, X: np.ndarray) -> np.ndarray:
        """scikit-learn's P(traversable): the reference the emlearn C must match."""
        return self.clf.predict_proba(self.z(X))[:, 1]

    def n_parameters(self) -> int:
        return int(sum(w.size for w in self.clf.coefs_) + sum(b.size for b in self.clf.intercepts_))


def train_mlp_peer(train: FeatureTable, val: FeatureTable, hidden: tuple[int, ...] = MLP_HIDDEN, seed: int = 0,
                   max_epochs: int = MLP_MAX_EPOCHS, patience: int = MLP_PATIENCE) -> MLPPeer:
    """Adam epochs (``partial_fit``) until the validation log-loss has not improved for
    ``patience`` epochs; the best epoch's weights are kept (the protocol's early stopping)."""
    from sklearn.metrics import log_loss  # scikit-learn (a dependency) is imported by the peer's trainer only
    from sklearn.neural_network import MLPClassifier

    mean, std = (t.numpy().astype(np.float32) for t in normalization_stats(torch.from_numpy(train.X.astype(np.float64))))
    peer = MLPPeer(MLPClassifier(hidden_layer_sizes=hidden, random_state=seed), mean,
                   (1.0 / std).astype(np.float32), 0)
    Z, Zv = peer.z(train.X), peer.z(val.X)
    best, best_state, stale = np.inf, None, 0
    for epoch in range(1, max_epochs + 1):
        peer.clf.partial_fit(Z, train.y, classes=np.array([0, 1]))
        loss = log_loss(val.y, peer.clf.predict_proba(Zv), labels=[0, 1])
        if loss < best:
            best, best_state, stale, peer.epochs = loss, copy.deepcopy(peer.clf), 0, epoch
        else:
            stale += 1
            if stale >= patience:
                break
    peer.clf = best_state
    return peer


def emlearn_mlp(peer: MLPPeer) -> CompiledPeer:
    """The MLP as emlearn C (``convert(..., method='inline')``, saved as emlearn_mlp.c). emlearn
    0.23.2 writes its layer tables run by eml_net.h: its ``inference=['inline']`` writer fails
    for float networks, and ``convert`` itself generates this form."""
    emlearn = require("emlearn")
    with tempfile.TemporaryDirectory() as tmp, _working_dir(tmp):
        c = emlearn.convert(peer.clf, method="inline")
        files = {"emlearn_mlp.c": c.save(name="emlearn_mlp")}
    lib, ffi, size, folder = _build("peer_emlearn", "emlearn_mlp.c", files, (str(emlearn.includedir),))
    d = len(peer.mean)  # from_buffer keeps the arrays alive as long as the pointers
    lead = tuple(ffi.from_buffer("float[]", np.ascontiguousarray(a)) for a in (peer.mean, peer.inv_std)) + (d,)
    return CompiledPeer("emlearn_mlp", lib, ffi, "peer_emlearn_f32_batch", d, lead, True, peer.n_parameters(), size,
                        folder, {"hidden": list(peer.clf.hidden_layer_sizes), "epochs": peer.epochs,
                                 "size": "object code text+data", "peer": f"emlearn {emlearn.__version__}"})
