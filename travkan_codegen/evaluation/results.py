"""RESULTS.md, produced by one command (``travkan-codegen report``) from the stage APIs, never by hand.

Sections: metric tables on simulated scans and on the real SemanticKITTI frames (when
../shared/data is present), the complexity table (parameters, size, CPU time per 1,100-cell
frame, accuracy on the same test cells), the ablations, and the per-frame benchmark figures of
a pytest-benchmark JSON. TravKAN is trained with the paper's protocol (train/configs/travkan.toml)
and with the default recipe (what ``train`` uses without a recipe), each with its Lite, when
the two differ; the embedded peers (``peers``: XGBoost as tl2cgen C, an MLP as emlearn C) stand
beside them where the optional extra is installed. ``ResultsPlan`` holds every size and recipe;
a quick plan shrinks all of them to a smoke test; ``results_document`` returns the Markdown, its
provenance and the commands that add the optional sections worded by the caller (``Provenance``).
"""

from __future__ import annotations

import datetime
import math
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
from ..errors import InputError, given
from ..ir.manifest import IR
from ..model.baselines.training import BASELINES
from ..model.metrics import as_percent, compute_metrics
from ..model.registry import DISPLAY_NAMES
from ..model.scores import model_scores
from ..model.training import DEFAULT_CONFIG, PAPER_CONFIG, Stage, TrainConfig, build_travkan, fit, load_config
from ..sim.lidar import simulate_scan
from . import peers
from .ablations import feature_groups, feature_groups_markdown, hidden_grid, hidden_grid_markdown
from .compare import Entry, lite_c_entry, markdown_table, metric_rows
from .firmware import FIRMWARE_CHECK, board_table, read_firmware_json, read_json_dict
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
    peer_runner,
    pykan_runner,
    single_thread,
    xgb_runner,
)
from .sizes import human_bytes, ir_parameters

Progress = Callable[[str], None]
BASELINE_KEYS = ("mlp", "mlp++", "transformer", "psvm", "xgboost")
PEER_KEYS = ("tl2cgen_xgboost", "emlearn_mlp")
# Per-frame speed targets: (faster row, slower row, the ratio aimed at; None: shown, no target).
SPEED_TARGETS = (("lite_c", "spline_c", 8), ("lite_c", "xgboost", 1000), ("lite_c", "tl2cgen_xgboost", 10),
                 ("lite_c", "emlearn_mlp", 10), ("spline_c", "pykan", 300), ("spline_c", "torch_kan", None))
LITE_MAX_AUC_DROP, LITE_MAX_BALACC_DROP = 0.5, 1.0  # points, against the paper-protocol TravKAN


def _paper() -> TrainConfig:
    return load_config(PAPER_CONFIG)


@dataclass(frozen=True)
class ResultsPlan:
    """Sizes and recipes of one RESULTS.md run."""

    quick: bool
    seed: int = 0
    sim_scans: tuple[int, int, int] = (6, 2, 3)  # hdl64 train / val / test scans
    group_scans: tuple[int, int, int] = (4, 1, 2)  # os128 (with reflectivity) for the feature-group ablation
    travkan: TrainConfig = field(default_factory=load_config)  # the default recipe (``train`` without config)
    travkan_paper: TrainConfig = field(default_factory=_paper)
    neural: TrainConfig = field(default_factory=_paper)  # MLP, MLP++: the paper's protocol
    transformer: TrainConfig = field(default_factory=lambda: replace(_paper(), batch_size=500, stages=(Stage(8, 3),)))
    transformer_rows: int = 2000  # training rows for the 2 M-parameter Transformer (CPU budget: ~3 s per frame)
    transformer_val_rows: int = 1000
    transformer_options: dict | None = None
    psvm_samples: int = 10000
    xgb_trees: int = 3000  # at most, with early stopping on validation (the metric rows, tl2cgen's C)
    xgb_timing_trees: int = 3000  # all grown, early stopping off: the per-frame "XGBoost 3000x6" row
    lite: bool = True  # fit TravKAN-Lite on the simulated data
    lite_kitti: bool = True  # ... and on the real scans
    ablation: TrainConfig = field(default_factory=lambda: replace(_paper(), stages=(Stage(8, 15),)))
    ablation_rows: int = 4000
    hidden: tuple[int, ...] = (8, 16, 24, 30)
    grids: tuple[int, ...] = (8, 16, 24, 30)

    @property
    def one_recipe(self) -> bool:
        """The default recipe is the paper's protocol: one TravKAN is trained, not two."""
        return self.travkan == self.travkan_paper


def _tiny(cfg: TrainConfig) -> TrainConfig:
    return replace(cfg, hidden=4, batch_size=1024, early_stop_patience=3, grid_update_epochs=1,
                   stages=(Stage(5, 3), Stage(10, 1)))


def quick_plan(seed: int = 0) -> ResultsPlan:
    tiny = _tiny(_paper())
    return ResultsPlan(quick=True, seed=seed, sim_scans=(2, 1, 1), group_scans=(1, 1, 1), travkan=_tiny(load_config()),
                       travkan_paper=tiny, neural=replace(tiny, stages=(Stage(5, 3),)),
                       transformer=replace(tiny, stages=(Stage(5, 1),)), transformer_rows=500, transformer_val_rows=500,
                       transformer_options={"d_model": 16, "n_layers": 1, "ff": 32}, psvm_samples=400, xgb_trees=40,
                       xgb_timing_trees=300, lite=True, lite_kitti=False, ablation=replace(tiny, stages=(Stage(5, 2),)),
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


# --- models ----------------------------------------------------------------------------------------
def travkan_rows(plan: ResultsPlan) -> dict[str, tuple[str, str]]:
    """TravKAN model key -> (its metric row, its Lite's row); the paper protocol first."""
    if plan.one_recipe:
        return {"travkan": ("TravKAN", "TravKAN-Lite (C)")}
    return {"travkan_paper": ("TravKAN (paper protocol)", "TravKAN-Lite (paper protocol, C)"),
            "travkan": ("TravKAN (default recipe)", "TravKAN-Lite (default recipe, C)")}


def train_models(train: FeatureTable, val: FeatureTable, plan: ResultsPlan, say: Progress) -> dict[str, object]:
    """TravKAN (default recipe, and the paper's protocol where it differs) and every baseline."""
    models: dict[str, object] = {}
    recipes = {"travkan": plan.travkan} if plan.one_recipe else {"travkan_paper": plan.travkan_paper,
                                                                 "travkan": plan.travkan}
    for key, cfg in recipes.items():
        say(f"{travkan_rows(plan)[key][0]} on {len(train)} cells")
        kan = build_travkan(train.feature_names, cfg)
        fit(kan, train, val, cfg, quiet=True)
        models[key] = kan.eval()
    small_val = _rows(val, plan.transformer_val_rows, plan.seed)
    baselines = {
        "mlp": (train, val, plan.neural, None),
        "mlp++": (train, val, plan.neural, None),
        "transformer": (_rows(train, plan.transformer_rows, plan.seed), small_val, plan.transformer,
                        plan.transformer_options),
        "psvm": (train, val, plan.neural, {"max_samples": plan.psvm_samples}),
        "xgboost": (train, val, plan.neural, {"n_estimators": plan.xgb_trees}),
    }
    for name, (tr, va, cfg, options) in baselines.items():
        say(f"{DISPLAY_NAMES[name]} on {len(tr)} cells")
        models[name] = BASELINES[name](tr, va, cfg, True, options)
    return models


def train_peers(train: FeatureTable, val: FeatureTable, xgboost, plan: ResultsPlan, say: Progress
                ) -> tuple[dict[str, peers.CompiledPeer], dict[str, str]]:
    """(built peers, {peer: why it is missing}): the early-stopped XGBoost as tl2cgen C, an MLP as emlearn C."""
    makers = {"tl2cgen_xgboost": lambda: peers.tl2cgen_xgboost(xgboost),
              "emlearn_mlp": lambda: peers.emlearn_mlp(peers.train_mlp_peer(train, val, seed=plan.seed))}
    built, skipped = {}, {}
    for name, make in makers.items():
        say(LABELS[name])
        try:
            built[name] = make()
        except NotMeasured as exc:
            skipped[name] = str(exc)
    return built, skipped


@dataclass
class Split:
    """One train/val/test split: its models, Lites (by TravKAN key), peers and metric rows."""

    models: dict[str, object]
    lites: dict[str, IR]
    peers: dict[str, peers.CompiledPeer]
    skipped: dict[str, str]
    rows: dict[str, dict[str, float]]


def evaluate_split(train: FeatureTable, val: FeatureTable, test: FeatureTable, plan: ResultsPlan, lite: bool,
                   say: Progress) -> Split:
    """Train everything on ``train``/``val``, fit the Lites, and score every row on ``test``."""
    models = train_models(train, val, plan, say)
    lites = {}
    entries = []
    for key, (row, lite_row) in travkan_rows(plan).items():
        entries.append(Entry(row, model_scores(models[key], test)))
        if lite:
            say(f"symbolic fit ({lite_row})")
            lites[key] = lite_ir(models[key], train, val)
            entries.append(Entry(lite_row, lite_c_entry(lites[key], test, set()).scores))
    entries += [Entry(DISPLAY_NAMES[k], model_scores(models[k], test)) for k in BASELINE_KEYS]
    built, skipped = train_peers(train, val, models["xgboost"], plan, say)
    entries += [Entry(LABELS[k], p.scores(test.X)) for k, p in built.items()]
    return Split(models, lites, built, skipped, metric_rows(test.y, entries, "test table"))


def metric_lines(split: Split, plan: ResultsPlan) -> list[str]:
    """The accuracy targets, read off the rows: TravKAN vs XGBoost, each Lite vs the paper-protocol TravKAN."""
    rows, kan = split.rows, travkan_rows(plan)
    paper = kan["travkan" if plan.one_recipe else "travkan_paper"][0]
    lines = []
    for row, _ in kan.values():
        gap = rows[row]["roc_auc"] - rows["XGBoost"]["roc_auc"]
        lines.append(f"- {row} ROC AUC minus XGBoost ROC AUC: {gap:+.1f} points (target >= -0.5: "
                     f"{'met' if gap >= -0.5 else 'NOT met'}).")
    for _, lite_row in kan.values():
        if lite_row in rows:
            auc = rows[paper]["roc_auc"] - rows[lite_row]["roc_auc"]
            bal = rows[paper]["bal_acc"] - rows[lite_row]["bal_acc"]
            ok = auc <= LITE_MAX_AUC_DROP and bal <= LITE_MAX_BALACC_DROP
            lines.append(f"- {lite_row} against {paper}: ROC AUC drop {auc:+.1f} points, balanced-accuracy drop "
                         f"{bal:+.1f} points (targets <= {LITE_MAX_AUC_DROP} and <= {LITE_MAX_BALACC_DROP}: "
                         f"{'met' if ok else 'NOT met'}).")
    lines += [f"- {LABELS[k]}: not measured ({why})." for k, why in split.skipped.items()]
    return lines


# --- complexity ------------------------------------------------------------------------------------
def timing_xgboost(train: FeatureTable, val: FeatureTable, plan: ResultsPlan, say: Progress):
    """XGBoost with all ``xgb_timing_trees`` trees grown (early stopping off): the paper's 3000 x 6 forest."""
    say(f"XGBoost, {plan.xgb_timing_trees} trees without early stopping")
    return BASELINES["xgboost"](train, val, plan.neural, True,
                                {"n_estimators": plan.xgb_timing_trees, "early_stopping_rounds": None})


def accuracy_rows(split: Split, plan: ResultsPlan, forest, test: FeatureTable) -> dict[str, dict[str, float]]:
    """Complexity row -> the test metrics of the model it runs (section 1's rows; the forest's own)."""
    kan = travkan_rows(plan)
    row, lite_row = kan["travkan"]
    label = {"torch_kan": row, "pykan": row, "spline_c": row, "spline_numpy": row, "lite_c": lite_row,
             "lite_numpy": lite_row, "mlp": "MLP", "mlp_pp": "MLP++", "transformer": "Transformer", "psvm": "P-SVM",
             "xgboost_es": "XGBoost", **{k: LABELS[k] for k in PEER_KEYS}}
    if not plan.one_recipe:
        label["lite_paper_c"] = kan["travkan_paper"][1]
    out = {name: split.rows[r] for name, r in label.items() if r in split.rows}
    out["xgboost"] = as_percent(compute_metrics(test.y, forest.scores(test.X)))
    return out


def complexity_rows(split: Split, forest, frame: FeatureTable, plan: ResultsPlan, say: Progress) -> list[dict]:
    """One row per model of ``LABELS``, all timed side by side in this run."""
    models, kan = split.models, split.models["travkan"]
    builders: dict[str, Callable[[], Runner]] = {
        "torch_kan": lambda: model_runner(kan, frame),
        "pykan": lambda: pykan_runner(kan, frame),
    }
    for name in ("spline_c", "spline_numpy", "lite_c", "lite_numpy"):
        builders[name] = lambda name=name: _codegen(name, kan, frame, split.lites.get("travkan"))
    if not plan.one_recipe:
        builders["lite_paper_c"] = lambda: _codegen("lite_paper_c", models["travkan_paper"], frame,
                                                    split.lites.get("travkan_paper"))
    for key, name in (("mlp", "mlp"), ("mlp++", "mlp_pp"), ("transformer", "transformer"), ("psvm", "psvm")):
        builders[name] = lambda key=key: model_runner(models[key], frame)
    builders["xgboost"] = lambda: xgb_runner(forest, frame)
    builders["xgboost_es"] = lambda: xgb_runner(models["xgboost"], frame, "xgboost_es")
    for name in PEER_KEYS:
        builders[name] = lambda name=name: _peer(split, name, frame)
    rows = []
    for name, build in builders.items():
        try:
            runner = build()
        except NotMeasured as exc:
            rows.append({"name": name, "params": None, "size_bytes": None, "median_ms": None, "note": f"skipped: {exc}"})
            continue
        say(f"timing {name}")
        rows.append({"name": name, "label": runner.label, "params": runner.n_params, "size_bytes": runner.size_bytes,
                     **measure(runner), "note": row_note(runner.extra)})
    return rows


def _codegen(name: str, model, frame: FeatureTable, lite) -> Runner:
    if name.startswith("lite") and lite is None:
        raise NotMeasured("no Lite IR in this run (the symbolic fit was skipped)")
    return codegen_runner(name, model, frame, lite=lite)


def _peer(split: Split, name: str, frame: FeatureTable) -> Runner:
    if name not in split.peers:
        raise NotMeasured(split.skipped[name])
    return peer_runner(split.peers[name], frame)


def row_note(extra: dict) -> str:
    """What a row is, from its runner's extra (also a benchmark's extra_info)."""
    bits = []
    if "trees" in extra:
        if "trees_at_max_depth" in extra:
            stop = "early stopping" if extra.get("early_stopping") else "early stopping off"
            bits.append(f"{extra['trees']} trees ({stop}), {extra['trees_at_max_depth']} reach depth {extra['max_depth']}")
        else:
            bits.append(f"{extra['trees']} trees")
    if "hidden" in extra:
        bits.append("hidden " + "-".join(map(str, extra["hidden"])) + f", {extra['epochs']} epochs")
    if "peer" in extra:
        bits.append(extra["peer"])
    if "support_vectors" in extra:
        bits.append("SVs per level " + "/".join(map(str, extra["support_vectors"])))
    if "size" in extra:
        bits.append(f"size = {extra['size']}")
    return "; ".join(bits)


def format_ms(ms: float | None) -> str:
    if ms is None:
        return "—"
    return f"{ms:.3f}" if ms < 1 else f"{ms:.2f}" if ms < 100 else f"{ms:.0f}"


def complexity_markdown(rows: list[dict], cells: int = FRAME_CELLS, accuracy: dict[str, dict] | None = None) -> str:
    """rows: {"name", "label", "params", "size_bytes", "median_ms", "iqr_ms", "note"}, ordered as LABELS;
    ``accuracy`` (row name -> metrics in percent) adds balanced accuracy and ROC AUC columns."""
    order = {k: i for i, k in enumerate(LABELS)}
    acc_head, acc_sep = (" Bal. Acc. | ROC AUC |", "---:|---:|") if accuracy is not None else ("", "")
    lines = [f"| Model | #Params | Size on disk | CPU ms / {cells}-cell frame (median) | IQR ms |{acc_head} Note |",
             f"|---|---:|---:|---:|---:|{acc_sep}---|"]
    for r in sorted(rows, key=lambda r: order.get(r["name"], len(order))):
        params = f"{r['params']:,}" if r.get("params") is not None else "—"
        acc = ""
        if accuracy is not None:
            m = accuracy.get(r["name"])
            acc = f" {m['bal_acc']:.1f} | {m['roc_auc']:.1f} |" if m else " — | — |"
        lines.append(f"| {r.get('label') or LABELS.get(r['name'], r['name'])} | {params} | "
                     f"{human_bytes(r.get('size_bytes'))} | {format_ms(r.get('median_ms'))} | "
                     f"{format_ms(r.get('iqr_ms'))} |{acc} {r.get('note', '')} |")
    return "\n".join(lines) + "\n"


def ratio_lines(rows: list[dict]) -> list[str]:
    """The speed targets, from rows timed side by side in one run."""
    by_name = {r["name"]: r for r in rows}
    lines = []
    for fast, slow, target in SPEED_TARGETS:
        f, s = by_name.get(fast, {}), by_name.get(slow, {})
        names = [r.get("label") or LABELS[k] for r, k in ((f, fast), (s, slow))]
        if not (f.get("median_ms") and s.get("median_ms")):
            lines.append(f"- {names[0]} vs {names[1]}: not measured in this run (a row is missing).")
            continue
        ratio = s["median_ms"] / f["median_ms"]
        verdict = "" if target is None else f" (target >= {target}x: {'met' if ratio >= target else 'NOT met'})"
        shown = f"{ratio:,.0f}x faster than" if ratio >= 10 else (f"{ratio:.2f}x faster than" if ratio >= 1 else
                                                                  f"{1 / ratio:.2f}x slower than")
        lines.append(f"- {names[0]} is {shown} {names[1]} per frame{verdict}.")
    return lines


# --- benchmark JSON -----------------------------------------------------------------------------
MAX_BENCH_BYTES = 64 * 2**20


def read_bench(path: str | os.PathLike) -> tuple[dict, dict]:
    """{model: {"median_ms", "iqr_ms", "min_ms", "rounds"}} of group per-frame, and the machine info;
    anything else than what pytest-benchmark writes is one InputError naming the file."""
    where = given("bench_json", Path(path))
    data = read_json_dict(path, where, MAX_BENCH_BYTES, "a pytest-benchmark JSON file")
    benches, machine = data.get("benchmarks"), data.get("machine_info", {})
    if not isinstance(benches, list) or not isinstance(machine, dict):
        raise InputError(f"{where}: not a pytest-benchmark JSON file")
    out = {}
    for n, b in enumerate(benches):
        if not isinstance(b, dict) or b.get("group") != "per-frame":
            continue
        extra, stats = b.get("extra_info", {}), b.get("stats")
        model = extra.get("model") or b.get("param") if isinstance(extra, dict) else None
        if not (isinstance(model, str) and isinstance(stats, dict)
                and all(_is_time(stats.get(k)) for k in ("median", "iqr", "min", "rounds"))):
            raise InputError(f"{where}: benchmarks[{n}] is not a per-frame benchmark (model name, stats)")
        out[model] = {"median_ms": 1e3 * stats["median"], "iqr_ms": 1e3 * stats["iqr"], "min_ms": 1e3 * stats["min"],
                      "rounds": stats["rounds"], "extra": extra}
    return out, machine


def _is_time(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0


def bench_rows(bench: dict) -> list[dict]:
    """The benchmark JSON as complexity rows (its own models: labels, params and sizes from extra_info)."""
    return [{"name": model, "label": b["extra"].get("label"), "params": b["extra"].get("params"),
             "size_bytes": b["extra"].get("size_bytes"), "median_ms": b["median_ms"], "iqr_ms": b["iqr_ms"],
             "note": row_note(b["extra"])} for model, b in bench.items()]


def bench_markdown(bench: dict, machine: dict) -> str:
    cpu = machine.get("cpu") if isinstance(machine.get("cpu"), dict) else {}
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


@dataclass(frozen=True)
class Provenance:
    """How the caller names the commands the document quotes: the one that made it, and the ones that
    add its benchmark and microcontroller sections (the report verb words them with its flags)."""

    made_by: str
    add_bench: str
    add_firmware: str


def results_document(plan: ResultsPlan, data_dir: Path | None, bench_json: str | None, say: Progress,
                     provenance: Provenance, firmware_json: str | None = None) -> str:
    t0 = time.time()
    threads = single_thread()
    bench, machine = read_bench(bench_json) if bench_json else ({}, {})
    firmware = read_firmware_json(firmware_json) if firmware_json else None
    doc = ["# RESULTS", "",
           f"Generated by `{provenance.made_by}` on {datetime.date.today().isoformat()}; do not edit by hand.",
           f"Machine: {_machine()}. Threads: {threads}.", ""]
    if plan.quick:
        doc += ["**Quick mode**: tiny data and recipes, a smoke test of the pipeline; the numbers mean nothing.", ""]

    say("simulating scans (hdl64)")
    train, val, test = simulated_tables(plan, "hdl64", plan.sim_scans, "geom+remission")
    sim = evaluate_split(train, val, test, plan, plan.lite, say)
    doc += ["## 1. Metrics on simulated scans", "",
            f"Simulator `hdl64`, seed {plan.seed}: {plan.sim_scans[0]} training, {plan.sim_scans[1]} validation and "
            f"{plan.sim_scans[2]} test scans (distinct scenes); {len(train)} / {len(val)} / {len(test)} cells, "
            f"{train.n_features} features (geom+remission). Percentages; threshold at logit 0 (the C peers: at "
            "margin 0, P = 0.5).", "", markdown_table(sim.rows)]
    doc += metric_lines(sim, plan) + ["", "Recipes:", ""] + recipe_lines(plan, sim) + [""]

    doc += ["## 2. Metrics on real scans (SemanticKITTI)", ""]
    kitti = kitti_tables(data_dir / "semantickitti", plan.seed) if data_dir else None
    if kitti is None:
        doc += [f"Skipped: no SemanticKITTI frames under {data_dir}/semantickitti (fresh machine).", ""]
    else:
        ktr, kva, kte = kitti
        say("SemanticKITTI models")
        real = evaluate_split(ktr, kva, kte, plan, plan.lite_kitti, say)
        doc += [f"Sequence 00 frames 0 and 1 train (80 % of their {len(ktr) + len(kva)} cells; the other 20 % "
                f"validate), frame 2 tests ({len(kte)} cells). **The three frames are 0.1 s apart: one urban scene seen "
                "three times, so this measures fitting one scene, not generalisation.**", "", markdown_table(real.rows)]
        doc += metric_lines(real, plan) + [""]

    say("complexity table")
    frame = frame_of(test, FRAME_CELLS, plan.seed)
    forest = timing_xgboost(train, val, plan, say)
    crow = complexity_rows(sim, forest, frame, plan, say)
    source = "`evaluation.runners.measure` in this run, side by side (median of >= 5 calls and >= 0.3 s per model)"
    doc += ["## 3. Complexity", "",
            f"The same {FRAME_CELLS} cells of one simulated test frame for every model, one thread "
            f"(torch.set_num_threads(1), BLAS 1 thread, xgboost nthread=1). Times: {source}. #Params counts learned "
            "numbers (torch parameters; XGBoost tree nodes; P-SVM support vectors, duals, normaliser and PCA; MLP "
            "weights and biases). Size: the saved model file; for generated code as noted. Accuracy: on section 1's "
            "test cells, the row of the model each line runs (the generated spline code and pykan run TravKAN's "
            f"weights; `verify` proves the parity); the XGBoost forest's own. XGBoost {plan.xgb_timing_trees}x6: the "
            f"XGBoost recipe with early stopping off, all {plan.xgb_timing_trees} trees of depth at most 6 grown (the "
            "paper's configuration is 3000x6; the note says how many trees reach depth 6); the early-stopped forest "
            "of section 1 follows it, run by xgboost and as tl2cgen C.", "",
            complexity_markdown(crow, accuracy=accuracy_rows(sim, plan, forest, test)), *ratio_lines(crow), ""]

    say("ablations")
    ab_train, ab_val = _rows(train, plan.ablation_rows, plan.seed), val
    hg = hidden_grid(ab_train, ab_val, test, plan.ablation, plan.hidden, plan.grids)
    g_train, g_val, g_test = simulated_tables(plan, "os128", plan.group_scans, "full")
    fg = feature_groups(_rows(g_train, plan.ablation_rows, plan.seed), g_val, g_test, plan.ablation)
    epochs = "+".join(str(s.epochs) for s in plan.ablation.stages)
    doc += ["## 4. Ablations", "",
            f"TravKAN on {len(ab_train)} training cells of section 1, test set of section 1; recipe: the paper's "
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
                "trees of depth 6, its early-stopped forest as tl2cgen C, P-SVM on 4,000 cells), timed side by side in "
                "one run.", "", bench_markdown(bench, machine), complexity_markdown(brows), *ratio_lines(brows), ""]
    else:
        doc += [f"Not given: {provenance.add_bench}.", ""]
    doc += ["## 6. Microcontrollers (QEMU MPS2 boards)", ""]
    if firmware:
        doc += [f"From `{firmware_json}` (`{FIRMWARE_CHECK} ...` on generated/): "
                "the default artifacts built bare metal for each board and run under qemu-system-arm, their results "
                "compared with the host build's (docs/firmware.md).", "", board_table(firmware)]
    else:
        doc += [f"Not given: {provenance.add_firmware}.", ""]
    doc += [f"_Report built in {time.time() - t0:.0f} s._", ""]
    return "\n".join(doc)


def _kan_recipe(cfg: TrainConfig) -> str:
    stages = " -> ".join(f"G={s.grid} ({s.epochs} ep.)" for s in cfg.stages)
    return (f"[d, {cfg.hidden}, 2], k={cfg.k}: AdamW lr {cfg.lr}, batch {cfg.batch_size}, plateau LR, early stopping "
            f"(patience {cfg.early_stop_patience}); grid stages {stages}")


def _recipe_changes(cfg: TrainConfig, paper: TrainConfig) -> str:
    """The recipe's fields that differ from the paper's protocol, beyond those ``_kan_recipe`` shows."""
    shown = {"hidden", "k", "lr", "batch_size", "early_stop_patience", "stages"}
    ours, theirs = cfg.to_dict(), paper.to_dict()
    return ", ".join(f"{k} = {v}" for k, v in ours.items() if k not in shown and theirs.get(k) != v) or "nothing else"


def recipe_lines(plan: ResultsPlan, split: Split) -> list[str]:
    """What each row was trained with, read back from the plan and the fitted models."""
    models, tf, kan = split.models, plan.transformer, travkan_rows(plan)
    if plan.one_recipe:
        lines = [f"- TravKAN ({PAPER_CONFIG.name}: the paper's protocol, also the default recipe) {_kan_recipe(plan.travkan)}."]
    else:
        lines = [f"- {kan['travkan_paper'][0]} ({PAPER_CONFIG.name}) {_kan_recipe(plan.travkan_paper)}.",
                 f"- {kan['travkan'][0]} ({DEFAULT_CONFIG.name}, what `train` uses without a recipe) "
                 f"{_kan_recipe(plan.travkan)}; beside the paper's protocol: "
                 f"{_recipe_changes(plan.travkan, plan.travkan_paper)}."]
    lines += [f"- MLP, MLP++: the paper's protocol, {sum(s.epochs for s in plan.neural.stages)} epochs at most. MLP is "
              "read literally as stacked linear layers (no activation), i.e. a linear classifier.",
              f"- Transformer (feature tokens, d_model {models['transformer'].d_model}): {sum(s.epochs for s in tf.stages)} "
              f"epochs at most, batch {tf.batch_size}, lr 5e-4 (at 0.005 it collapses to one class), on {plan.transformer_rows} training cells and "
              f"{plan.transformer_val_rows} validation cells (CPU budget: a 2 M-parameter encoder over 29 tokens per cell).",
              f"- P-SVM: nu-SVR pyramid on a {plan.psvm_samples}-cell subsample per level; support vectors per level "
              f"{'/'.join(map(str, models['psvm'].n_support_vectors()))}.",
              f"- XGBoost: {models['xgboost'].n_trees} trees used of {plan.xgb_trees} (early stopping on validation), "
              "depth 6, lr 0.1."]
    for key, (row, lite_row) in kan.items():
        if key in split.lites:
            ir = split.lites[key]
            kinds = [e.kind for layer in ir.layers for e in layer.edges]
            counts = {k: kinds.count(k) for k in sorted(set(kinds))}
            lines.append(f"- {lite_row}: the symbolic stage's fit of {row}, built as C (FLAGS_PARITY); "
                         f"{ir_parameters(ir):,} parameters, edges {counts}.")
    if "tl2cgen_xgboost" in split.peers:
        lines.append(f"- {LABELS['tl2cgen_xgboost']}: the XGBoost above ({models['xgboost'].n_trees} trees) through "
                     f"treelite into {split.peers['tl2cgen_xgboost'].extra['peer'].split(',')[0]}'s C (default "
                     "parameters), built with our C's flags (FLAGS_PARITY), one batch loop per frame "
                     "(templates/verify/peer_tl2cgen.c).")
    if "emlearn_mlp" in split.peers:
        extra = split.peers["emlearn_mlp"].extra
        lines.append(f"- {LABELS['emlearn_mlp']}: scikit-learn MLPClassifier, ReLU {'-'.join(map(str, extra['hidden']))}, "
                     f"Adam, on training z-scores; early stopping on the validation log-loss (best epoch {extra['epochs']}, "
                     f"patience {peers.MLP_PATIENCE}); converted by {extra['peer']} and built like the tl2cgen C "
                     "(templates/verify/peer_emlearn.c standardises each row).")
    return lines


def stderr_progress(quiet: bool) -> Progress:
    start = time.time()

    def say(msg: str) -> None:
        if not quiet:
            print(f"[{time.time() - start:6.0f} s] {msg}", file=sys.stderr, flush=True)

    return say
