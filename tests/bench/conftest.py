"""Per-frame benchmark fixtures: one thread everywhere, one fixed frame, quickly trained models.

Run: ``taskset -c 0 pytest --benchmark-only tests/bench`` (pinned to one core). The thread
variables are forced *before* numpy/torch/xgboost are imported, so no library starts a pool.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import platform  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)
try:
    torch.set_num_interop_threads(1)
except RuntimeError:  # already set by an earlier import in this process
    pass

from travkan_codegen.data.dataset import BuildSettings, concat_tables, scan_table  # noqa: E402
from travkan_codegen.evaluation import peers  # noqa: E402
from travkan_codegen.evaluation import runners as cx  # noqa: E402
from travkan_codegen.model.baselines.training import BASELINES  # noqa: E402
from travkan_codegen.model.training import Stage, TrainConfig  # noqa: E402
from travkan_codegen.sim.lidar import simulate_scan  # noqa: E402
from travkan_codegen.verify.cffi_build import FLAGS_PARITY, compiler_version  # noqa: E402

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "train" / "default"  # the packaged model.pt + lite.json
BENCH_SEED = 13


@pytest.fixture(scope="session")
def provenance() -> dict:
    """Thread counts (asserted to be 1), compiler and flags, for every benchmark's extra_info."""
    threads = cx.single_thread()
    assert threads["torch_threads"] == 1 and threads["blas_threads"] == [1], threads
    affinity = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    return {**threads, "omp_num_threads": os.environ["OMP_NUM_THREADS"], "cpu_affinity": affinity,
            "compiler": compiler_version(), "c_flags": " ".join(FLAGS_PARITY), "python": platform.python_version(),
            "torch": torch.__version__, "frame_cells": cx.FRAME_CELLS}


@pytest.fixture(scope="session")
def bench_data():
    """Training and validation tables and one fixed 1,100-cell frame from distinct simulated scans
    (4, 1 and 1; sequence 08, seed 13: none of the packaged model's training scans). The packaged
    model's own domain: on synthetic columns nearly every cell clips, which would time the models'
    clipping and out-of-grid paths instead of their formulas."""
    settings = BuildSettings()
    tables = [scan_table(simulate_scan(BENCH_SEED, i, "hdl64", "08"), settings) for i in range(6)]
    return concat_tables(tables[:4], settings.names), tables[4], cx.frame_of(tables[5], cx.FRAME_CELLS)


@pytest.fixture(scope="session")
def travkan_model(bench_data):
    """The packaged default model when present, else [29, 24, 2] trained briefly through G 8 -> 40 -> 48."""
    from travkan_codegen.model.checkpoint import load_checkpoint
    from travkan_codegen.model.training import build_travkan, fit

    train, val, frame = bench_data
    if (DEFAULT_DIR / "model.pt").is_file():
        model = load_checkpoint(DEFAULT_DIR / "model.pt")
        if list(model.feature_names) == frame.feature_names:
            return model
    cfg = TrainConfig(stages=(Stage(8, 3), Stage(40, 1), Stage(48, 1)), batch_size=2048, grid_update_epochs=2)
    model = build_travkan(train.feature_names, cfg)
    fit(model, train, val, cfg, quiet=True)
    return model.eval()


class Runners:
    """Builds each model's runner on first use, so ``-k lite_c`` trains nothing else."""

    def __init__(self, data, travkan) -> None:
        self.train, self.val, self.frame = data
        self.travkan = travkan
        self.cache: dict[str, cx.Runner] = {}
        self.lite = self._packaged_lite()

    def _packaged_lite(self):
        """The packaged lite.json when it belongs to the benchmarked model (saves a minutes-long symbolic fit)."""
        from travkan_codegen.ir.manifest import IR
        from travkan_codegen.model.checkpoint import model_sha256

        path = DEFAULT_DIR / "lite.json"
        if not path.is_file():
            return None
        ir = IR.from_json(path)
        return ir if ir.model.sha256 == model_sha256(self.travkan) else None

    def get(self, name: str) -> cx.Runner:
        if name not in self.cache:
            self.cache[name] = self._build(name)
        return self.cache[name]

    def _build(self, name: str) -> cx.Runner:
        if name == "torch_kan":
            return cx.torch_runner(name, self.travkan, self.frame)
        if name == "pykan":
            pytest.importorskip("kan", reason="pykan not installed (optional peer: pip install pykan==0.2.8)")
            return cx.pykan_runner(self.travkan, self.frame)
        if name in ("spline_c", "spline_numpy", "lite_c", "lite_numpy"):
            if name.startswith("lite") and self.lite is None:
                self.lite = cx.lite_ir(self.travkan, self.train, self.val)
            return cx.codegen_runner(name, self.travkan, self.frame, lite=self.lite)
        cfg = TrainConfig(stages=(Stage(8, 1),), batch_size=2048)
        if name in ("tl2cgen_xgboost", "emlearn_mlp"):
            try:
                return cx.peer_runner(self._peer(name, cfg), self.frame)
            except cx.NotMeasured as exc:
                pytest.skip(str(exc))
        family = {"mlp_pp": "mlp++"}.get(name, name)
        options = {
            # timing is proportional to the number of support vectors: fit on 4,000 cells (about 1-2k SVs)
            "psvm": {"max_samples": 4000},
            # 3000 trees of depth 6, early stopping off so all of them exist, one thread
            "xgboost": {"n_estimators": 3000, "max_depth": 6, "early_stopping_rounds": None, "n_jobs": 1},
        }.get(family)
        # the neural models' speed does not depend on their training: one epoch on 1,000 cells
        train = self.train if family in ("psvm", "xgboost") else self.train.subset(np.arange(1000))
        model = BASELINES[family](train, self.val, cfg, True, options)
        return cx.model_runner(model, self.frame)

    def _peer(self, name: str, cfg) -> peers.CompiledPeer:
        """The peers as shipped: the XGBoost recipe (up to 3000 trees of depth 6, early stopping on
        validation) through tl2cgen; the MLP peer's recipe through emlearn."""
        if name == "tl2cgen_xgboost":
            for package in ("tl2cgen", "treelite"):  # skip before boosting
                peers.require(package)
            return peers.tl2cgen_xgboost(BASELINES["xgboost"](self.train, self.val, cfg, True, {"n_jobs": 1}))
        peers.require("emlearn")
        return peers.emlearn_mlp(peers.train_mlp_peer(self.train, self.val))


@pytest.fixture(scope="session")
def runners(bench_data, travkan_model) -> Runners:
    return Runners(bench_data, travkan_model)
