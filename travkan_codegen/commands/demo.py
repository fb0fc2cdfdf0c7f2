"""``travkan-codegen demo``: the main job end to end on simulated data (what ``make demo`` runs).

simulate -> features -> train -> symbolic -> export C and NumPy (both forms) -> verify parity ->
per-frame timing, then a summary. Each stage runs through its own CLI verb, so the demo
exercises exactly what a user types; the figures in the summary are recomputed from the files.
The timing and parity modules are imported after the stages ran: they pull in sympy, scipy,
xgboost and scikit-learn, seconds of start-up that ``--help`` does without.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from ..atomic import check_output
from ..data.features import DEFAULT_FEATURE_SET, feature_names
from ..data.table import FeatureTable, load_table
from ..errors import InputError, check_count, spelled
from ..evaluation.sizes import human_bytes
from ..ir.lowering import ir_from_model
from ..ir.manifest import IR
from ..model.checkpoint import load_checkpoint
from ..model.metrics import as_percent, compute_metrics
from ..model.training import check_size, load_config
from ..sim.lidar import MAX_SCANS, SIMULATION_INFO
from . import Parser, export, features, flag_spelling, simulate, symbolic, train, verify

DEMO_CONFIG = Path(__file__).resolve().parents[2] / "train" / "configs" / "demo.toml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the whole pipeline on simulated scans and print a summary",
                       description="simulate -> features -> train -> symbolic -> export C/NumPy -> verify -> bench.")
    p.add_argument("--out", default="demo-out", help="working folder (default demo-out)")
    p.add_argument("--scans", type=int, default=12, help="simulated scans per sequence: 00 train/val, 08 test (default 12)")
    p.add_argument("--seed", type=int, default=1, help="simulator seed (default 1)")
    p.add_argument("--config", default=str(DEMO_CONFIG), help="training recipe (default train/configs/demo.toml)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes for features and symbolic fitting (default 2)")
    p.set_defaults(func=run)


def _stage_verbs() -> argparse.ArgumentParser:
    """The stage verbs, registered exactly as the CLI registers them."""
    parser = Parser(prog="travkan-codegen")
    sub = parser.add_subparsers(dest="command", required=True)
    for verb in (simulate, features, train, symbolic, export, verify):
        verb.register(sub)
    return parser


def _stage(title: str, argv: list[str]) -> float:
    print(f"\n== {title}: travkan-codegen {' '.join(argv)}", flush=True)
    parser = _stage_verbs()
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    try:
        with spelled(flag_spelling(parser, args.command)):
            rc = int(args.func(args) or 0)
    except InputError as exc:
        raise InputError(f"demo stage '{title}': {exc}") from None
    if rc != 0:
        raise InputError(f"demo stage '{title}' failed with exit code {rc}")
    return time.perf_counter() - t0


def _frame_rows(model: torch.nn.Module, lite_path: Path, test: FeatureTable) -> dict[str, dict]:
    """Parameters, flash (object text+data) and median ms per 1,100-cell frame, one thread, side by
    side (indicative; tests/bench is the reference)."""
    from ..evaluation.runners import c_runner, frame_of, measure, single_thread, torch_runner

    single_thread()
    frame = frame_of(test)
    runners = {
        "spline C": c_runner("spline_c", ir_from_model(model), frame),
        "lite C": c_runner("lite_c", IR.from_json(lite_path), frame),
        "torch KAN": torch_runner("torch_kan", model, frame),
    }
    return {name: {"params": r.n_params, "flash": r.size_bytes, "ms": measure(r)["median_ms"]}
            for name, r in runners.items()}


def _frame_summary(rows: dict[str, dict]) -> list[str]:
    """The Lite next to the spline (and torch): parameters, flash, time; the Lite's speed-up."""
    lines = [f"{'':10s} {'params':>8s} {'flash':>10s} {'ms/frame':>9s}   (one core, 1,100 cells, median; flash = "
             "object text+data at -O2, `make firmware` links the Cortex-M4F figure)"]
    for name, r in rows.items():
        flash = human_bytes(r["flash"]) if name.endswith(" C") else "—"
        lines.append(f"{name:10s} {r['params']:>8,d} {flash:>10s} {r['ms']:>9.3f}")
    speedup = rows["spline C"]["ms"] / rows["lite C"]["ms"]
    shown = f"{speedup:.2g}" if speedup < 10 else f"{speedup:.0f}"
    lines.append(f"lite C is {shown}x the speed of spline C (target >= 8x: {'met' if speedup >= 8 else 'NOT met'});"
                 f" spline C is {rows['torch KAN']['ms'] / rows['spline C']['ms']:.0f}x torch")
    return lines


def _lite_metrics(model: torch.nn.Module, lite: IR, test: FeatureTable) -> dict[str, dict[str, float]]:
    """Full (float64: converts ``model`` in place) and Lite metrics (its generated NumPy) on the same test cells."""
    from ..evaluation.generated_code import generated, load_numpy

    with torch.no_grad():
        full = model.double()(torch.from_numpy(test.X).double()).numpy()
    lite = load_numpy(*generated(lite, "numpy")).predict_logits(test.X.astype(np.float64))
    score = {"TravKAN": full[:, 1] - full[:, 0], "TravKAN-Lite": lite[:, 1] - lite[:, 0]}
    out = {k: as_percent(compute_metrics(test.y, v)) for k, v in score.items()}
    out["TravKAN-Lite"]["agreement"] = 100.0 * float(((full.argmax(1) == lite.argmax(1))).mean())
    return out


def _plan(args: argparse.Namespace, out: Path) -> list[tuple[str, str, list[str]]]:
    """(timing key, title, argv) of every stage, in order."""
    scans, tables, gen = out / "scans", out / "tables", out / "generated"
    model_path, lite_path = out / "model.pt", out / "lite.json"
    train, val, test = (str(tables / f"sim_{p}.npz") for p in ("train", "val", "test"))
    plan = [
        ("simulate", "simulate", ["simulate", "--out", str(scans), "--scans", str(args.scans), "--sequences", "00,08",
                                  "--seed", str(args.seed), "--quiet"]),
        ("features", "features", ["features", "--dataset", "semantickitti", "--root", str(scans), "--split", "kitti",
                                  "--out", str(tables / "sim.npz"), "--jobs", str(args.jobs), "--quiet"]),
        ("train", "train", ["train", "--train", train, "--val", val, "--out", str(model_path), "--config", args.config,
                            "--quiet"]),
        # --best-effort: a demo-length training may leave no Lite within the default constraint; the
        # closest one is written and the summary says so
        ("symbolic", "symbolic", ["symbolic", "--model", str(model_path), "--data", train, "--val", val, "--test", test,
                                  "--out", str(lite_path), "--jobs", str(args.jobs), "--best-effort", "--quiet"]),
    ]
    plan += [("export", f"export {form} {target}", ["export", "--target", target, "--form", form, "--model",
                                                     str(model_path), "--lite", str(lite_path), "--out", str(gen),
                                                     "--quiet"]) for target in ("c", "numpy") for form in ("lite", "spline")]
    plan.append(("verify", "verify", ["verify", "--model", str(model_path), "--lite", str(lite_path), "--data", test]))
    return plan


def _check_plan(args: argparse.Namespace, out: Path, plan: list[tuple[str, str, list[str]]]) -> None:
    """Everything a stage would refuse minutes later, refused now in one line: the numbers, the
    recipe, every output path, and each stage's arguments as its verb parses them."""
    check_count(args.scans, "--scans", 1, MAX_SCANS)
    check_count(args.jobs, "--jobs")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: must be >= 0")
    check_size(load_config(args.config), len(feature_names(DEFAULT_FEATURE_SET)), f"--config {args.config}")
    check_output(out / "scans", "--out", "whole", SIMULATION_INFO, "an earlier simulate output")
    for name in ("tables/sim_train.npz", "tables/sim_val.npz", "tables/sim_test.npz", "model.pt", "lite.json"):
        check_output(out / name, "--out")
    check_output(out / "generated", "--out", "into")
    parser = _stage_verbs()
    for _, _, argv in plan:
        parser.parse_args(argv)


def run(args: argparse.Namespace) -> int:
    out = check_output(args.out, "--out", "into")
    plan = _plan(args, out)
    _check_plan(args, out, plan)
    t: dict[str, float] = {}
    for key, title, argv in plan:
        t[key] = t.get(key, 0.0) + _stage(title, argv)
    gen, model_path, lite_path = out / "generated", out / "model.pt", out / "lite.json"
    test = out / "tables" / "sim_test.npz"
    model, test_table = load_checkpoint(model_path), load_table(test, "--test")
    frame_rows = _frame_rows(model, lite_path, test_table)
    metrics = _lite_metrics(model, IR.from_json(lite_path), test_table)
    print("\n== summary")
    print(f"test cells: {len(test_table)} from simulated sequence 08")
    for name, m in metrics.items():
        extra = f"  argmax agreement with TravKAN {m['agreement']:.2f} %" if "agreement" in m else ""
        print(f"{name:13s} bal.acc {m['bal_acc']:.1f}  mIoU {m['miou']:.1f}  F1 {m['f1']:.1f}  "
              f"ROC AUC {m['roc_auc']:.1f}  PR AUC {m['pr_auc']:.1f}{extra}")
    rep = IR.from_json(lite_path).report
    c = rep["constraint"]
    print(f"TravKAN-Lite: validation ROC AUC / balanced-accuracy drop {rep['chosen']['val_roc_auc_drop']:.2f} / "
          f"{rep['chosen']['val_balanced_accuracy_drop']:.2f} pt: constraint (<= {c['max_roc_auc_drop_points']:g} / "
          f"{c['max_balanced_accuracy_drop_points']:g} pt) " + ("met" if c["met"] else "not met, the closest Lite (best effort)"))
    print("\n".join(_frame_summary(frame_rows)))
    print("stage seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in t.items()))
    print(f"artifacts: {gen}/travkan_lite.c|.h, travkan_spline.c|.h, travkan_lite.py, travkan_spline.py")
    return 0
