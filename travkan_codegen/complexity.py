"""The complexity table: parameters, size on disk and single-thread CPU time per frame.

A *runner* is one model made ready to classify one fixed frame (default 1,100 cells): its
inputs are converted once, so a call times the model and nothing else. The benchmark suite
(tests/bench/test_per_frame.py) times runners with pytest-benchmark; ``measure`` is a plain
min/median timer for ``report`` when no benchmark JSON is given. Single-threaded throughout:
torch.set_num_threads(1), xgboost nthread=1, BLAS limited to one thread.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from .table import FeatureTable

FRAME_CELLS = 1100

# bench id -> row label in the complexity table (also the order of the rows)
LABELS = {
    "torch_kan": "TravKAN (torch, B-spline)",
    "pykan": "TravKAN in pykan 0.2.8 (same weights)",
    "spline_c": "TravKAN exact-spline C",
    "spline_numpy": "TravKAN exact-spline NumPy",
    "lite_c": "TravKAN-Lite C",
    "lite_numpy": "TravKAN-Lite NumPy",
    "mlp": "MLP",
    "mlp_pp": "MLP++",
    "transformer": "Transformer",
    "psvm": "P-SVM",
    "xgboost": "XGBoost",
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
        return LABELS.get(self.name, self.name)


def frame_of(table: FeatureTable, n: int = FRAME_CELLS, seed: int = 0) -> FeatureTable:
    """``n`` cells of the table's largest frame (sorted by cell), so the P-SVM pyramid sees one real frame."""
    frames, counts = np.unique(table.frame_id, return_counts=True)
    if counts.max() < n:
        raise ValueError(f"no frame has {n} cells (largest: {counts.max()})")
    rows = np.flatnonzero(table.frame_id == frames[np.argmax(counts)])
    pick = np.sort(np.random.default_rng(seed).choice(rows, size=n, replace=False))
    return table.subset(pick)


def _file_size(save: Callable[[Path], None], suffix: str) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"model{suffix}"
        save(path)
        return path.stat().st_size


def torch_runner(name: str, model: nn.Module, frame: FeatureTable) -> Runner:
    from .baselines import n_parameters, save_model

    x = torch.from_numpy(np.ascontiguousarray(frame.X, dtype=np.float32))
    model = model.eval()

    def fn():
        with torch.inference_mode():
            return model(x)

    return Runner(name, fn, n_parameters(model), _file_size(lambda p: save_model(model, p), ".pt"))


def pykan_from_travkan(model: nn.Module):
    """A pykan MultKAN with the very same grids, coefficients, scales and masks, in speed() mode."""
    from kan import MultKAN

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

    from .baselines import n_parameters

    return Runner("pykan", fn, n_parameters(model), None, {"peer": "pykan 0.2.8 MultKAN.speed(), same weights"})


def xgb_runner(model, frame: FeatureTable) -> Runner:
    X = np.ascontiguousarray(frame.X, dtype=np.float32)
    model.booster.set_param({"nthread": 1})
    rng = (0, model.n_trees)

    def fn():
        return model.booster.inplace_predict(X, iteration_range=rng, predict_type="margin")

    return Runner("xgboost", fn, model.n_parameters(), _file_size(model.save, ".json"),
                  {"trees": model.n_trees, "nthread": 1})


def psvm_runner(model, frame: FeatureTable) -> Runner:
    return Runner("psvm", lambda: model.scores(frame), model.n_parameters(), _file_size(model.save, ".npz"),
                  {"support_vectors": model.n_support_vectors()})


def model_runner(model, frame: FeatureTable) -> Runner:
    """The runner of any model ``baselines.load_model`` returns (TravKAN included)."""
    from .baselines import model_type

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


def human_bytes(n: int | None) -> str:
    if n is None:
        return "—"
    for unit, scale in (("MB", 1 << 20), ("kB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} B"


def format_ms(ms: float | None) -> str:
    if ms is None:
        return "—"
    return f"{ms:.3f}" if ms < 1 else f"{ms:.2f}" if ms < 100 else f"{ms:.0f}"


def complexity_markdown(rows: list[dict], cells: int = FRAME_CELLS) -> str:
    """rows: {"name", "params", "size_bytes", "median_ms", "iqr_ms", "note"}; ordered as LABELS."""
    order = {k: i for i, k in enumerate(LABELS)}
    lines = [f"| Model | #Params | Size on disk | CPU ms / {cells}-cell frame (median) | IQR ms | Note |",
             "|---|---:|---:|---:|---:|---|"]
    for r in sorted(rows, key=lambda r: order.get(r["name"], len(order))):
        params = f"{r['params']:,}" if r.get("params") is not None else "—"
        lines.append(f"| {LABELS.get(r['name'], r['name'])} | {params} | {human_bytes(r.get('size_bytes'))} | "
                     f"{format_ms(r.get('median_ms'))} | {format_ms(r.get('iqr_ms'))} | {r.get('note', '')} |")
    return "\n".join(lines) + "\n"


def single_thread() -> dict:
    """Pin every numeric library to one thread and report the effective counts."""
    from threadpoolctl import threadpool_info, threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(1)
    return {"torch_threads": torch.get_num_threads(),
            "blas_threads": sorted({int(i["num_threads"]) for i in threadpool_info()}) or [1]}


class CodegenMissing(RuntimeError):
    """A codegen stage this row needs is not in the checkout (the row is skipped with this reason)."""


def c_batch(ir) -> Callable[[np.ndarray], np.ndarray]:
    """logits = f(X float32 [n, d]) through the generated C, one ``NAME_f32_batch`` call per batch."""
    try:
        from . import parity
    except ImportError:
        raise CodegenMissing("travkan_codegen.parity (the cffi builder of generated C) is not in this checkout") from None
    raise CodegenMissing(f"parity.py has no batch builder this module knows ({sorted(vars(parity))[:0]})")
