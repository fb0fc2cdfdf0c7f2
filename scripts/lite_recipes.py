"""Which training recipe gives the best TravKAN-Lite? Train each recipe, let `symbolic --val` choose its
Lite, and compare every model and Lite with the paper-protocol TravKAN on the same cells.

Data: the default model's simulated scans (train/make_default.sh: HDL-64E, seed 1, sequence 00
train/val 80/20 by scan, sequence 08 test; --sim-scans per sequence) and the SemanticKITTI split
(frames 0-1 train, 20 % of their cells validate, frame 2 tests). Every step is a CLI call
(`travkan-codegen simulate / features / train / symbolic`), so the figures are those of the tools
users run. `symbolic` runs on one core (taskset -c 0, OMP_NUM_THREADS=1, --jobs 1). Steps whose
output exists in --work are reused (delete it to rerun).

Each recipe's Lite is the one `symbolic` returns with its default constraint (on the validation
table, against that recipe's own full model). The chosen recipe is the one whose Lite has the fewest
parameters among those within --max-auc-drop (ROC AUC) and --max-balacc-drop (balanced accuracy) of
the paper model (the reference recipe) on validation; test is reported only. Drops are in
percentage points; positive = worse.

    nice -n 10 .venv/bin/python scripts/lite_recipes.py --recipes train/configs/travkan-coarse.toml \
        train/configs/travkan-sparse.toml train/ablations/recipes/sparse-pruned.toml --out build/lite-recipes/report.md
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from travkan_codegen.data.table import load_table, save_table  # noqa: E402
from travkan_codegen.ir.reference import forward as lite_forward  # noqa: E402
from travkan_codegen.ir.manifest import IR  # noqa: E402
from travkan_codegen.model.checkpoint import load_checkpoint  # noqa: E402
from travkan_codegen.model.metrics import balanced_accuracy, roc_auc  # noqa: E402

CLI = [sys.executable, "-m", "travkan_codegen.cli"]
ONE_CORE = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def call(args: list[str], one_core: bool = False) -> dict:
    """Run a CLI step; returns wall and CPU seconds (children's user + system time)."""
    env = {**os.environ, **ONE_CORE}
    prefix = ["taskset", "-c", "0"] if one_core and shutil.which("taskset") else []
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(prefix + CLI + args, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(args)}\n{proc.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": round(wall, 1), "cpu_s": round(cpu, 1), "stdout": proc.stdout.strip()}


# -- data ------------------------------------------------------------------------------------------
def sim_tables(work: Path, scans: int) -> dict[str, Path]:
    out = {s: work / f"sim_{s}.npz" for s in ("train", "val", "test")}
    if not all(p.is_file() for p in out.values()):
        call(["simulate", "--out", str(work / "scans"), "--scans", str(scans), "--sequences", "00,08", "--seed", "1",
              "--quiet"])
        call(["features", "--dataset", "semantickitti", "--root", str(work / "scans"), "--split", "kitti",
              "--out", str(work / "sim.npz"), "--jobs", "2", "--quiet"])
    return out


def kitti_tables(work: Path, root: Path, seed: int = 0) -> dict[str, Path] | None:
    """Frames 0-1: 80 % of the cells train, 20 % validate (seeded); frame 2 tests."""
    out = {s: work / f"kitti_{s}.npz" for s in ("train", "val", "test")}
    if all(p.is_file() for p in out.values()):
        return out
    if not (root / "sequences" / "00" / "velodyne").is_dir():
        return None
    call(["features", "--dataset", "semantickitti", "--root", str(root), "--sequences", "00",
          "--out", str(work / "kitti_all.npz"), "--quiet"])
    table = load_table(work / "kitti_all.npz")
    frames = sorted(set(table.frame_id.tolist()))
    if len(frames) < 3:
        return None
    first = np.flatnonzero(np.isin(table.frame_id, frames[:2]))
    perm = np.random.default_rng(seed).permutation(first.size)
    n_val = first.size // 5
    save_table(table.subset(np.sort(first[perm[n_val:]])), out["train"])
    save_table(table.subset(np.sort(first[perm[:n_val]])), out["val"])
    save_table(table.subset(np.flatnonzero(table.frame_id == frames[2])), out["test"])
    return out


# -- scoring ---------------------------------------------------------------------------------------
def scores(margin: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """ROC AUC and balanced accuracy at margin > 0, in points, by name."""
    return {"roc_auc": 100.0 * roc_auc(y, margin), "bal_acc": 100.0 * balanced_accuracy(y, margin > 0)}


def model_margin(model, X: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        logits = model(torch.from_numpy(X)).double().numpy()
    return logits[:, 1] - logits[:, 0]


def lite_margin(ir: IR, X: np.ndarray) -> np.ndarray:
    logits, _ = lite_forward(ir, X)
    return logits[:, 1] - logits[:, 0]


def active_edges(model) -> list[int]:
    return [int((layer.mask != 0).sum()) for layer in model.layers]


# -- one recipe on one dataset ----------------------------------------------------------------------
def run_recipe(name: str, recipe: Path, tables: dict[str, Path], work: Path) -> list[dict]:
    """The recipe's full model and the Lite `symbolic` chooses on the validation table (default constraint)."""
    work.mkdir(parents=True, exist_ok=True)
    model_path, timing_path = work / "model.pt", work / "timing.json"
    if not model_path.is_file():
        t = call(["train", "--train", str(tables["train"]), "--val", str(tables["val"]), "--out", str(model_path),
                  "--config", str(recipe), "--quiet"])
        timing_path.write_text(json.dumps(t))
    train_time = json.loads(timing_path.read_text()) if timing_path.is_file() else {}
    model = load_checkpoint(model_path)
    split = {s: load_table(tables[s]) for s in ("val", "test")}
    full = {"recipe": name, "form": "full", "grid": model.grid_size, "edges": active_edges(model),
            **{f"train_{k}": v for k, v in train_time.items() if k != "stdout"},
            **{f"{s}_{k}": v for s in split for k, v in scores(model_margin(model, split[s].X), split[s].y).items()}}
    lite_path, lt_path = work / "lite.json", work / "lite.timing.json"
    if not lite_path.is_file():
        t = call(["symbolic", "--model", str(model_path), "--data", str(tables["train"]), "--val", str(tables["val"]),
                  "--out", str(lite_path), "--jobs", "1", "--quiet"], one_core=True)
        lt_path.write_text(json.dumps(t))
    t = json.loads(lt_path.read_text())
    ir = IR.from_json(lite_path)
    lite = {"recipe": name, "form": "lite", "params": ir.report["n_params"]["total"],
            "spline_edges": ir.report["chosen"]["spline_edges"], "symbolic_wall_s": t["wall_s"],
            "symbolic_cpu_s": t["cpu_s"],
            **{f"{s}_{k}": v for s in split for k, v in scores(lite_margin(ir, split[s].X), split[s].y).items()}}
    return [full, lite]


def add_drops(rows: list[dict], reference: dict) -> None:
    for r in rows:
        for s in ("val", "test"):
            r[f"{s}_auc_drop"] = reference[f"{s}_roc_auc"] - r[f"{s}_roc_auc"]
            r[f"{s}_balacc_drop"] = reference[f"{s}_bal_acc"] - r[f"{s}_bal_acc"]


def choose(rows: list[dict], max_auc: float, max_balacc: float) -> dict | None:
    """The smallest Lite of any recipe meeting the drops against the reference on validation."""
    ok = [r for r in rows if r["form"] == "lite" and r["val_auc_drop"] <= max_auc and r["val_balacc_drop"] <= max_balacc]
    return min(ok, key=lambda r: r["params"]) if ok else None


# -- report ----------------------------------------------------------------------------------------
def markdown(results: dict[str, list[dict]], chosen: dict[str, dict], args: argparse.Namespace) -> str:
    lines = ["# Lite recipes", "", f"`{' '.join(sys.argv)}`", "",
             f"Drops (points) against the paper-protocol TravKAN ({args.reference.name}) on the same cells; "
             f"each Lite is what `symbolic --val` chooses (its default constraint, against its own full model); "
             f"chosen recipe = fewest Lite parameters with validation drops against the reference <= "
             f"{args.max_auc_drop} (ROC AUC) and <= {args.max_balacc_drop} (bal. acc.). Symbolic times: one core, "
             f"shared machine (wall inflated).", ""]
    for ds, rows in results.items():
        lines += [f"## {ds}", "", "| recipe | form | params | spline edges | val AUC drop | val bal.acc drop | "
                  "test AUC drop | test bal.acc drop | test ROC AUC | test bal.acc | symbolic wall/CPU s |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in rows:
            mark = " **(chosen)**" if chosen.get(ds) is r else ""
            sy = f"{r['symbolic_wall_s']:.0f} / {r['symbolic_cpu_s']:.0f}" if "symbolic_wall_s" in r else ""
            lines.append(f"| {r['recipe']} | {r['form']}{mark} | {r.get('params', '-')} | {r.get('spline_edges', '-')} | "
                         f"{r['val_auc_drop']:.2f} | {r['val_balacc_drop']:.2f} | {r['test_auc_drop']:.2f} | "
                         f"{r['test_balacc_drop']:.2f} | {r['test_roc_auc']:.2f} | {r['test_bal_acc']:.2f} | {sy} |")
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--recipes", nargs="+", type=Path, required=True, help="training recipes (TOML) to compare")
    p.add_argument("--reference", type=Path, default=REPO / "train" / "configs" / "travkan.toml",
                   help="the paper-protocol recipe the drops are measured against (trained if not listed)")
    p.add_argument("--datasets", default="sim,kitti", help="sim and/or kitti")
    p.add_argument("--sim-scans", type=int, default=30, help="simulated scans per sequence (default 30, as make_default.sh)")
    p.add_argument("--kitti-root", type=Path, default=REPO.parent / "shared" / "data" / "semantickitti")
    p.add_argument("--max-auc-drop", type=float, default=0.5)
    p.add_argument("--max-balacc-drop", type=float, default=1.0)
    p.add_argument("--work", type=Path, default=REPO / "build" / "lite-recipes")
    p.add_argument("--out", type=Path, required=True, help="markdown report; the rows go to the same name .json")
    args = p.parse_args()
    recipes = list(dict.fromkeys([args.reference, *args.recipes]))
    results: dict[str, list[dict]] = {}
    chosen: dict[str, dict] = {}
    for ds in args.datasets.split(","):
        data_dir = args.work / (f"sim{args.sim_scans}" if ds == "sim" else "kitti")
        data_dir.mkdir(parents=True, exist_ok=True)
        tables = sim_tables(data_dir, args.sim_scans) if ds == "sim" else kitti_tables(data_dir, args.kitti_root)
        if tables is None:
            print(f"{ds}: no data, skipped", file=sys.stderr)
            continue
        rows = []
        for recipe in recipes:
            print(f"{ds}: {recipe.name}", file=sys.stderr)
            rows += run_recipe(recipe.stem, recipe, tables, data_dir / recipe.stem)
        reference = next(r for r in rows if r["recipe"] == args.reference.stem and r["form"] == "full")
        add_drops(rows, reference)
        best = choose(rows, args.max_auc_drop, args.max_balacc_drop)
        if best is not None:
            chosen[ds] = best
        results[ds] = rows
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(markdown(results, chosen, args) + "\n")
    args.out.with_suffix(".json").write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
    print(args.out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
