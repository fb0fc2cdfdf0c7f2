"""XGBoost baseline: 3000 trees, depth 6, learning rate 0.1, early stopping on the validation table.

Saved as one JSON container (no pickle): our metadata plus xgboost's own JSON model,
{"format": "travkan-codegen/xgboost/1", "model_type": "xgboost", "feature_names": [...],
 "n_trees": used trees, "params": {...}, "deployment": {...} (model/deployment.py),
 "booster": <xgboost JSON model>}.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import xgboost as xgb

from ...atomic import write_text_atomic
from ...data.table import FeatureTable
from ...errors import InputError, param
from ...names import check_names
from ..deployment import deployment_meta, set_deployment

FORMAT = "travkan-codegen/xgboost/1"


@dataclass(frozen=True)
class XGBConfig:
    n_estimators: int = 3000
    max_depth: int = 6
    learning_rate: float = 0.1
    early_stopping_rounds: int | None = 50  # None: grow all n_estimators trees (the benchmark)
    n_jobs: int = 1
    seed: int = 0


class XGBModel:
    """A fitted booster plus the feature names it was trained on; ``n_trees`` trees are used."""

    model_type = "xgboost"

    def __init__(self, booster: xgb.Booster, feature_names: list[str], n_trees: int, params: dict) -> None:
        self.booster, self.feature_names, self.n_trees, self.params = booster, list(feature_names), int(n_trees), params

    @classmethod
    def fit(cls, train: FeatureTable, val: FeatureTable, cfg: XGBConfig = XGBConfig(), quiet: bool = True,
            device: str = "cpu") -> "XGBModel":
        """Fit with early stopping on ``val``; ``device`` "cuda" grows the trees on the GPU (xgboost's own)."""
        clf = xgb.XGBClassifier(
            n_estimators=cfg.n_estimators, max_depth=cfg.max_depth, learning_rate=cfg.learning_rate,
            n_jobs=cfg.n_jobs, random_state=cfg.seed, tree_method="hist", eval_metric="logloss",
            early_stopping_rounds=cfg.early_stopping_rounds, device=device,
        )
        clf.fit(train.X, train.y, eval_set=[(val.X, val.y)], verbose=not quiet)
        booster = clf.get_booster()
        booster.set_param({"device": "cpu"})  # scoring and the saved model: CPU arrays
        n_trees = booster.best_iteration + 1 if cfg.early_stopping_rounds else booster.num_boosted_rounds()
        return cls(booster, train.feature_names, n_trees, asdict(cfg))

    def scores(self, X: np.ndarray) -> np.ndarray:
        """Margin (log-odds of traversable) of the first ``n_trees`` trees; > 0 predicts traversable."""
        out = self.booster.inplace_predict(np.ascontiguousarray(X, dtype=np.float32), iteration_range=(0, self.n_trees),
                                           predict_type="margin")
        return np.asarray(out, dtype=np.float64).reshape(-1)

    def n_parameters(self) -> int:
        """Split thresholds plus leaf values of the used trees (one number per tree node)."""
        trees = json.loads(bytes(self.booster.save_raw(raw_format="json")))["learner"]["gradient_booster"]["model"]["trees"]
        return int(sum(int(t["tree_param"]["num_nodes"]) for t in trees[: self.n_trees]))

    def to_json(self) -> str:
        booster = json.loads(bytes(self.booster.save_raw(raw_format="json")))
        return json.dumps({"format": FORMAT, "model_type": self.model_type, "feature_names": self.feature_names,
                           "n_trees": self.n_trees, "params": self.params, "deployment": deployment_meta(self),
                           "booster": booster}, sort_keys=True)

    def save(self, path: str | os.PathLike) -> None:
        write_text_atomic(path, self.to_json())

    @classmethod
    def load(cls, path: str | os.PathLike, arg: str | None = None) -> "XGBModel":
        p = Path(path)
        where = f"{arg or param('model')} {p}"
        if not p.is_file():
            raise InputError(f"{where}: no such file")
        try:
            obj = json.loads(p.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise InputError(f"{where}: not a JSON file") from None
        if isinstance(obj, dict) and str(obj.get("format", "")).startswith("travkan-ir/"):
            raise InputError(f"{where}: is an IR manifest, not a model; pass it with {param('lite')}")
        if not isinstance(obj, dict) or obj.get("format") != FORMAT:
            raise InputError(f"{where}: not a travkan-codegen XGBoost model (missing format {FORMAT!r})")
        try:
            names = check_names(obj["feature_names"], where)
            n_trees = int(obj["n_trees"])
            booster = xgb.Booster()
            booster.load_model(bytearray(json.dumps(obj["booster"]).encode()))
        except (KeyError, TypeError, ValueError, xgb.core.XGBoostError):
            raise InputError(f"{where}: XGBoost model is incomplete or corrupt") from None
        if not 0 < n_trees <= booster.num_boosted_rounds() or booster.num_features() != len(names):
            raise InputError(f"{where}: XGBoost model does not match its metadata")
        model = cls(booster, names, n_trees, dict(obj.get("params", {})))
        set_deployment(model, obj.get("deployment"), where)
        return model
