"""Every model family this package trains, saves and loads, under the name files and the CLI use.

A family's name is its ``meta()["model_type"]`` (stored in checkpoints) and its choice for the ``model``
option of ``train``. Torch families name the builder that rebuilds an empty module from checkpoint metadata
(the stored state dict then loads into it); P-SVM and XGBoost keep their own file formats
(``model.files``), so they have no builder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from torch import nn

from .baselines.mlp import MLP
from .baselines.transformer import FeatureTokenTransformer
from .kan import TravKAN

Model = Any  # nn.Module (travkan, mlp, mlp++, transformer) | PSVM | XGBModel


@dataclass(frozen=True)
class ModelType:
    display: str  # row name in the metric and complexity tables
    suffix: str  # file suffix of a saved model; it picks the reader on load
    from_meta: Callable[[dict], nn.Module] | None = None  # torch families: the empty module of a checkpoint


MODEL_TYPES: dict[str, ModelType] = {
    "travkan": ModelType("TravKAN", ".pt", TravKAN.from_meta),
    "mlp": ModelType("MLP", ".pt", MLP.from_meta),
    "mlp++": ModelType("MLP++", ".pt", MLP.from_meta),
    "transformer": ModelType("Transformer", ".pt", FeatureTokenTransformer.from_meta),
    "psvm": ModelType("P-SVM", ".npz"),
    "xgboost": ModelType("XGBoost", ".json"),
}
DISPLAY_NAMES = {name: t.display for name, t in MODEL_TYPES.items()}
SUFFIX = {name: t.suffix for name, t in MODEL_TYPES.items()}


def model_type(model: Model) -> str:
    """The family name of a model object (torch modules carry it in their metadata)."""
    if isinstance(model, nn.Module):
        return model.meta()["model_type"]
    return model.model_type
