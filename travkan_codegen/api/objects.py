"""The small objects of the package face: a trained ``Model``, its ``Lite`` and a ``Compiled`` model.

Each wraps what the stages already hold (a torch module or baseline, a lite IR manifest, generated C
loaded through cffi) and answers in one convention: ``predict_proba(X)`` is float64 [n, 2], the
columns P(not traversable) and P(traversable), the convention of scikit-learn and of emlearn
(its converted models); ``scores(X)`` is the margin logit1 - logit0 (> 0: traversable at logit 0).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..data.table import FeatureTable
from ..errors import InputError, param
from ..ir.manifest import DEFAULT_OOD, IR


def probabilities(margin: np.ndarray) -> np.ndarray:
    """[P(not), P(traversable)] per row from the margin m: P(traversable) = sigmoid(m) = softmax(logits)[1]."""
    m = np.asarray(margin, dtype=np.float64).reshape(-1)
    p = np.empty_like(m)
    pos = m >= 0
    p[pos] = 1.0 / (1.0 + np.exp(-m[pos]))
    e = np.exp(m[~pos])
    p[~pos] = e / (1.0 + e)
    return np.stack([1.0 - p, p], axis=1)


def _rows(X: Any, n_in: int) -> np.ndarray:
    """Feature rows as float64 [n, n_in]; a FeatureTable gives its X."""
    X = X.X if isinstance(X, FeatureTable) else X
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != n_in:
        raise InputError(f"{param('X')}: expected feature rows of shape [n, {n_in}], got {list(X.shape)}")
    return X


@dataclass
class Training:
    """How ``train`` ended: the validation metrics (fractions) at logit 0 and at the chosen threshold,
    the rule that chose it, the device, and TravKAN's fit (best validation loss, what pruning kept)."""

    rule: str
    device: str
    at_zero: dict[str, float] | None
    at_threshold: dict[str, float] | None
    metrics_undefined: str | None = None
    best_val_loss: float | None = None
    pruned: dict | None = None


class Model:
    """A trained model of any family (``family``: travkan, mlp, mlp++, transformer, psvm, xgboost).

    >>> model = tk.train("t_train.npz", "t_val.npz")          # doctest: +SKIP
    >>> model.predict_proba(X)[:, 1]                            # doctest: +SKIP
    """

    def __init__(self, module: Any, config: dict | None = None, training: Training | None = None):
        self.module = module  # the torch nn.Module, or the P-SVM / XGBoost model
        self.config = config  # the training recipe, stored with the checkpoint
        self.training = training

    @property
    def family(self) -> str:
        """The family name files and the CLI use (``train``'s ``model`` option)."""
        from ..model.registry import model_type

        return model_type(self.module)

    @property
    def feature_names(self) -> list[str]:
        """The input columns, in order (a table must have these)."""
        return list(self.module.feature_names)

    @property
    def threshold(self) -> float:
        """The operating threshold on the margin, chosen on the validation table by ``train``."""
        from ..model.deployment import model_threshold

        return model_threshold(self.module)

    def scores(self, X) -> np.ndarray:
        """The margin per row, float64 [n]; a P-SVM needs a FeatureTable (it pools cells per frame)."""
        from ..model.baselines.psvm import PSVM
        from ..model.scores import model_scores, torch_scores

        if isinstance(X, FeatureTable):
            return model_scores(self.module, X)
        if isinstance(self.module, PSVM):
            raise InputError(f"{param('X')}: a P-SVM pools the cells of each frame; pass a FeatureTable")
        rows = _rows(X, len(self.feature_names))
        return torch_scores(self.module, rows) if hasattr(self.module, "state_dict") else self.module.scores(rows)

    def predict_proba(self, X) -> np.ndarray:
        """float64 [n, 2]: P(not traversable), P(traversable) per row (softmax of the logits)."""
        return probabilities(self.scores(X))

    def predict(self, X) -> np.ndarray:
        """bool [n]: traversable where the margin exceeds the model's operating threshold."""
        return self.scores(X) > self.threshold

    def save(self, path: str | os.PathLike) -> Path:
        """Write the model in its family's format: a TravKAN checkpoint, else by the family's suffix
        (.pt, .json for XGBoost, .npz for P-SVM)."""
        from ..model.checkpoint import save_checkpoint
        from ..model.files import save_model

        if self.family == "travkan":
            save_checkpoint(self.module, path, self.config)
        else:
            save_model(self.module, path, self.config, param("path"))
        return Path(path)

    def __repr__(self) -> str:
        return f"<Model {self.family} on {len(self.feature_names)} features>"


class Lite:
    """TravKAN-Lite: every edge of a trained TravKAN a small formula, as its lite IR manifest (``ir``).

    >>> lite = tk.symbolic(model, "t_train.npz", val="t_val.npz")   # doctest: +SKIP
    >>> print(lite.formula())                                       # doctest: +SKIP
    """

    def __init__(self, ir: IR):
        if ir.form != "lite":
            raise InputError(f"{param('ir')}: form is {ir.form!r}, expected 'lite'")
        self.ir = ir

    @property
    def report(self) -> dict:
        """What the symbolic stage recorded: constraint, validation rows, the front, families, operations."""
        return self.ir.report

    @property
    def met(self) -> bool | None:
        """Whether the Lite meets the accuracy constraint on validation (None: not recorded)."""
        return self.report.get("constraint", {}).get("met")

    @property
    def feature_names(self) -> list[str]:
        """The input columns, in order: the trained model's."""
        return list(self.ir.model.feature_names)

    @property
    def threshold(self) -> float:
        """The operating threshold on the margin, carried over from the trained model."""
        return self.ir.threshold

    @property
    def n_params(self) -> int:
        """Numbers the formula carries: symbolic parameters, piecewise-cubic breaks and coefficients, biases."""
        return lite_params(self.ir)

    def formula(self) -> str:
        """The whole Lite as one grouped formula, as ``travkan-codegen explain`` prints it."""
        from ..symbolic.explain import grouped_formula

        if len(self.ir.layers) != 2:
            raise InputError(f"{param('ir')}: the grouped formula needs a [d, hidden, 2] Lite")
        return grouped_formula(self.ir)

    def logits(self, X) -> np.ndarray:
        """float64 [n, 2] logits of the IR's NumPy reference (``ir.reference``: sympy's lambdify per edge)."""
        from ..ir.reference import forward

        return forward(self.ir, _rows(X, self.ir.n_in))[0]

    def scores(self, X) -> np.ndarray:
        """The margin logit1 - logit0 per row, float64 [n]."""
        logits = self.logits(X)
        return logits[:, 1] - logits[:, 0]

    def predict_proba(self, X) -> np.ndarray:
        """float64 [n, 2] from the NumPy reference: what generated C and NumPy are checked against."""
        return probabilities(self.scores(X))

    def predict(self, X, ood: str = DEFAULT_OOD) -> np.ndarray:
        """bool [n]: traversable where the margin exceeds the operating threshold, as the generated code
        decides (a non-finite row never; a row beyond the input domain not under ``ood`` "unknown")."""
        from ..ir.reference import forward, traversable

        logits, flags = forward(self.ir, _rows(X, self.ir.n_in))
        return traversable(logits[:, 1] - logits[:, 0], flags, self.threshold, ood)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the manifest (byte-deterministic JSON), atomically."""
        self.ir.save(path)
        return Path(path)

    def __repr__(self) -> str:
        return f"<Lite {self.n_params} parameters on {self.ir.n_in} features>"


def lite_params(ir: IR) -> int:
    """Parameters of a lite manifest, counted as the symbolic stage reports them (``n_params.total``)."""
    count = sum(layer.out_dim for layer in ir.layers)
    for layer in ir.layers:
        for e in layer.edges:
            if e.kind == "symbolic":
                count += len(e.params)
            elif e.kind == "ppoly":
                count += len(e.breaks) + sum(len(row) for row in e.coef)
    return count


@dataclass
class Compiled:
    """Generated C built with the parity flags and loaded through cffi (as emlearn's converted models).

    ``predict_proba`` runs one ``NAME_f64_batch`` call (``precision="f32"``: ``NAME_f32_batch``),
    ``predict`` the C's own ``NAME_classify_f32_batch`` at the model's threshold.
    """

    name: str
    files: dict[str, str]  # file name -> generated text
    c_model: Any = field(repr=False)  # verify.model_parity.CModel
    precision: str = "f64"

    def logits(self, X) -> np.ndarray:
        """[n, 2] logits from one batch call of the C (float64 or float32 by ``precision``)."""
        X = _rows(X, self.c_model.n_in)
        return (self.c_model.f64(X) if self.precision == "f64" else self.c_model.f32(X.astype(np.float32)))[0]

    def predict_proba(self, X) -> np.ndarray:
        """float64 [n, 2]: P(not traversable), P(traversable) from the C's logits."""
        logits = self.logits(X).astype(np.float64)
        return probabilities(logits[:, 1] - logits[:, 0])

    def predict(self, X) -> np.ndarray:
        """bool [n]: the C's ``NAME_classify_f32_batch`` (margin > ``NAME_THRESHOLD`` in float32, under the
        out-of-domain policy it was compiled with)."""
        return self.c_model.classify(_rows(X, self.c_model.n_in).astype(np.float32))[0].astype(bool)

    def save(self, out: str | os.PathLike) -> list[Path]:
        """Write NAME.c and NAME.h into the folder ``out`` (all or nothing)."""
        from ..emit import write_files

        return write_files(self.files, out, param("out"))
