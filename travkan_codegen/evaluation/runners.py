"""Single-thread CPU time per frame: one *runner* per model of the complexity table.

A runner is one model made ready to classify one fixed frame (default 1,100 cells): its inputs
are converted once, so a call times the model and nothing else; it carries the model's sizes
(``sizes``) for the table. The benchmark suite (tests/bench/test_per_frame.py) times runners with
pytest-benchmark; ``measure`` is a plain min/median timer for ``report`` when no benchmark JSON is
given. Single-threaded throughout: torch.set_num_threads(1), xgboost nthread=1, BLAS one thread.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import torch
from threadpoolctl import threadpool_info, threadpool_limits
from torch import nn

from ..data.table import FeatureTable
from ..ir.lowering import ir_from_model
from ..model.files import save_model
from ..model.registry import model_type
from ..symbolic import pipeline
from .generated_code import generated, load_c, load_numpy
from .sizes import file_size, ir_parameters, n_parameters, object_size

FRAME_CELLS = 1100

# bench id -> row label in the complexity table (also the order of the rows)
LABELS = {
    "torch_kan": "TravKAN (torch, B-spline)",
    "pykan": "TravKAN in pykan 0.2.8 (same weights)",
    "spline_c": "TravKAN exact-spline C",
    "spline_numpy": "TravKAN exact-spline NumPy",
    "lite_c": "TravKAN-Lite C",
    "lite_numpy": "TravKAN-Lite NumPy",
    "lite_paper_c": "TravKAN-Lite C (paper protocol)",
    "mlp": "MLP",
    "mlp_pp": "MLP++",
    "transformer": "Transformer",
    "psvm": "P-SVM",
    "xgboost": "XGBoost 3000x6 (xgboost predict)",
    "xgboost_es": "XGBoost, early-stopped (xgboost predict)",
    "tl2cgen_xgboost": "XGBoost as tl2cgen C",
    "emlearn_mlp": "MLP as emlearn C",
}
BENCH_ID = {"mlp": "mlp", "mlp++": "mlp_pp", "transformer": "transformer", "psvm": "psvm", "xgboost": "xgboost",
            "travkan": "torch_kan"}


@dataclass
class Runner:
    name: str
    fn: Callable[[], Any]
    n_params: int
    size_bytes: int | None
    extra: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return self.extra.get("label") or LABELS.get(self.name, self.name)


def frame_of(table: FeatureTable, n: int = FRAME_CELLS, seed: int = 0) -> FeatureTable:
    """``n`` cells of the table's largest frame (sorted by cell), so the P-SVM pyramid sees one real frame."""
    frames, counts = np.unique(table.frame_id, return_counts=True)
    if counts.max() < n:
        raise ValueError(f"no frame has {n} cells (largest: {counts.max()})")
    rows = np.flatnonzero(table.frame_id == frames[np.argmax(counts)])
    pick = np.sort(np.random.default_rng(seed).choice(rows, size=n, replace=False))
    return table.subset(pick)


class NotMeasured(Exception):
    """A row that cannot be measured in this run (an optional peer or the Lite IR is absent); the
    message is the reason the table prints."""


def torch_runner(name: str, model: nn.Module, frame: FeatureTable) -> Runner:
    x = torch.from_numpy(np.ascontiguousarray(frame.X, dtype=np.float32))
    model = model.eval()

    def fn():
        with torch.inference_mode():
            return model(x)

    return Runner(name, fn, n_parameters(model), file_size(lambda p: save_model(model, p), ".pt"))


def pykan_from_travkan(model: nn.Module):
    """A pykan MultKAN with the very same grids, coefficients, scales and masks, in speed() mode."""
    try:
        from kan import MultKAN  # an optional peer (pip install travkan-codegen[peers]), imported only here
    except ImportError:
        raise NotMeasured("pykan not installed (optional peer: pip install pykan==0.2.8)") from None

    peer = MultKAN(width=list(model.widths), grid=model.grid_size, k=model.k, seed=0, auto_save=False,
                   save_act=False, symbolic_enabled=False, device="cpu")
    with torch.no_grad():
        for ours, theirs in zip(model.layers, peer.act_fun):
            for attr in ("grid", "coef", "scale_base", "scale_sp", "mask"):
                getattr(theirs, attr).data.copy_(getattr(ours, attr).detach().to(getattr(theirs, attr).dtype))
    return peer.speed().eval()


def pykan_runner(model: nn.Module, frame: FeatureTable) -> Runner:
    """pykan has no input normaliser: ours runs first, inside the timed call, as in TravKAN."""
    peer = pykan_from_travkan(model)
    x = torch.from_numpy(np.ascontiguousarray(frame.X, dtype=np.float32))

    def fn():
        with torch.inference_mode():
            return peer(model.normalize(x))

    return Runner("pykan", fn, n_parameters(model), None, {"peer": "pykan 0.2.8 MultKAN.speed(), same weights"})


def tree_depths(model) -> np.ndarray:
    """Depth (edges from the root to the deepest leaf) of each used tree of an XGBoost model."""
    dumps = model.booster.get_dump()[: model.n_trees]
    return np.array([max(len(line) - len(line.lstrip("\t")) for line in d.splitlines()) for d in dumps])


def xgb_runner(model, frame: FeatureTable, name: str = "xgboost") -> Runner:
    """xgboost's own predict (margin) of the used trees; the label says how many and how deep."""
    X = np.ascontiguousarray(frame.X, dtype=np.float32)
    model.booster.set_param({"nthread": 1})
    rng = (0, model.n_trees)

    def fn():
        return model.booster.inplace_predict(X, iteration_range=rng, predict_type="margin")

    depths, max_depth = tree_depths(model), int(model.params.get("max_depth", 6))
    extra = {"trees": model.n_trees, "max_depth": max_depth, "trees_at_max_depth": int((depths >= max_depth).sum()),
             "early_stopping": model.params.get("early_stopping_rounds") is not None, "nthread": 1}
    if name == "xgboost":
        extra["label"] = f"XGBoost {model.n_trees}x{max_depth} (xgboost predict)"
    return Runner(name, fn, model.n_parameters(), file_size(model.save, ".json"), extra)


def peer_runner(peer, frame: FeatureTable) -> Runner:
    """Times ONE batch call of an embedded peer's C (``peers.CompiledPeer``) over the frame."""
    call, out = peer.bind(frame.X)
    if call() != 0:
        raise RuntimeError(f"{peer.entry} rejected the frame")

    def fn():
        call()
        return out

    return Runner(peer.name, fn, peer.n_params, peer.size_bytes, dict(peer.extra))


def psvm_runner(model, frame: FeatureTable) -> Runner:
    return Runner("psvm", lambda: model.scores(frame), model.n_parameters(), file_size(model.save, ".npz"),
                  {"support_vectors": model.n_support_vectors()})


def model_runner(model, frame: FeatureTable) -> Runner:
    """The runner of any model ``model.files.load_model`` returns (TravKAN included)."""
    kind = model_type(model)
    if kind == "xgboost":
        return xgb_runner(model, frame)
    if kind == "psvm":
        return psvm_runner(model, frame)
    return torch_runner(BENCH_ID[kind], model, frame)


def measure(runner: Runner, min_time: float = 0.3, min_rounds: int = 5, max_rounds: int = 1000) -> dict:
    """Median/min/IQR of wall time per call in ms, after one warm-up call (single thread assumed)."""
    runner.fn()
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < max_rounds and (len(times) < min_rounds or time.perf_counter() - start < min_time):
        t0 = time.perf_counter()
        runner.fn()
        times.append(time.perf_counter() - t0)
    q = np.percentile(times, [25, 75])
    return {"median_ms": 1e3 * statistics.median(times), "min_ms": 1e3 * min(times),
            "iqr_ms": 1e3 * float(q[1] - q[0]), "rounds": len(times)}


def single_thread() -> dict:
    """Pin every numeric library to one thread and report the effective counts."""
    torch.set_num_threads(1)
    threadpool_limits(1)
    return {"torch_threads": torch.get_num_threads(),
            "blas_threads": sorted({int(i["num_threads"]) for i in threadpool_info()}) or [1]}


def lite_ir(model: nn.Module, table: FeatureTable, val: FeatureTable | None = None):
    """The TravKAN-Lite IR of ``model``: the symbolic stage's search at its default constraint, on
    ``val`` (else whole frames of ``table`` held out); the closest Lite when none meets it."""
    return pipeline.to_ir(pipeline.extract(model, table, val=val), model, {})


def c_runner(bench: str, ir, frame: FeatureTable) -> Runner:
    """Times ONE ``NAME_f32_batch`` call over the frame; buffers are made once, outside the timing."""
    name, files = generated(ir, "c")
    cm = load_c(name, files)
    X = np.ascontiguousarray(frame.X, dtype=np.float32)
    Y = np.empty((X.shape[0], cm.n_out), dtype=np.float32)
    xp, yp = cm.ffi.from_buffer("float[]", X), cm.ffi.from_buffer("float[]", Y, require_writable=True)
    batch, n = getattr(cm.lib, f"{name}_f32_batch"), X.shape[0]

    def fn():
        batch(xp, yp, n)
        return Y

    return Runner(bench, fn, ir_parameters(ir), object_size(files, f"{name}.c"),
                  {"size": "object code text+data", "form": ir.form, "call": f"{name}_f32_batch once per frame"})


def numpy_runner(bench: str, ir, frame: FeatureTable) -> Runner:
    name, files = generated(ir, "numpy")
    module = load_numpy(name, files)
    X = np.ascontiguousarray(frame.X, dtype=np.float32)
    return Runner(bench, lambda: module.predict_logits(X), ir_parameters(ir), len(files[f"{name}.py"].encode()),
                  {"size": "generated .py", "form": ir.form})


def codegen_runner(bench: str, model: nn.Module, frame: FeatureTable, lite=None, lite_table: FeatureTable | None = None
                   ) -> Runner:
    """spline_c / spline_numpy / lite_c / lite_numpy for ``model``; ``lite`` (an IR) skips the symbolic fit."""
    if bench.startswith("lite"):
        ir = lite if lite is not None else lite_ir(model, lite_table if lite_table is not None else frame)
    else:
        ir = ir_from_model(model)
    return (c_runner if bench.endswith("_c") else numpy_runner)(bench, ir, frame)
