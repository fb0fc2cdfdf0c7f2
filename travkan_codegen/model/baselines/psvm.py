"""P-SVM baseline (Fusaro et al., RAS 2023): a three-level polar pyramid of RBF nu-SVRs.

Recipe per level (design note features.md §4): z-score (training mean, population std) -> PCA
(a full d -> d rotation, not a reduction) -> append the +-1 labels *predicted* by every coarser
level -> nu-SVR (C=1, nu~0.2, gamma~0.08) on +-1 targets fitted on a random subsample (50 000
by default) -> decision > 0 is traversable. Levels 8x16 -> 16x32 -> 64x128 (rings x sectors);
the fine level's decision value is the model's score.

Deviations (the table holds only fine cells, not the points):
* ln(|f| + 1e-4) is not applied here because the table already stores the 17 reference
  geometric features in that form (features.py); height and intensity columns stay signed.
* The reference bins the raw points again at every level. We cannot, so a coarse cell's features
  are the mean of its valid fine cells' features, and its training label is the majority label
  of those fine cells (ties: not traversable). A coarse cell exists where a fine cell does.
* Inherited labels are in-sample predictions of the coarser SVM on the training data, as in
  the reference (not out-of-fold).

Saved as an ``.npz`` of plain arrays (support vectors, dual coefficients, normaliser, PCA; the
deployment metadata of model/deployment.py as JSON);
loading never unpickles and prediction needs NumPy only.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ...atomic import atomic_path
from ...data.table import FeatureTable
from ...errors import InputError, param
from ...names import check_names
from ..deployment import deployment_meta, set_deployment

FORMAT = "travkan-codegen/psvm/1"
LEVEL_KEYS = ("mean", "std", "pca_mean", "components", "sv", "dual", "intercept")


@dataclass(frozen=True)
class PSVMConfig:
    nu: float = 0.2
    gamma: float = 0.08
    C: float = 1.0
    max_samples: int = 50000
    levels: tuple[tuple[int, int], ...] = ((8, 16), (16, 32), (64, 128))  # (rings, sectors); last = the table's grid
    tol: float = 1e-3
    seed: int = 0


def _rbf_decision(x: np.ndarray, lv: dict, gamma: float, chunk: int = 2048) -> np.ndarray:
    """sum_s dual_s exp(-gamma |x - sv_s|^2) + b, in float64, chunked to bound memory."""
    sv, dual = lv["sv"], lv["dual"]
    sv_sq = np.einsum("ij,ij->i", sv, sv)
    out = np.empty(x.shape[0])
    for start in range(0, x.shape[0], chunk):
        xc = x[start : start + chunk]
        d2 = np.einsum("ij,ij->i", xc, xc)[:, None] + sv_sq[None, :] - 2.0 * (xc @ sv.T)
        out[start : start + chunk] = np.exp(-gamma * np.maximum(d2, 0.0)) @ dual
    return out + float(lv["intercept"])


class PSVM:
    model_type = "psvm"

    def __init__(self, feature_names: list[str], cfg: PSVMConfig, levels: list[dict]) -> None:
        self.feature_names, self.cfg, self.levels = list(feature_names), cfg, levels

    # --- the pyramid -------------------------------------------------------------------------
    def _groups(self, table: FeatureTable) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per level: (group index of every fine row, one representative fine row per group)."""
        rings_f, sectors_f = self.cfg.levels[-1]
        cell = table.cell_id.astype(np.int64)
        if len(cell) and (cell.min() < 0 or cell.max() >= rings_f * sectors_f):
            raise InputError(f"cell_id outside the {rings_f}x{sectors_f} grid the P-SVM pyramid was built for")
        ring, sector = cell % rings_f, cell // rings_f
        frame = np.unique(table.frame_id, return_inverse=True)[1].astype(np.int64)
        out = []
        for rings, sectors in self.cfg.levels:
            coarse = (sector // (sectors_f // sectors)) * rings + ring // (rings_f // rings)
            _, first, inv = np.unique(frame * (rings * sectors) + coarse, return_index=True, return_inverse=True)
            out.append((inv, first))
        return out

    @staticmethod
    def _pool(values: np.ndarray, inv: np.ndarray, n: int) -> np.ndarray:
        sums = np.zeros((n,) + values.shape[1:])
        np.add.at(sums, inv, values)
        counts = np.bincount(inv, minlength=n).astype(np.float64)
        return sums / counts.reshape((n,) + (1,) * (values.ndim - 1))

    def _inputs(self, lv: dict, F: np.ndarray, inherited: list[np.ndarray]) -> np.ndarray:
        pcs = ((F - lv["mean"]) / lv["std"] - lv["pca_mean"]) @ lv["components"]
        return np.column_stack([pcs, *inherited]) if inherited else pcs

    def _walk(self, table: FeatureTable, fit_level=None) -> np.ndarray:
        """Run the levels coarse to fine; ``fit_level(l, inputs, F, y)`` fits level l first when given."""
        X = table.X.astype(np.float64)
        groups = self._groups(table)
        preds: list[np.ndarray] = []
        score = np.zeros(0)
        for l, (inv, first) in enumerate(groups):
            n = len(first)
            F = self._pool(X, inv, n)
            inherited = [preds[m][groups[m][0][first]] for m in range(l)]
            if fit_level is not None:
                y = self._pool(table.y.astype(np.float64), inv, n) > 0.5
                fit_level(l, F, inherited, np.where(y, 1.0, -1.0))
            score = _rbf_decision(self._inputs(self.levels[l], F, inherited), self.levels[l], self.cfg.gamma)
            preds.append(np.where(score > 0, 1.0, -1.0))
        return score[groups[-1][0]]  # fine-level groups back to table row order

    # --- public API --------------------------------------------------------------------------
    @classmethod
    def fit(cls, train: FeatureTable, cfg: PSVMConfig = PSVMConfig()) -> "PSVM":
        from sklearn.svm import NuSVR  # fitting only: loading and scoring a P-SVM need NumPy alone (~1 s saved)

        if len(train) == 0:
            raise InputError(f"{param('train')}: P-SVM needs a non-empty training table")
        rings_f, sectors_f = cfg.levels[-1]
        if any(rings_f % r or sectors_f % s for r, s in cfg.levels):
            raise ValueError(f"P-SVM levels {cfg.levels} do not nest in the {rings_f}x{sectors_f} grid")
        model = cls(train.feature_names, cfg, [])
        rng = np.random.default_rng(cfg.seed)

        def fit_level(l: int, F: np.ndarray, inherited: list[np.ndarray], target: np.ndarray) -> None:
            mean, std = F.mean(axis=0), F.std(axis=0)
            std = np.where(std > 1e-12, std, 1.0)
            Z = (F - mean) / std
            pca_mean = Z.mean(axis=0)
            evals, evecs = np.linalg.eigh(np.cov(Z - pca_mean, rowvar=False, bias=True).reshape(Z.shape[1], -1))
            lv = {"mean": mean, "std": std, "pca_mean": pca_mean, "components": evecs[:, ::-1].copy()}
            x = model._inputs(lv, F, inherited)
            sub = rng.choice(len(x), size=min(cfg.max_samples, len(x)), replace=False)
            svr = NuSVR(nu=cfg.nu, C=cfg.C, kernel="rbf", gamma=cfg.gamma, tol=cfg.tol, cache_size=1000)
            svr.fit(x[sub], target[sub])
            lv.update(sv=np.asarray(svr.support_vectors_, np.float64), dual=np.asarray(svr.dual_coef_[0], np.float64),
                      intercept=np.float64(svr.intercept_[0]))
            model.levels.append(lv)

        model._walk(train, fit_level)
        return model

    def scores(self, table: FeatureTable) -> np.ndarray:
        """Fine-level decision value per row of ``table`` (which needs frame_id and cell_id)."""
        return self._walk(table) if len(table) else np.zeros(0)

    def n_parameters(self) -> int:
        return int(sum(np.size(lv[k]) for lv in self.levels for k in LEVEL_KEYS))

    def n_support_vectors(self) -> list[int]:
        return [int(lv["sv"].shape[0]) for lv in self.levels]

    def save(self, path: str | os.PathLike) -> None:
        arrays = {f"l{l}_{k}": np.asarray(lv[k], np.float64) for l, lv in enumerate(self.levels) for k in LEVEL_KEYS}
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, format=np.asarray(FORMAT), feature_names=np.asarray(self.feature_names, dtype=str),
                         config_json=np.asarray(json.dumps(asdict(self.cfg), sort_keys=True)),
                         deployment_json=np.asarray(json.dumps(deployment_meta(self), sort_keys=True)), **arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, arg: str | None = None) -> "PSVM":
        p = Path(path)
        where = f"{arg or param('model')} {p}"
        if not p.is_file():
            raise InputError(f"{where}: no such file")
        try:
            with np.load(p, allow_pickle=False) as z:
                if "format" not in z.files or str(z["format"]) != FORMAT:
                    raise InputError(f"{where}: not a travkan-codegen P-SVM model (missing format {FORMAT!r})")
                names = [str(s) for s in z["feature_names"]]
                raw = json.loads(str(z["config_json"]))
                raw["levels"] = tuple(tuple(int(v) for v in lvl) for lvl in raw["levels"])
                cfg = PSVMConfig(**raw)
                levels = [{k: z[f"l{l}_{k}"] for k in LEVEL_KEYS} for l in range(len(cfg.levels))]
                deployment = json.loads(str(z["deployment_json"])) if "deployment_json" in z.files else None
        except InputError:
            raise
        except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError, json.JSONDecodeError):
            raise InputError(f"{where}: P-SVM model is incomplete or corrupt") from None
        d = len(check_names(names, where))
        for l, lv in enumerate(levels):
            n_in = d + l
            ok = (lv["mean"].shape == lv["std"].shape == lv["pca_mean"].shape == (d,)
                  and lv["components"].shape == (d, d) and lv["sv"].ndim == 2 and lv["sv"].shape[1] == n_in
                  and lv["dual"].shape == (lv["sv"].shape[0],) and lv["intercept"].shape == ())
            if not ok or not all(np.isfinite(lv[k]).all() for k in LEVEL_KEYS):
                raise InputError(f"{where}: P-SVM level {l} arrays have inconsistent shapes or non-finite values")
        model = cls(names, cfg, levels)
        set_deployment(model, deployment, where)
        return model
