"""The TravKAN training protocol: AdamW, plateau LR, early stopping, grid stages.

Works for any module mapping raw features to 2 logits; the grid machinery (knot updates from
samples, refinement G -> G' with the learning rate scaled) runs only for a ``TravKAN``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import tomllib
import torch
from torch import nn
from torch.nn import functional as F
from tqdm import tqdm

from ..data.table import FeatureTable
from ..errors import InputError
from .kan import TravKAN

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "train" / "configs" / "travkan.toml"


@dataclass(frozen=True)
class Stage:
    grid: int
    epochs: int


@dataclass(frozen=True)
class TrainConfig:
    model: str = "travkan"
    hidden: int = 24
    k: int = 3
    norm_clip: float = 5.0
    grid_eps: float = 0.02
    lr: float = 0.005
    weight_decay: float = 1e-5
    batch_size: int = 30000
    plateau_factor: float = 0.5
    plateau_patience: int = 5
    early_stop_patience: int = 10
    refine_lr_scale: float = 0.125
    seed: int = 0
    grid_update_epochs: int = 5
    grid_sample_size: int = 20000
    stages: tuple[Stage, ...] = field(default=(Stage(8, 50), Stage(40, 30), Stage(48, 20)))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["stages"] = [asdict(s) for s in self.stages]
        return d

    def with_overrides(self, **kw) -> "TrainConfig":
        d = self.to_dict()
        d.update({k: v for k, v in kw.items() if v is not None})
        return config_from_dict(d, "overrides")


def config_from_dict(d: dict, where: str) -> "TrainConfig":
    known = {f for f in TrainConfig.__dataclass_fields__}
    unknown = sorted(set(d) - known)
    if unknown:
        raise InputError(f"{where}: unknown training option(s) {', '.join(unknown)}")
    d = dict(d)
    if "stages" in d:
        try:
            d["stages"] = tuple(Stage(int(s["grid"]), int(s["epochs"])) for s in d["stages"])
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{where}: each [[stages]] needs integer 'grid' and 'epochs'") from None
        if not d["stages"] or any(s.grid < 1 or s.epochs < 0 for s in d["stages"]):
            raise InputError(f"{where}: stages must be non-empty with grid >= 1 and epochs >= 0")
    return TrainConfig(**d)


def load_config(path: str | Path | None = None) -> TrainConfig:
    """Read a TOML recipe: top-level keys are TrainConfig fields, plus [[stages]] tables."""
    p = Path(path) if path is not None else DEFAULT_CONFIG
    try:
        raw = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"--config {p}: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"--config {p}: not valid TOML ({exc})") from None
    return config_from_dict(raw, f"--config {p}")


@dataclass
class TrainResult:
    history: list[dict]
    best_val_loss: float
    stopped_early: list[bool]


def _batches(n: int, batch_size: int, gen: torch.Generator):
    order = torch.randperm(n, generator=gen)
    for start in range(0, n, batch_size):
        yield order[start : start + batch_size]


@torch.no_grad()
def _val_loss(model: nn.Module, X: torch.Tensor, y: torch.Tensor, batch_size: int) -> float:
    model.eval()
    total = 0.0
    for start in range(0, X.shape[0], batch_size):
        logits = model(X[start : start + batch_size])
        total += F.cross_entropy(logits, y[start : start + batch_size], reduction="sum").item()
    return total / max(X.shape[0], 1)


def _grid_sample(X: torch.Tensor, size: int, gen: torch.Generator) -> torch.Tensor:
    if X.shape[0] <= size:
        return X
    return X[torch.randperm(X.shape[0], generator=gen)[:size]]


def fit(
    model: nn.Module,
    train: FeatureTable,
    val: FeatureTable,
    cfg: TrainConfig,
    quiet: bool = False,
) -> TrainResult:
    """Train in place; each stage keeps its best-validation state, the last stage's best is final."""
    if len(train) == 0 or len(val) == 0:
        raise InputError("training needs non-empty --train and --val tables")
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    Xtr, ytr = torch.from_numpy(train.X).float(), torch.from_numpy(train.y.astype(np.int64))
    Xva, yva = torch.from_numpy(val.X).float(), torch.from_numpy(val.y.astype(np.int64))
    is_kan = isinstance(model, TravKAN)
    if hasattr(model, "set_normalization"):
        model.set_normalization(Xtr)
    stages = cfg.stages if is_kan else (Stage(0, sum(s.epochs for s in cfg.stages)),)
    history: list[dict] = []
    stopped: list[bool] = []
    lr = cfg.lr
    final_best = math.inf
    for si, stage in enumerate(stages):
        if is_kan and si > 0:
            model.refine(stage.grid, _grid_sample(Xtr, cfg.grid_sample_size, gen))
            lr *= cfg.refine_lr_scale
        elif is_kan and model.grid_size != stage.grid:
            raise InputError(f"first stage grid {stage.grid} differs from the model's grid {model.grid_size}")
        best, best_state, waited, early = math.inf, copy.deepcopy(model.state_dict()), 0, False
        opt, sched = _optimizer(model, lr, cfg)
        bar = tqdm(range(stage.epochs), desc=f"stage {si + 1}/{len(stages)}" + (f" G={stage.grid}" if is_kan else ""),
                   disable=quiet)
        for epoch in bar:
            if is_kan and si == 0 and epoch < cfg.grid_update_epochs:
                model.update_grids(_grid_sample(Xtr, cfg.grid_sample_size, gen))
                opt, sched = _optimizer(model, opt.param_groups[0]["lr"], cfg)  # moments refer to the old basis
            model.train()
            tr_total = 0.0
            for idx in _batches(Xtr.shape[0], cfg.batch_size, gen):
                loss = F.cross_entropy(model(Xtr[idx]), ytr[idx])
                opt.zero_grad()
                loss.backward()
                opt.step()
                tr_total += loss.item() * idx.numel()
            vl = _val_loss(model, Xva, yva, cfg.batch_size)
            sched.step(vl)
            history.append({"stage": si, "grid": stage.grid, "epoch": epoch, "train_loss": tr_total / Xtr.shape[0],
                            "val_loss": vl, "lr": opt.param_groups[0]["lr"]})
            bar.set_postfix(train=f"{tr_total / Xtr.shape[0]:.4f}", val=f"{vl:.4f}")
            if vl < best - 1e-7:
                best, best_state, waited = vl, copy.deepcopy(model.state_dict()), 0
            else:
                waited += 1
                if waited >= cfg.early_stop_patience:
                    early = True
                    break
        model.load_state_dict(best_state)
        stopped.append(early)
        final_best = best
    model.eval()
    return TrainResult(history, final_best, stopped)


def _optimizer(model: nn.Module, lr: float, cfg: TrainConfig):
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, mode="min", factor=cfg.plateau_factor,
                                                       patience=cfg.plateau_patience)
    return opt, sched


def build_travkan(feature_names: list[str], cfg: TrainConfig) -> TravKAN:
    return TravKAN(feature_names, cfg.hidden, cfg.stages[0].grid, cfg.k, cfg.norm_clip, cfg.grid_eps, cfg.seed)
