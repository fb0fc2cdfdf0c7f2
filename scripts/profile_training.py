"""Where each CPU second of ``travkan-codegen train`` goes: the verb run in this process under cProfile
(CPU time), summed into the phases of an epoch (docs/training.md, "Where an epoch's time goes").

    taskset -c 0 .venv/bin/python scripts/profile_training.py --train T.npz --val V.npz --grid 8 --epochs 2

Default tables: the training benchmark's (build/bench-training/600000/, made by
tests/bench/test_bench_training.py). Prints a Markdown table: phase, CPU s, share of the verb.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# (label, file suffix, function names): the cumulative CPU time of those functions over all their calls;
# nested phases are indented. The second names are the same phases before the sparse layer (main at 047cd81).
PHASES = [
    ("train verb (everything below)", "commands/train.py", ("run",)),
    ("  read the tables", "data/shards.py", ("open_table",)),
    ("  fit", "model/training.py", ("fit",)),
    ("    normalisation statistics", "model/kan.py", ("set_normalization",)),
    ("    batches (shuffle, gather)", "model/streaming.py", ("batches",)),
    ("    step: forward + loss", "model/training.py", ("loss",)),
    ("    step: backward", "torch/_tensor.py", ("backward",)),
    ("    step: AdamW", "torch/optim/adam.py", ("step",)),
    ("    grid updates (knots from samples, refit)", "model/kan.py", ("update_grids",)),
    ("    validation every epoch", "model/training.py", ("_validate", "_val_loss")),
    ("    best state copies", "copy.py", ("deepcopy",)),
    ("  operating threshold", "evaluation/threshold.py", ("choose_threshold",)),
    ("  validation scores for it (now kept from the best epoch)", "model/scores.py", ("table_scores",)),
    ("  checkpoint", "model/checkpoint.py", ("save_checkpoint",)),
    ("every KAN forward (steps, validation, grid updates)", "model/kan.py", ("forward_normalized",)),
    ("  their bases (span search, de Boor)", "model/kan.py", ("_local_bases", "_padded_basis")),
]


def recipe(work: Path, grid: int, epochs: int) -> Path:
    """The default recipe with its stage at ``grid`` for ``epochs`` (knot updates only at G = 8, as the
    paper's first stage; at another grid as a later stage: none)."""
    from travkan_codegen.model.training import DEFAULT_CONFIG

    text = DEFAULT_CONFIG.read_text().replace("epochs = 100", f"epochs = {epochs}")
    if grid != 8:
        text = text.replace("grid = 8\n", f"grid = {grid}\n").replace("grid_update_epochs = 5", "grid_update_epochs = 0")
    path = work / "recipe.toml"
    path.write_text(text)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    bench = ROOT / "build" / "bench-training" / "600000"
    ap.add_argument("--train", default=str(bench / "train.npz"))
    ap.add_argument("--val", default=str(bench / "val.npz"))
    ap.add_argument("--grid", type=int, default=8)
    ap.add_argument("--epochs", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(1)
    from travkan_codegen.cli import main as cli

    torch.optim.AdamW(torch.nn.Linear(1, 1).parameters())  # torch's one-off import of its compiler stack
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["train", "--quiet", "--device", "cpu", "--train", args.train, "--val", args.val, "--config",
                str(recipe(Path(tmp), args.grid, args.epochs)), "--out", str(Path(tmp) / "m.pt")]
        prof = cProfile.Profile(time.process_time)
        start = time.process_time()
        prof.runcall(cli, argv)
        total = time.process_time() - start
    stats = pstats.Stats(prof).stats
    verb = None
    print(f"| phase (train, G = {args.grid}, {args.epochs} epochs) | CPU s | share |\n|---|---:|---:|")
    for label, suffix, funcs in PHASES:
        cum = sum(v[3] for (path, _, name), v in stats.items() if name in funcs and path.endswith(suffix))
        verb = cum if verb is None else verb
        print(f"| {label.replace('  ', '&nbsp;&nbsp;')} | {cum:.2f} | {100 * cum / verb:.0f} % |")
    print(f"\nwhole call {total:.2f} CPU s (with cProfile's own overhead)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
