"""RESULTS.md, produced by one command (``travkan-codegen report``) from the stage APIs, never by hand.

Sections: metric tables on simulated scans and on the real SemanticKITTI frames (when
../shared/data is present), the complexity table (parameters, size, CPU time per 1,100-cell
frame), the ablations, and the per-frame benchmark figures of a pytest-benchmark JSON.
``ResultsPlan`` holds every size and recipe; ``--quick`` shrinks all of them to a smoke test;
``results_document`` returns the Markdown.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from .. import __version__
from ..data.dataset import BuildSettings, concat_tables, scan_table
from ..data.readers import iter_scans
from ..data.table import FeatureTable
from ..errors import InputError
from ..model.baselines.training import BASELINES
from ..model.registry import DISPLAY_NAMES
from ..model.scores import model_scores
from ..model.training import Stage, TrainConfig, build_travkan, fit, load_config
from ..sim.lidar import simulate_scan
from .ablations import feature_groups, feature_groups_markdown, hidden_grid, hidden_grid_markdown
from .compare import Entry, lite_c_entry, markdown_table, metric_rows
from .runners import (
    FRAME_CELLS,
    LABELS,
    NotMeasured,
    Runner,
    codegen_runner,
    frame_of,
    lite_ir,
    measure,
    model_runner,
    pykan_runner,
    single_thread,
)
from .sizes import human_bytes

Progress = Callable[[str], None]


@dataclass(frozen=True)
class ResultsPlan:
    """Sizes and recipes of one RESULTS.md run."""

    quick: bool
    seed: int = 0
    sim_scans: tuple[int, int, int] = (6, 2, 3)  # hdl64 train / val / test scans
    group_scans: tuple[int, int, int] = (4, 1, 2)  # os128 (with reflectivity) for the feature-group ablation
    travkan: TrainConfig = field(default_factory=load_config)
    neural: TrainConfig = field(default_factory=load_config)  # MLP, MLP++
    transformer: TrainConfig = field(default_factory=lambda: replace(load_config(), batch_size=500,
                                                                      stages=(Stage(8, 3),)))
    transformer_rows: int = 2000  # training rows for the 2 M-parameter Transformer (CPU budget: ~3 s per frame)
    transformer_val_rows: int = 1000
    transformer_options: dict | None = None
    psvm_samples: int = 10000
    xgb_trees: int = 3000
    lite: bool = True  # fit TravKAN-Lite on the simulated data
    lite_kitti: bool = True  # ... and on the real scans
    ablation: TrainConfig = field(default_factory=lambda: replace(load_config(), stages=(Stage(8, 15),)))
    ablation_rows: int = 4000
    hidden: tuple[int, ...] = (8, 16, 24, 30)
    grids: tuple[int, ...] = (8, 16, 24, 30)


def quick_plan(seed: int = 0) -> ResultsPlan:
    tiny = replace(load_config(), hidden=4, batch_size=1024, early_stop_patience=3, grid_update_epochs=1,
                   stages=(Stage(5, 3), Stage(10, 1)))
    return ResultsPlan(quick=True, seed=seed, sim_scans=(2, 1, 1), group_scans=(1, 1, 1), travkan=tiny,
                neural=replace(tiny, stages=(Stage(5, 3),)), transformer=replace(tiny, stages=(Stage(5, 1),)),
                transformer_rows=500, transformer_val_rows=500, transformer_options={"d_model": 16, "n_layers": 1, "ff": 32},
                psvm_samples=400, xgb_trees=40, lite=True, lite_kitti=False, ablation=replace(tiny, stages=(Stage(5, 2),)),
                ablation_rows=1500, hidden=(2, 4), grids=(4, 6))


# --- data ----------------------------------------------------------------------------------------
def simulated_tables(plan: ResultsPlan, sensor: str, counts: tuple[int, int, int], feature_set: str
                     ) -> list[FeatureTable]:
    """Train/val/test tables from distinct simulated scans (indices 0.., so no scan is shared)."""
    settings = BuildSettings(feature_set=feature_set)
    out, start = [], 0
    for n in counts:
        scans = [simulate_scan(plan.seed, i, sensor) for i in range(start, start + n)]
        out.append(concat_tables([scan_table(s, settings) for s in scans], settings.names))
        start += n
    return out


def kitti_tables(root: Path, seed: int) -> list[FeatureTable] | None:
    """Frames 0-1 (train; 20 % of their cells held out for validation) and frame 2 (test)."""
    if not (root / "sequences" / "00" / "velodyne").is_dir():
        return None
    settings = BuildSettings()
    tables = [scan_table(s, settings) for s in iter_scans("semantickitti", root, ["00"])]
    if len(tables) < 3:
        return None
    train_all = concat_tables(tables[:2], settings.names)
    perm = np.random.default_rng(seed).permutation(len(train_all))
    n_val = len(train_all) // 5
    return [train_all.subset(np.sort(perm[n_val:])), train_all.subset(np.sort(perm[:n_val])), tables[2]]


def _rows(table: FeatureTable, n: int, seed: int) -> FeatureTable:
    if len(table) <= n:
        return table
    return table.subset(np.sort(np.random.default_rng(seed).choice(len(table), n, replace=False)))


# --- models --------------------------------------------------------------------------------------
def train_models(train: FeatureTable, val: FeatureTable, plan: ResultsPlan, say: Progress) -> dict[str, object]:
    """TravKAN and every baseline, each with its recipe from ``plan``."""
    models: dict[str, object] = {}
    say(f"TravKAN on {len(train)} cells")
    kan = build_travkan(train.feature_names, plan.travkan)
    fit(kan, train, val, plan.travkan, quiet=True)
    models["travkan"] = kan.eval()
    small_val = _rows(val, plan.transformer_val_rows, plan.seed)
    recipes = {
        "mlp": (train, val, plan.neural, None),
        "mlp++": (train, val, plan.neural, None),
        "transformer": (_rows(train, plan.transformer_rows, plan.seed), small_val, plan.transformer,
                        plan.transformer_options),
        "psvm": (train, val, plan.neural, {"max_samples": plan.psvm_samples}),
        "xgboost": (train, val, plan.neural, {"n_estimators": plan.xgb_trees}),
    }
    for name, (tr, va, cfg, options) in recipes.items():
        say(f"{DISPLAY_NAMES[name]} on {len(tr)} cells")
        models[name] = BASELINES[name](tr, va, cfg, True, options)
    return models


def metric_section(test: FeatureTable, models: dict[str, object], lite, say: Progress) -> tuple[str, dict]:
    entries = [Entry(DISPLAY_NAMES[k], model_scores(m, test)) for k, m in models.items()]
    if lite is not None:
        say("TravKAN-Lite C build")
        entries.insert(1, lite_c_entry(lite, test, set()))
    rows = metric_rows(test.y, entries, "test table")
    return markdown_table(rows), rows


# --- complexity ----------------------------------------------------------------------------------
def complexity_rows(models: dict[str, object], frame: FeatureTable, lite, say: Progress) -> list[dict]:
    """One row per model of ``LABELS``, all timed side by side in this run."""
    rows = []
    builders: dict[str, Callable[[], Runner]] = {k: (lambda m=m: model_runner(m, frame)) for k, m in models.items()}
    builders["pykan"] = lambda: pykan_runner(models["travkan"], frame)
    for name in ("spline_c", "spline_numpy", "lite_c", "lite_numpy"):
        builders[name] = lambda name=name: _codegen(name, models["travkan"], frame, lite)
    key_of = {"travkan": "torch_kan", "mlp++": "mlp_pp"}
    for key, build in builders.items():
        name = key_of.get(key, key)
        try:
            runner = build()
        except NotMeasured as exc:
            rows.append({"name": name, "params": None, "size_bytes": None, "median_ms": None, "note": f"skipped: {exc}"})
            continue
        say(f"timing {name}")
        rows.append({"name": name, "params": runner.n_params, "size_bytes": runner.size_bytes, **measure(runner),
                     "note": _note(runner)})
    return rows


def _codegen(name: str, model, frame: FeatureTable, lite) -> Runner:
    if name.startswith("lite") and lite is None:
        raise NotMeasured("no Lite IR in this run (the symbolic fit was skipped)")
    return codegen_runner(name, model, frame, lite=lite)


def _note(runner: Runner) -> str:
    bits = []
    if "trees" in runner.extra:
        bits.append(f"{runner.extra['trees']} trees")
    if "support_vectors" in runner.extra:
        bits.append("SVs per level " + "/".join(map(str, runner.extra["support_vectors"])))
    if "size" in runner.extra:
        bits.append(f"size = {runner.extra['size']}")
    return "; ".join(bits)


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


def ratio_lines(rows: list[dict]) -> list[str]:
    """The speed targets, from rows timed side by side in one run."""
    t = {r["name"]: r.get("median_ms") for r in rows}
    lines = []
    for fast, slow, target in (("lite_c", "xgboost", 1000), ("spline_c", "pykan", 300), ("spline_c", "torch_kan", None)):
        if t.get(fast) and t.get(slow):
            ratio = t[slow] / t[fast]
            verdict = "" if target is None else (f" (target >= {target}x: {'met' if ratio >= target else 'NOT met'})")
            shown = f"{ratio:,.0f}" if ratio >= 10 else f"{ratio:.2f}"
            lines.append(f"- {LABELS[fast]} is {shown}x faster than {LABELS[slow]} per frame{verdict}.")
        else:
            lines.append(f"- {LABELS[fast]} vs {LABELS[slow]}: not measured in this run (a row is missing).")
    return lines


# --- benchmark JSON -----------------------------------------------------------------------------
def read_bench(path: str | os.PathLike) -> tuple[dict, dict]:
    """{model: {"median_ms", "iqr_ms", "min_ms", "rounds"}} of group per-frame, and the machine info."""
    p = Path(path)
    try:
        data = json.loads(p.read_text())
        benches = data["benchmarks"]
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(f"--bench-json {p}: not a pytest-benchmark JSON file") from None
    out = {}
    for b in benches:
        if b.get("group") != "per-frame":
            continue
        model = b.get("extra_info", {}).get("model") or b.get("param")
        s = b["stats"]
        out[model] = {"median_ms": 1e3 * s["median"], "iqr_ms": 1e3 * s["iqr"], "min_ms": 1e3 * s["min"],
                      "rounds": s["rounds"], "extra": b.get("extra_info", {})}
    return out, data.get("machine_info", {})


def bench_rows(bench: dict) -> list[dict]:
    """The benchmark JSON as complexity rows (its own models: params and sizes from extra_info)."""
    rows = []
    for model, b in bench.items():
        extra = b["extra"]
        note = f"{extra['trees']} trees" if "trees" in extra else (
            "SVs per level " + "/".join(map(str, extra["support_vectors"])) if "support_vectors" in extra else "")
        rows.append({"name": model, "params": extra.get("params"), "size_bytes": extra.get("size_bytes"),
                     "median_ms": b["median_ms"], "iqr_ms": b["iqr_ms"], "note": note})
    return rows


def bench_markdown(bench: dict, machine: dict) -> str:
    cpu = machine.get("cpu", {})
    lines = [f"Machine: {cpu.get('brand_raw', machine.get('processor', '?'))}, {machine.get('system', '')} "
             f"{machine.get('release', '')}, Python {machine.get('python_version', '?')}.", ""]
    any_extra = next(iter(bench.values()), {}).get("extra", {})
    if any_extra:
        lines += [f"Threads: torch {any_extra.get('torch_threads')}, BLAS {any_extra.get('blas_threads')}, "
                  f"OMP_NUM_THREADS={any_extra.get('omp_num_threads')}, CPU affinity {any_extra.get('cpu_affinity')}; "
                  f"compiler {any_extra.get('compiler')}, flags `{any_extra.get('c_flags')}`.", ""]
    lines += [f"| test | median ms / {FRAME_CELLS}-cell frame | min ms | IQR ms | rounds |", "|---|---:|---:|---:|---:|"]
    order = {k: i for i, k in enumerate(LABELS)}
    for model in sorted(bench, key=lambda m: order.get(m, 99)):
        b = bench[model]
        lines.append(f"| test_per_frame[{model}] | {b['median_ms']:.4g} | {b['min_ms']:.4g} | {b['iqr_ms']:.3g} | "
                     f"{b['rounds']} |")
    return "\n".join(lines) + "\n"


# --- the document --------------------------------------------------------------------------------
def _machine() -> str:
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs, {platform.system()} "
            f"{platform.release()}; Python {platform.python_version()}, torch {torch.__version__}, numpy "
            f"{np.__version__}; travkan-codegen {__version__} at commit {commit}")


def results_document(plan: ResultsPlan, data_dir: Path | None, bench_json: str | None, say: Progress) -> str:
    t0 = time.time()
    threads = single_thread()
    bench, machine = read_bench(bench_json) if bench_json else ({}, {})
    cmd = "travkan-codegen report --out RESULTS.md" + (" --quick" if plan.quick else "")
    doc = ["# RESULTS", "",
           f"Generated by `{cmd}` on {datetime.date.today().isoformat()}; do not edit by hand.",
           f"Machine: {_machine()}. Threads: {threads}.", ""]
    if plan.quick:
        doc += ["**Quick mode**: tiny data and recipes, a smoke test of the pipeline; the numbers mean nothing.", ""]

    say("simulating scans (hdl64)")
    train, val, test = simulated_tables(plan, "hdl64", plan.sim_scans, "geom+remission")
    models = train_models(train, val, plan, say)
    lite = None
    if plan.lite:
        say("symbolic fit (TravKAN-Lite)")
        lite = lite_ir(models["travkan"], train)
    md, sim_rows = metric_section(test, models, lite, say)
    doc += ["## 1. Metrics on simulated scans", "",
            f"Simulator `hdl64`, seed {plan.seed}: {plan.sim_scans[0]} training, {plan.sim_scans[1]} validation and "
            f"{plan.sim_scans[2]} test scans (distinct scenes); {len(train)} / {len(val)} / {len(test)} cells, "
            f"{train.n_features} features (geom+remission). Percentages; threshold at logit 0.", "", md]
    doc += _roc_gap(sim_rows) + ["", "Recipes:", ""] + recipe_lines(plan, models, lite) + [""]

    doc += ["## 2. Metrics on real scans (SemanticKITTI)", ""]
    kitti = kitti_tables(data_dir / "semantickitti", plan.seed) if data_dir else None
    if kitti is None:
        doc += [f"Skipped: no SemanticKITTI frames under {data_dir}/semantickitti (fresh machine).", ""]
    else:
        ktr, kva, kte = kitti
        say("SemanticKITTI models")
        kmodels = train_models(ktr, kva, plan, say)
        klite = None
        if plan.lite_kitti:
            say("symbolic fit (TravKAN-Lite, KITTI)")
            klite = lite_ir(kmodels["travkan"], ktr)
        kmd, krows = metric_section(kte, kmodels, klite, say)
        doc += [f"Sequence 00 frames 0 and 1 train (80 % of their {len(ktr) + len(kva)} cells; the other 20 % "
                f"validate), frame 2 tests ({len(kte)} cells). **The three frames are 0.1 s apart: one urban scene seen "
                "three times, so this measures fitting one scene, not generalisation.**", "", kmd]
        doc += _roc_gap(krows) + [""]

    say("complexity table")
    frame = frame_of(test, FRAME_CELLS, plan.seed)
    crow = complexity_rows(models, frame, lite, say)
    source = "`evaluation.runners.measure` in this run, side by side (median of >= 5 calls and >= 0.3 s per model)"
    doc += ["## 3. Complexity", "",
            f"The same {FRAME_CELLS} cells of one simulated test frame for every model, one thread "
            f"(torch.set_num_threads(1), BLAS 1 thread, xgboost nthread=1). Times: {source}. #Params counts learned "
            "numbers (torch parameters; XGBoost tree nodes; P-SVM support vectors, duals, normaliser and PCA). Size: "
            "the saved model file; for generated code as noted.", "", complexity_markdown(crow), *ratio_lines(crow), ""]

    say("ablations")
    ab_train, ab_val = _rows(train, plan.ablation_rows, plan.seed), val
    hg = hidden_grid(ab_train, ab_val, test, plan.ablation, plan.hidden, plan.grids)
    g_train, g_val, g_test = simulated_tables(plan, "os128", plan.group_scans, "full")
    fg = feature_groups(_rows(g_train, plan.ablation_rows, plan.seed), g_val, g_test, plan.ablation)
    epochs = "+".join(str(s.epochs) for s in plan.ablation.stages)
    doc += ["## 4. Ablations", "",
            f"TravKAN on {len(ab_train)} training cells of section 1, test set of section 1; recipe: the default "
            f"protocol with {epochs} epochs and the initial grid replaced.", "", "### Hidden width x initial grid", "",
            hidden_grid_markdown(hg), "### Feature groups", "",
            f"Simulator `os128` (reflectivity channel), {plan.group_scans[0]}/{plan.group_scans[1]}/"
            f"{plan.group_scans[2]} scans; every group is a column slice of the same cells.", "",
            feature_groups_markdown(fg)]

    doc += ["## 5. Benchmark suite (pytest-benchmark)", ""]
    if bench:
        brows = bench_rows(bench)
        doc += [f"From `{bench_json}` (`taskset -c 0 pytest --benchmark-only tests/bench -k per_frame "
                "--benchmark-json=...`): the suite's own models (tests/bench/conftest.py: XGBoost with all 3000 "
                "trees, P-SVM on 4,000 cells), timed side by side in one run.", "", bench_markdown(bench, machine),
                complexity_markdown(brows), *ratio_lines(brows), ""]
    else:
        doc += ["Not given: run `make bench` with `--benchmark-json=bench.json`, then "
                "`travkan-codegen report --bench-json bench.json`.", ""]
    doc += [f"_Report built in {time.time() - t0:.0f} s._", ""]
    return "\n".join(doc)


def recipe_lines(plan: ResultsPlan, models: dict, lite) -> list[str]:
    """What each row was trained with, read back from the plan and the fitted models."""
    kan, tf = plan.travkan, plan.transformer
    stages = " -> ".join(f"G={s.grid} ({s.epochs} ep.)" for s in kan.stages)
    lines = [f"- TravKAN [d, {kan.hidden}, 2], k={kan.k}: AdamW lr {kan.lr}, batch {kan.batch_size}, plateau LR, early "
             f"stopping (patience {kan.early_stop_patience}); grid stages {stages}.",
             f"- MLP, MLP++: the same protocol, {sum(s.epochs for s in plan.neural.stages)} epochs at most. MLP is "
             "read literally as stacked linear layers (no activation), i.e. a linear classifier.",
             f"- Transformer (feature tokens, d_model {models['transformer'].d_model}): {sum(s.epochs for s in tf.stages)} "
             f"epochs at most, batch {tf.batch_size}, lr 5e-4 (at 0.005 it collapses to one class), on {plan.transformer_rows} training cells and "
             f"{plan.transformer_val_rows} validation cells (CPU budget: a 2 M-parameter encoder over 29 tokens per cell).",
             f"- P-SVM: nu-SVR pyramid on a {plan.psvm_samples}-cell subsample per level; support vectors per level "
             f"{'/'.join(map(str, models['psvm'].n_support_vectors()))}.",
             f"- XGBoost: {models['xgboost'].n_trees} trees used of {plan.xgb_trees} (early stopping on validation), "
             "depth 6, lr 0.1."]
    if lite is not None:
        kinds = [e.kind for layer in lite.layers for e in layer.edges]
        counts = {k: kinds.count(k) for k in sorted(set(kinds))}
        lines.append(f"- TravKAN-Lite: symbolic fit of the TravKAN above, built as C (FLAGS_PARITY); edges {counts}.")
    return lines


def _roc_gap(rows: dict) -> list[str]:
    if "TravKAN" in rows and "XGBoost" in rows:
        gap = rows["TravKAN"]["roc_auc"] - rows["XGBoost"]["roc_auc"]
        ok = "met" if gap >= -0.5 else "NOT met"
        return [f"TravKAN ROC AUC minus XGBoost ROC AUC: {gap:+.1f} points (target >= -0.5: {ok})."]
    return []


def stderr_progress(quiet: bool) -> Progress:
    start = time.time()

    def say(msg: str) -> None:
        if not quiet:
            print(f"[{time.time() - start:6.0f} s] {msg}", file=sys.stderr, flush=True)

    return say
