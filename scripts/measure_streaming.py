"""Peak memory and time of one training epoch on a table folder of N cells (default 10 million).

Writes a synthetic folder of float32 shards (29 features with a learnable pattern, as
tests/_synthetic.py) outside the repository, then runs ``travkan-codegen train`` on it in a child
process for one epoch of a small TravKAN and reports the child's peak RSS (getrusage of the
children, the same figure /usr/bin/time -v prints as "Maximum resident set size"), wall time and
CPU time (wall time on a shared machine says little):

    nice -n 10 .venv/bin/python scripts/measure_streaming.py --cells 10000000 --work /tmp/tk-stream

Reuses the folder when it is already there (same --cells and --shard-rows). Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from travkan_codegen.data.features import feature_names
from travkan_codegen.data.shards import DEFAULT_MAX_ROWS
from travkan_codegen.data.table import FeatureTable, save_table

RECIPE = "hidden = 8\nbatch_size = 30000\ngrid_update_epochs = 1\n[[stages]]\ngrid = 5\nepochs = 1\n"


def shard(rows: int, seed: int, frame: str) -> FeatureTable:
    """Rows whose label follows a few columns non-linearly (so the epoch learns something)."""
    names = feature_names()
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(rows, len(names))).astype(np.float32)
    latent = 1.2 * X[:, 0] + np.sin(2.0 * X[:, 1]) - 0.8 * np.abs(X[:, 2]) + 0.3
    y = (latent + rng.normal(0, 0.6, rows) > 0).astype(np.int8)
    scans = np.arange(rows) // 3400  # about one scan's cells each
    return FeatureTable(X, y, names, np.char.add(f"{frame}/", scans.astype(str)), (np.arange(rows) % 8192).astype(np.int32))


def write_folder(folder: Path, cells: int, shard_rows: int, seed: int) -> None:
    stamp = folder / "done.json"
    if stamp.is_file() and json.loads(stamp.read_text()) == {"cells": cells, "shard_rows": shard_rows, "seed": seed}:
        return
    folder.mkdir(parents=True, exist_ok=True)
    for i, start in enumerate(range(0, cells, shard_rows)):
        save_table(shard(min(shard_rows, cells - start), seed + i, f"{i:03d}"), folder / f"{i:03d}.npz")
    stamp.write_text(json.dumps({"cells": cells, "shard_rows": shard_rows, "seed": seed}))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=10_000_000)
    ap.add_argument("--val-cells", type=int, default=500_000)
    ap.add_argument("--shard-rows", type=int, default=DEFAULT_MAX_ROWS)
    ap.add_argument("--work", default="/tmp/tk-stream", help="where the synthetic folders go (outside the repo)")
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    work = Path(args.work)
    t0 = time.perf_counter()
    write_folder(work / "train", args.cells, args.shard_rows, 0)
    write_folder(work / "val", args.val_cells, args.shard_rows, 10_000)
    (work / "epoch.toml").write_text(RECIPE)
    t1 = time.perf_counter()
    cmd = [sys.executable, "-m", "travkan_codegen", "train", "--quiet", "--device", args.device, "--train",
           str(work / "train"), "--val", str(work / "val"), "--config", str(work / "epoch.toml"),
           "--out", str(work / "model.pt")]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    t2 = time.perf_counter()
    if proc.returncode:
        print(proc.stderr, file=sys.stderr)
        return proc.returncode
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    peak_kib = usage.ru_maxrss  # Linux: KiB
    print(json.dumps({"cells": args.cells, "val_cells": args.val_cells, "shard_rows": args.shard_rows,
                      "shards": len(list((work / "train").glob("*.npz"))), "recipe": RECIPE.replace("\n", "; "),
                      "peak_rss_mib": round(peak_kib / 1024, 1), "train_seconds": round(t2 - t1, 1),
                      "train_cpu_seconds": round(usage.ru_utime + usage.ru_stime, 1),
                      "write_seconds": round(t1 - t0, 1), "train_output": proc.stdout.strip()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
