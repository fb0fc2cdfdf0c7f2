"""The TravKAN training protocol: AdamW, plateau LR, early stopping, grid stages.

Works for any module mapping raw features to 2 logits; the grid machinery (knot updates from
samples, refinement G -> G' with the learning rate scaled), the sparsity regulariser and
pruning run only for a ``TravKAN``. A recipe may add pykan's sparsity regulariser to every grid
stage (``sparsity`` > 0) and a ``[prune]`` table: after the last stage, inputs, hidden nodes and
edges are pruned by attribution (``pruning.py``), optionally refitted on a coarser grid, and the
smaller model is fine-tuned, optionally distilled from the dense model's margin. With
``sparsity = 0`` and no ``[prune]`` the protocol is exactly the paper's.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated, Callable

import tomllib
import torch
from pydantic import AllowInfNan, ConfigDict, Field, Strict, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass as recipe_dataclass
from torch import nn
from torch.nn import functional as F
from tqdm import tqdm

from ..data.shards import AnyTable
from ..errors import InputError, given, param
from ..progress import hidden
from .limits import MAX_EDGES
from .meta import MAX_PARAMETERS
from .kan import TravKAN
from .pruning import prune
from .sparsity import regularized_logits
from .streaming import MemoryData, ShardData, training_data

CONFIG_DIR = Path(__file__).resolve().parents[2] / "train" / "configs"
PAPER_CONFIG = CONFIG_DIR / "travkan.toml"
DEFAULT_CONFIG = CONFIG_DIR / "travkan-coarse.toml"  # what `train` uses without ``config``


MAX_COUNT = 100_000  # epochs and patiences: far beyond any real run
# A recipe is untrusted input: every key typed (an integer is not a bool or 2.5; a real number is finite,
# an integer taken as one) and bounded, unknown keys refused (pydantic, ``config_from_dict``). The upper
# bounds are what the rest of the toolchain takes: the IR's widths, spline orders and knot counts
# (ir/manifest.py), a float32 clip, a seed every RNG accepts.
Int = Annotated[int, Strict()]
Real = Annotated[float, Strict(), AllowInfNan(False)]
_RECIPE = ConfigDict(extra="forbid")


@recipe_dataclass(frozen=True, config=_RECIPE)
class Stage:
    grid: Annotated[Int, Field(ge=1, le=1024)]
    epochs: Annotated[Int, Field(ge=0, le=MAX_COUNT)]


@recipe_dataclass(frozen=True, config=_RECIPE)
class PruneConfig:
    """Prune after the last grid stage, then fine-tune (thresholds: pykan's defaults)."""

    input_threshold: Annotated[Real, Field(ge=0)] = 1e-2
    node_threshold: Annotated[Real, Field(ge=0)] = 1e-2
    edge_threshold: Annotated[Real, Field(ge=0)] = 3e-2
    grid: Annotated[Int, Field(ge=0, le=1024)] = 0  # > 0: refit the pruned model on this many grid intervals first
    epochs: Annotated[Int, Field(ge=0, le=MAX_COUNT)] = 30
    lr_scale: Annotated[Real, Field(gt=0)] = 1.0  # fine-tune learning rate = the last stage's initial one x lr_scale
    distill: Annotated[Real, Field(ge=0)] = 0.0  # weight of mean((m - m_dense)^2) beside the cross-entropy


@recipe_dataclass(frozen=True, config=_RECIPE)
class TrainConfig:
    """A training recipe: the keys of a TOML recipe (docs/training.md), each typed and bounded."""

    model: Annotated[str, Strict()] = "travkan"
    hidden: Annotated[Int, Field(ge=1, le=4096)] = 24
    k: Annotated[Int, Field(ge=1, le=5)] = 3
    norm_clip: Annotated[Real, Field(gt=0, le=1e6)] = 5.0
    grid_eps: Annotated[Real, Field(ge=0, le=1)] = 0.02
    lr: Annotated[Real, Field(ge=0)] = 0.005
    weight_decay: Annotated[Real, Field(ge=0)] = 1e-5
    batch_size: Annotated[Int, Field(ge=1, le=2**31 - 1)] = 30000
    plateau_factor: Annotated[Real, Field(gt=0, le=1 - 1e-12)] = 0.5  # shown as "< 1"
    plateau_patience: Annotated[Int, Field(ge=0, le=MAX_COUNT)] = 5
    early_stop_patience: Annotated[Int, Field(ge=1, le=MAX_COUNT)] = 10
    refine_lr_scale: Annotated[Real, Field(gt=0)] = 0.125
    seed: Annotated[Int, Field(ge=0, le=2**32 - 1)] = 0
    grid_update_epochs: Annotated[Int, Field(ge=0, le=MAX_COUNT)] = 5
    grid_sample_size: Annotated[Int, Field(ge=1, le=2**31 - 1)] = 20000
    sparsity: Annotated[Real, Field(ge=0)] = 0.0  # pykan's lamb: loss = CE + sparsity * regulariser (0 = the paper's)
    sparsity_l1: Annotated[Real, Field(ge=0)] = 1.0  # pykan's lamb_l1
    sparsity_entropy: Annotated[Real, Field(ge=0)] = 2.0  # pykan's lamb_entropy
    stages: Annotated[tuple[Stage, ...], Field(min_length=1)] = (Stage(8, 50), Stage(40, 30), Stage(48, 20))
    prune: PruneConfig | None = None

    def to_dict(self) -> dict:
        return asdict(self)

    def with_overrides(self, where: str = "overrides", **kw) -> "TrainConfig":
        d = self.to_dict()
        d.update({k: v for k, v in kw.items() if v is not None})
        return config_from_dict(d, where)


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


_BOUNDS = {"greater_than_equal": (">=", "ge"), "greater_than": (">", "gt"), "less_than_equal": ("<=", "le")}
_STRUCTURE = ("missing", "unexpected_keyword_argument", "dataclass_type", "dataclass_args_type")


def _problem(err: dict) -> tuple[int, str]:
    """(0 for the shape of a table, else 1; the words) of one pydantic error, as the recipe's reader
    words it: ``key = value must be ...`` (a real number's value shown as the float it is)."""
    loc, kind, value = err["loc"], err["type"], err["input"]
    if loc[0] == "stages" and (len(loc) == 1 or kind in _STRUCTURE):
        if len(loc) == 1:
            return 0, "stages must be a non-empty list of [[stages]] tables"
        return 0, "each [[stages]] needs integer 'grid' and 'epochs' (and nothing else)"
    if loc[0] == "prune" and len(loc) == 1:
        return 0, "prune must be a [prune] table"
    key = str(loc[-1])
    if kind == "string_type":
        return 1, f"{key} = {_shown(value)} must be a string"
    if kind == "int_type":
        return 1, f"{key} = {_shown(value)} must be an integer"
    if kind in ("float_type", "finite_number"):
        return 1, f"{key} = {_shown(value)} must be a finite number"
    real = not isinstance(value, int) or isinstance(err["ctx"][_BOUNDS[kind][1]], float)
    shown = float(value) if real else value
    op, name = _BOUNDS[kind]
    bound = err["ctx"][name]
    if real:
        text = f"{bound:g}"
        op, bound = ("<", text) if op == "<=" and float(text) != bound else (op, text)
    return 1, f"{key} = {_shown(shown)} must be {op} {bound}"


def config_from_dict(d: dict, where: str) -> TrainConfig:
    """The recipe of a TOML document's keys, validated; one InputError naming ``where`` for the first
    problem: unknown keys, else the first wrong key in the document's order (``_place``)."""
    try:
        return TypeAdapter(TrainConfig).validate_python(d)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
    unknown = sorted(str(e["loc"][0]) for e in errors if len(e["loc"]) == 1 and e["type"] == "unexpected_keyword_argument")
    if unknown:
        raise InputError(f"{where}: unknown training option(s) {', '.join(unknown)}")
    keys = list(d)
    key = min((e["loc"][0] for e in errors), key=keys.index)
    mine = [e for e in errors if e["loc"][0] == key]
    mine = [e for e in mine if e["type"] != "too_short" or len(mine) == 1]  # too short once a bad stage is dropped
    if key == "prune" and isinstance(d["prune"], dict):
        extra = sorted(str(e["loc"][1]) for e in mine if e["type"] == "unexpected_keyword_argument")
        if extra:
            raise InputError(f"{where}: unknown [prune] option(s) {', '.join(extra)}")
    raise InputError(f"{where}: {_problem(min(mine, key=lambda e: _place(d, e)))[1]}")


def _place(d: dict, err: dict) -> tuple[int, int, int]:
    """An error's place among its key's: the stages in order, a table's shape before its values, a
    stage's grid before its epochs, the [prune] keys in the document's order."""
    loc = err["loc"]
    if loc[0] == "stages":
        stage = ("grid", "epochs")
        return (loc[1] if len(loc) > 1 else -1, _problem(err)[0],
                stage.index(loc[2]) if len(loc) > 2 and loc[2] in stage else -1)
    if loc[0] == "prune" and len(loc) > 1:
        return 0, 1, list(d["prune"]).index(loc[1])
    return 0, 0, 0


MAX_RECIPE_BYTES = 1 << 20


def load_config(path: str | Path | None = None) -> TrainConfig:
    """Read a TOML recipe (default: travkan-coarse.toml): top-level keys are TrainConfig fields, plus
    [[stages]] and [prune] tables. ``PAPER_CONFIG`` is the paper's protocol."""
    p = Path(path) if path is not None else DEFAULT_CONFIG
    where = given("config", p)
    if not p.is_file():  # a folder, a device (/dev/zero would be read forever), nothing at all
        raise InputError(f"{where}: {'no such file' if not p.exists() else 'not a regular file'}")
    try:
        with open(p, "rb") as fh:
            data = fh.read(MAX_RECIPE_BYTES + 1)
        if len(data) > MAX_RECIPE_BYTES:
            raise InputError(f"{where}: larger than {MAX_RECIPE_BYTES // 1024} KiB, not a training recipe")
        raw = tomllib.loads(data.decode("utf-8"))
    except OSError as exc:
        raise InputError(f"{where}: cannot read ({exc.strerror or exc.__class__.__name__})") from None
    except (ValueError, RecursionError) as exc:  # TOMLDecodeError, UnicodeDecodeError, a 5000-digit integer
        why = "nested too deeply" if isinstance(exc, RecursionError) else exc
        raise InputError(f"{where}: not valid TOML ({why})") from None
    return config_from_dict(raw, where)


@dataclass
class TrainResult:
    history: list[dict]
    best_val_loss: float
    stopped_early: list[bool]
    pruned: dict | None = None  # what the [prune] step kept (PruneReport.to_dict)
    # the final model's validation margins (logit1 - logit0, float32, table order), kept from the epoch that
    # chose it, so the operating threshold needs no second pass over the validation table; None: no epoch ran
    val_margins: torch.Tensor | None = None


@torch.no_grad()
def _validate(model: nn.Module, data: MemoryData | ShardData, batch_size: int) -> tuple[float, torch.Tensor]:
    """Mean cross-entropy on the validation data and every row's margin (on the CPU)."""
    model.eval()
    total, margins = 0.0, []
    for xb, yb in data.ordered(batch_size):
        logits = model(xb)
        total += F.cross_entropy(logits, yb, reduction="sum").item()
        margins.append((logits[:, 1] - logits[:, 0]).cpu())
    return total / max(data.n, 1), torch.cat(margins) if margins else torch.zeros(0)


@dataclass
class _Run:
    """What every stage shares: the data (in memory or streamed, on the device), the recipe, the
    batch-order generator, the log."""

    train: MemoryData | ShardData
    val: MemoryData | ShardData
    cfg: TrainConfig
    gen: torch.Generator
    quiet: bool
    history: list[dict] = field(default_factory=list)
    stopped: list[bool] = field(default_factory=list)
    val_margins: torch.Tensor | None = None  # the last stage's best epoch's (TrainResult.val_margins)


BatchLoss = Callable[[nn.Module, torch.Tensor, torch.Tensor], torch.Tensor]  # (model, features, labels) -> loss


def _stage(model: nn.Module, run: _Run, lr: float, epochs: int, batch_loss: BatchLoss, log: dict,
           desc: str, grid_updates: int = 0) -> float:
    """One stage: AdamW + plateau LR on the validation loss, early stopping, best state kept."""
    cfg = run.cfg
    best, best_state, waited, early = math.inf, copy.deepcopy(model.state_dict()), 0, False
    run.val_margins = None
    opt, sched = _optimizer(model, lr, cfg)
    bar = tqdm(range(epochs), desc=desc, disable=hidden(run.quiet))
    for epoch in bar:
        if epoch < grid_updates:
            model.update_grids(run.train.sample(cfg.grid_sample_size, run.gen))
            opt, sched = _optimizer(model, opt.param_groups[0]["lr"], cfg)  # moments refer to the old basis
        model.train()
        tr_total = 0.0
        for xb, yb in run.train.batches(cfg.batch_size, run.gen):
            loss = batch_loss(model, xb, yb)
            opt.zero_grad()
            loss.backward()
            opt.step()
            tr_total += loss.item() * yb.numel()
        vl, margins = _validate(model, run.val, cfg.batch_size)
        sched.step(vl)
        run.history.append({**log, "epoch": epoch, "train_loss": tr_total / run.train.n, "val_loss": vl,
                            "lr": opt.param_groups[0]["lr"]})
        bar.set_postfix(train=f"{tr_total / run.train.n:.4f}", val=f"{vl:.4f}")
        if vl < best - 1e-7:
            best, best_state, waited = vl, copy.deepcopy(model.state_dict()), 0
            run.val_margins = margins
        else:
            waited += 1
            if waited >= cfg.early_stop_patience:
                early = True
                break
    model.load_state_dict(best_state)
    run.stopped.append(early)
    return best


def _protocol_loss(run: _Run) -> BatchLoss:
    """Cross-entropy, plus the sparsity regulariser when the recipe asks for it."""
    cfg = run.cfg

    def loss(model: nn.Module, xb: torch.Tensor, yb: torch.Tensor) -> torch.Tensor:
        logits, reg = regularized_logits(model, xb, cfg.sparsity, cfg.sparsity_l1, cfg.sparsity_entropy)
        ce = F.cross_entropy(logits, yb)
        return ce if reg is None else ce + reg

    return loss


def _distill_loss(teacher: nn.Module, weight: float) -> BatchLoss:
    """Cross-entropy (= BCE on the margin) + weight * mean squared error to the dense model's margin
    (the frozen ``teacher``'s, computed batch by batch so a streamed table needs no per-row store)."""

    def loss(model: nn.Module, xb: torch.Tensor, yb: torch.Tensor) -> torch.Tensor:
        logits = model(xb)
        ce = F.cross_entropy(logits, yb)
        if weight == 0:
            return ce
        with torch.no_grad():
            t = teacher(xb)
        return ce + weight * torch.mean((logits[:, 1] - logits[:, 0] - (t[:, 1] - t[:, 0])) ** 2)

    return loss


def fit(
    model: nn.Module,
    train: AnyTable,
    val: AnyTable,
    cfg: TrainConfig,
    quiet: bool = False,
    device: torch.device | None = None,
) -> TrainResult:
    """Train in place on ``device`` (default CPU; the model comes back on the CPU); a table may be a folder
    of shards, streamed (model/streaming.py). Each stage keeps its best-validation state, the last
    stage's best is final."""
    if len(train) == 0 or len(val) == 0:
        raise InputError(f"training needs non-empty {param('train')} and {param('val')} tables")
    device = device or torch.device("cpu")
    torch.manual_seed(cfg.seed)
    model.to(device)
    run = _Run(training_data(train, device, cfg.seed), training_data(val, device, cfg.seed + 1), cfg,
               torch.Generator().manual_seed(cfg.seed), quiet)
    is_kan = isinstance(model, TravKAN)
    if hasattr(model, "set_normalization"):
        model.set_normalization(run.train.norm_rows())
    # (grid, epochs) per stage; any other module: one run of all the epochs, no grid
    stages = [(s.grid, s.epochs) for s in cfg.stages] if is_kan else [(0, sum(s.epochs for s in cfg.stages))]
    lr = cfg.lr
    best = math.inf
    loss = _protocol_loss(run)
    for si, (grid, epochs) in enumerate(stages):
        if is_kan and si > 0:
            model.refine(grid, run.train.sample(cfg.grid_sample_size, run.gen))
            lr *= cfg.refine_lr_scale
        elif is_kan and model.grid_size != grid:
            raise InputError(f"first stage grid {grid} differs from the model's grid {model.grid_size}")
        desc = f"stage {si + 1}/{len(stages)}" + (f" G={grid}" if is_kan else "")
        updates = cfg.grid_update_epochs if is_kan and si == 0 else 0
        best = _stage(model, run, lr, epochs, loss, {"stage": si, "grid": grid}, desc, updates)
    pruned = None
    if is_kan and cfg.prune is not None:
        best, pruned = _prune_and_fine_tune(model, run, lr, len(stages))
    model.cpu().eval()  # scoring, saving and emission read the model on the CPU
    return TrainResult(run.history, best, run.stopped, pruned, run.val_margins)


def _prune_and_fine_tune(model: TravKAN, run: _Run, lr: float, si: int) -> tuple[float, dict]:
    """Prune by attribution on a training sample, optionally refit on a coarser grid, fine-tune."""
    p = run.cfg.prune
    teacher = copy.deepcopy(model).eval()
    sample = run.train.sample(run.cfg.grid_sample_size, run.gen)
    report = prune(model, sample, p.input_threshold, p.node_threshold, p.edge_threshold)
    if p.grid and p.grid != model.grid_size:
        model.refine(p.grid, sample)
    desc = f"fine-tune G={model.grid_size} ({report.edges_kept[0]}+{report.edges_kept[1]} edges)"
    best = _stage(model, run, lr * p.lr_scale, p.epochs, _distill_loss(teacher, p.distill),
                  {"stage": si, "grid": model.grid_size, "pruned": True}, desc)
    return best, report.to_dict()


def _optimizer(model: nn.Module, lr: float, cfg: TrainConfig):
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, mode="min", factor=cfg.plateau_factor,
                                                       patience=cfg.plateau_patience)
    return opt, sched


MAX_BASIS_BYTES = 2 * 2**30  # one float64 B-spline basis tensor; autograd keeps a few of them


def check_size(cfg: TrainConfig, d: int, where: str) -> None:
    """Refuse, before any tensor exists, a recipe whose model an IR manifest or a checkpoint could not
    hold or whose B-spline bases (rows x widest layer x bases, float64) would not fit in memory."""
    grid = max([s.grid for s in cfg.stages] + [cfg.prune.grid if cfg.prune else 0])
    if (d + 2) * cfg.hidden > MAX_EDGES:
        raise InputError(f"{where}: hidden {cfg.hidden} on {d} features is {(d + 2) * cfg.hidden} edges, more than an "
                         f"IR manifest may hold ({MAX_EDGES})")
    n = TravKAN.n_weights(d, cfg.hidden, grid, cfg.k)
    if n > MAX_PARAMETERS:
        raise InputError(f"{where}: hidden {cfg.hidden} x grid {grid} on {d} features is {n} weights, more than a "
                         f"checkpoint may hold ({MAX_PARAMETERS})")
    rows = max(cfg.batch_size, cfg.grid_sample_size + 2048, grid + 1)
    nbytes = 8 * rows * max(d, cfg.hidden) * (grid + 3 * cfg.k + 1)
    if nbytes > MAX_BASIS_BYTES:
        raise InputError(f"{where}: a B-spline basis of {rows} rows x {max(d, cfg.hidden)} inputs x grid {grid} takes "
                         f"{nbytes / 2**30:.1f} GiB (at most {MAX_BASIS_BYTES >> 30}); lower batch_size, "
                         "grid_sample_size, hidden or grid")


def build_travkan(feature_names: list[str], cfg: TrainConfig) -> TravKAN:
    return TravKAN(feature_names, cfg.hidden, cfg.stages[0].grid, cfg.k, cfg.norm_clip, cfg.grid_eps, cfg.seed)
