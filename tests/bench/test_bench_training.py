"""CPU cost of training per million cell-epochs, side by side in one run, one thread.

Run (the figures in docs/training.md and docs/full-dataset.md):

    taskset -c 0 .venv/bin/python -m pytest tests/bench/test_bench_training.py --benchmark-only -p no:randomly \
        --benchmark-json build/bench-training.json && .venv/bin/python scripts/training_ratios.py build/bench-training.json

Every case trains for ``EPOCHS`` epochs over the same ``TRAVKAN_BENCH_TRAIN_ROWS`` (default 600,000)
simulated HDL-64E cells (the tables are cached under build/bench-training/), batch 30,000, AdamW, and is
timed in CPU seconds (``time.process_time``: wall time on a shared machine says little):

- ``mlp``: the reference, a plain torch MLP 29-256-256-2 (shuffle, forward, cross-entropy, backward,
  AdamW step per batch);
- ``steps_G8`` / ``steps_G48``: the same bare loop on a [29, 24, 2] TravKAN: the steps alone;
- ``train_G8`` / ``train_G48``: the whole ``travkan-codegen train`` verb in this process (table
  loading, normalisation, grid updates, validation every epoch, the best state, the threshold on the
  validation table, the checkpoint): the default recipe cut to ``EPOCHS`` epochs (both of them move
  the knots: the recipe's first 5 epochs do, so this is a real run's worst case), and at G = 48 as
  the paper's last stage trains (no knot updates; its one refinement at the start of the stage is
  timed in docs/training.md);
- ``fit_G8`` / ``fit_G48``: the protocol alone (``model.training.fit`` on the tables already in memory, the
  same recipes): the steps plus the epoch machinery (normalisation, batching, knot updates, validation
  every epoch, best states), without the verb's table reading, threshold and checkpoint;
- ``folder_G8``: ``train_G8`` on the same rows as a table folder (``FOLDER_SHARDS`` shards, streamed two at a
  time, as a full dataset trains: docs/full-dataset.md).

The targets: train_G8 <= 1.5 x mlp, train_G48 <= 2 x mlp; fit / steps - 1 <= 20 % (the machinery).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn
from torch.nn import functional as F

from travkan_codegen.cli import main
from travkan_codegen.data.dataset import BuildSettings, concat_tables, scan_table
from travkan_codegen.data.table import load_table, save_table
from travkan_codegen.model.kan import TravKAN
from travkan_codegen.model.training import DEFAULT_CONFIG, build_travkan, fit, load_config
from travkan_codegen.sim.lidar import simulate_scan

ROOT = Path(__file__).resolve().parents[2]
ROWS = int(os.environ.get("TRAVKAN_BENCH_TRAIN_ROWS", "600000"))
EPOCHS = 2
BATCH = 30_000
SEED = 21


FOLDER_SHARDS = 6


@pytest.fixture(scope="module")
def tables(tmp_path_factory) -> tuple[Path, Path]:
    """At least ROWS training cells and a fifth as many validation cells from distinct simulated scans
    (sequence 00, seed 21), built once and cached as .npz files."""
    where = ROOT / "build" / "bench-training" / str(ROWS)
    paths = where / "train.npz", where / "val.npz"
    if not all(p.is_file() for p in paths):
        where.mkdir(parents=True, exist_ok=True)
        settings, index = BuildSettings(), 0
        for path, rows in zip(paths, (ROWS, ROWS // 5)):
            parts, total = [], 0
            while total < rows:
                parts.append(scan_table(simulate_scan(SEED, index, "hdl64", "00"), settings))
                total, index = total + len(parts[-1]), index + 1
            save_table(concat_tables(parts, settings.names).subset(np.arange(rows)), path)
    return paths


@pytest.fixture(scope="module")
def folders(tables) -> tuple[Path, Path]:
    """The same tables as folders of FOLDER_SHARDS shards each (cached beside them)."""
    out = []
    for path in tables:
        folder = path.with_suffix("")
        if not folder.is_dir():
            table = load_table(path)
            folder.mkdir()
            for i, idx in enumerate(np.array_split(np.arange(len(table)), FOLDER_SHARDS)):
                save_table(table.subset(idx), folder / f"{i:03d}.npz")
        out.append(folder)
    return out[0], out[1]


def _mlp(d: int) -> nn.Module:
    torch.manual_seed(0)
    return nn.Sequential(nn.Linear(d, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 2))


def _bare_loop(model: nn.Module, X: torch.Tensor, y: torch.Tensor) -> None:
    """What any torch training loop does, and nothing else."""
    opt = torch.optim.AdamW(model.parameters(), lr=0.005, weight_decay=1e-5)
    gen = torch.Generator().manual_seed(0)
    for _ in range(EPOCHS):
        order = torch.randperm(X.shape[0], generator=gen)
        for start in range(0, X.shape[0], BATCH):
            idx = order[start : start + BATCH]
            loss = F.cross_entropy(model(X[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            loss.item()


def _recipe(work: Path, grid: int) -> Path:
    """The default recipe with its one stage cut to EPOCHS epochs; at G = 48 without knot updates."""
    text = DEFAULT_CONFIG.read_text().replace("epochs = 100", f"epochs = {EPOCHS}")
    if grid != 8:
        text = text.replace("grid = 8\n", f"grid = {grid}\n").replace("grid_update_epochs = 5", "grid_update_epochs = 0")
    assert f"epochs = {EPOCHS}" in text and f"grid = {grid}\n" in text
    path = work / f"g{grid}.toml"
    path.write_text(text)
    return path


CASES = ["mlp", "steps_G8", "steps_G48", "fit_G8", "fit_G48", "train_G8", "train_G48", "folder_G8"]


@pytest.mark.benchmark(group="training", timer=time.process_time, disable_gc=True)
@pytest.mark.parametrize("case", CASES)
def test_training_cost(benchmark, provenance, tables, folders, tmp_path, case):
    train_path, val_path = tables
    train = load_table(train_path)
    X, y = torch.from_numpy(train.X).float(), torch.from_numpy(train.y.astype(np.int64))
    torch.optim.AdamW(nn.Linear(1, 1).parameters())  # torch imports its compiler stack on the first optimizer
    if case == "mlp":
        run = lambda: _bare_loop(_mlp(X.shape[1]), X, y)  # noqa: E731
    elif case.startswith("steps"):
        def run():
            model = TravKAN(train.feature_names, 24, int(case[7:]))
            model.set_normalization(X)
            _bare_loop(model, X, y)
    elif case.startswith("fit"):
        cfg = load_config(_recipe(tmp_path, int(case[5:])))
        val = load_table(val_path)

        def run():
            fit(build_travkan(train.feature_names, cfg), train, val, cfg, quiet=True)
    else:
        data = folders if case.startswith("folder") else tables
        argv = ["train", "--quiet", "--device", "cpu", "--train", str(data[0]), "--val", str(data[1]),
                "--config", str(_recipe(tmp_path, int(case.split("_G")[1]))), "--out", str(tmp_path / "m.pt")]
        run = lambda: main(argv)  # noqa: E731
    result = benchmark.pedantic(run, rounds=3, iterations=1)
    assert result in (None, 0)
    cell_epochs = len(train) * EPOCHS / 1e6
    benchmark.extra_info.update(provenance)
    benchmark.extra_info.update({"rows": len(train), "val_rows": len(load_table(val_path)), "epochs": EPOCHS,
                                 "batch": BATCH, "million_cell_epochs": cell_epochs})
