"""The pipeline's first stages as functions: simulate scans, build feature tables, train, fit the Lite.

Each function checks every argument before its work (an ``InputError`` naming the parameter), writes
its outputs all-or-nothing, and is what the CLI verb of the same name runs (the verb parses flags
and prints). Tables and models may be given as objects or as paths.
"""

from __future__ import annotations

import math
import os
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence, Union

import numpy as np

from ..atomic import check_output, staged, write_text_atomic
from ..data.cluster import check_address, session
from ..data.dataset import WORKER_BYTES, BuildSettings, build_tables, check_build_scales, file_sequence, \
    iter_file_tables, split_parts, split_tables
from ..data.features import DEFAULT_EIGEN, DEFAULT_FEATURE_SET
from ..data.grid import PolarGrid
from ..data.intensity import check_same, check_scale
from ..data.readers import NAMED_CHANNELS, ReaderOptions, ScanFile, list_scan_files
from ..data.shards import DEFAULT_MAX_ROWS, AnyTable, ShardedTable, ShardWriter, open_table, sample
from ..data.shards import labels as table_labels
from ..data.table import FeatureTable, save_table
from ..errors import InputError, check_count, given, param
from ..data.workers import check_jobs
from .objects import Lite, Model, Training

PathLike = Union[str, os.PathLike]
Progress = Callable[[int, Union[int, None]], None]  # (steps just done, total steps or None)
Warn = Callable[[str], None]


def _path(value) -> PathLike | None:
    """``value`` when it is a path (messages then name it beside its parameter), else None."""
    return value if isinstance(value, (str, os.PathLike)) else None


def _step(progress: Progress | None, total: int | None) -> Callable[[int], None] | None:
    return None if progress is None else (lambda n: progress(n, total))


def check_workers(jobs: int, scheduler: str | None, worker_bytes: int = WORKER_BYTES) -> None:
    """Local worker processes (``jobs``, as many as fit in memory at ``worker_bytes`` each) or a Dask
    cluster (``scheduler``), not both; a malformed address is refused before any scan is listed (shared
    with the map verb)."""
    check_jobs(jobs, param("jobs"), worker_bytes)
    if scheduler is not None:
        if jobs != 1:
            raise InputError(f"{param('jobs')}/{param('scheduler')}: give one (the cluster's workers are the jobs)")
        check_address(scheduler)


# -- simulate ------------------------------------------------------------------------------------------
def simulate(out: PathLike, scans: int = 10, seed: int = 0, sensor: str = "hdl64",
             sequences: Sequence[str] | str = ("00",), progress: Progress | None = None) -> Path:
    """Simulate labelled LiDAR scans of procedural street scenes into the dataset root ``out``.

    ``sensor`` hdl64 (Velodyne HDL-64E, SemanticKITTI layout) or os128 (Ouster OS-1-128 with
    reflectivity, kitti5 layout); ``sequences`` the sequence folders to fill (a list or "00,08").
    Same seed, same bytes. An earlier simulation in ``out`` is replaced as a whole; any other
    non-empty folder is refused. Returns ``out``.

    >>> root = tk.simulate("scans", scans=4, seed=1, sequences=["00", "08"])   # doctest: +SKIP
    """
    from ..sim.lidar import MAX_SCANS, SIMULATION_INFO, check_sequences, sensor as sensor_of, write_dataset

    s = sensor_of(sensor)
    check_count(scans, param("scans"), 1, MAX_SCANS)
    if seed < 0:
        raise InputError(f"{given('seed', seed)}: must be >= 0")
    seqs = [x.strip() for x in sequences.split(",")] if isinstance(sequences, str) else list(sequences)
    check_sequences(seqs)
    root = check_output(out, param("out"), "whole", SIMULATION_INFO, "an earlier simulate output")
    with staged() as st:
        write_dataset(st.whole(root, param("out")), scans, seed, s.name, seqs,
                      progress=_step(progress, scans * len(seqs)))
    return root


# -- features -----------------------------------------------------------------------------------------
def scan_files(dataset: str, root: PathLike, sequences: Sequence[str] | str | None = None, *, topic: str | None = None,
               intensity_field: str | None = None, skip_bad: bool = False, intensity_scale: float | None = None,
               reflectivity_scale: float | None = None) -> list[ScanFile]:
    """The scan files of ``dataset`` under ``root`` (sorted) with the reader options; shared by the map verb."""
    if not Path(root).exists():
        raise InputError(f"{given('root', root)}: no such folder or file")
    for name, value, datasets in (("topic", topic, ("rosbag",)), ("skip_bad", skip_bad, ("rosbag",)),
                                  ("intensity_field", intensity_field, NAMED_CHANNELS)):
        if value and dataset not in datasets:
            raise InputError(f"{param(name)}: only for {param('dataset')} {' or '.join(datasets)}")
    options = ReaderOptions(topic=topic, intensity_field=intensity_field, skip_bad=skip_bad,
                            intensity_scale=_scale(intensity_scale, "intensity_scale"),
                            reflectivity_scale=_scale(reflectivity_scale, "reflectivity_scale"))
    return list_scan_files(dataset, root, _sequences(sequences), options)


def _scale(value: float | None, name: str) -> float | None:
    return None if value is None else check_scale(value, param(name))


def _sequences(value: Sequence[str] | str | None) -> list[str] | None:
    if value is None:
        return None
    seqs = [s.strip() for s in value.split(",")] if isinstance(value, str) else [str(s).strip() for s in value]
    if not all(seqs):
        raise InputError(f"{given('sequences', repr(value))}: expected a comma-separated list such as 00,01")
    return seqs


def output_paths(out: PathLike, split: str) -> dict[str, Path]:
    """Where ``features`` writes each part: {"": OUT} or {"train": OUT_train.npz, "val": ..., "test": ...}."""
    path = check_output(out, param("out"))
    if path.suffix != ".npz":
        raise InputError(f"{given('out', out)}: must end in .npz")
    if split == "none":
        return {"": path}
    return {part: path.with_name(f"{path.stem}_{part}.npz") for part in ("train", "val", "test")}


@dataclass(frozen=True)
class ScanOptions:
    """Where the scans come from and how they are read (the ``features`` and ``map`` verbs' source)."""

    dataset: str
    root: PathLike
    sequences: Sequence[str] | str | None = None
    topic: str | None = None
    intensity_field: str | None = None
    skip_bad: bool = False
    intensity_scale: float | None = None
    reflectivity_scale: float | None = None

    def files(self) -> list[ScanFile]:
        return scan_files(self.dataset, self.root, self.sequences, topic=self.topic,
                          intensity_field=self.intensity_field, skip_bad=self.skip_bad,
                          intensity_scale=self.intensity_scale, reflectivity_scale=self.reflectivity_scale)


def features(dataset: str, root: PathLike, out: PathLike | None = None, *, sequences: Sequence[str] | str | None = None,
             features: str = DEFAULT_FEATURE_SET, eigen: str = DEFAULT_EIGEN, terrain: str = "reference",
             unlabelled: bool = False, split: str = "none", seed: int = 0, grid: PolarGrid | None = None,
             jobs: int = 1, topic: str | None = None, intensity_field: str | None = None, skip_bad: bool = False,
             intensity_scale: float | None = None, reflectivity_scale: float | None = None,
             scheduler: str | None = None, progress: Progress | None = None,
             warn: Warn | None = None) -> FeatureTable | dict[str, FeatureTable]:
    """Scans -> per-cell features and labels: one FeatureTable, or with ``split`` the parts train/val/test.

    ``dataset`` is the on-disk layout of ``root`` (semantickitti, nuscenes, ouster, kitti5, rosbag,
    pcd); ``features`` the feature set (geom, geom+remission, full); ``split`` none, kitti (sequence
    08 tests, the other scans 80/20 train/val by scan) or eastpark. With ``out`` (``T.npz``) the
    table, or ``T_train.npz``, ``T_val.npz``, ``T_test.npz``, is also written. The files are read by
    ``jobs`` local processes, or as tasks on the Dask cluster whose scheduler is at ``scheduler``
    (tcp://HOST:PORT; the optional ``cluster`` extra). ``warn`` hears of skipped points and empty
    scans (default: stderr).

    >>> parts = tk.features("semantickitti", "scans", split="kitti")           # doctest: +SKIP
    >>> parts["train"].X.shape                                                  # doctest: +SKIP
    """
    check_workers(jobs, scheduler)
    outputs = output_paths(out, split) if out is not None else None
    for path in (outputs or {}).values():
        check_output(path, param("out"))
    settings = BuildSettings(grid or PolarGrid(), features, eigen, terrain, unlabelled)
    files = ScanOptions(dataset, root, sequences, topic, intensity_field, skip_bad, intensity_scale,
                        reflectivity_scale).files()
    with session(scheduler) as client:
        tables = build_tables(files, settings, jobs, progress=_step(progress, len(files)), warn=warn, client=client)
    parts = split_tables(tables, split, settings.names, seed=seed, warn=warn)
    monitor = _default_monitor(settings.names)
    for part, table in parts.items():
        if not len(table):
            if outputs is not None:
                (warn or _stderr)(f"{outputs[part]}: empty table (no valid cell)")
        elif monitor is not None:
            _warn_domain(monitor, monitor.shares(table.X, table.frame_id), warn)
    if outputs is not None:
        with staged() as s:
            for part, table in parts.items():
                save_table(table, s.file(outputs[part], param("out")))
    return parts[""] if split == "none" else parts


def _default_monitor(names: list[str]):
    """The packaged default model's domain monitor (ir/monitor.py), for tables of its feature set: a
    table mostly outside the domain the default model was trained on is worth a warning."""
    from ..emit.inputs import default_model_dir
    from ..ir.manifest import IR
    from ..ir.monitor import Monitor

    path = default_model_dir() / "lite.json"
    if not path.is_file():
        return None
    lite = IR.from_json(path, "default manifest")
    return Monitor.of(lite, "the packaged default model") if list(lite.model.feature_names) == names else None


def _warn_domain(monitor, shares: dict[str, float], warn: Warn | None) -> None:
    from ..ir.monitor import warning

    message = monitor and warning(shares, monitor.label)
    if message:
        (warn or _stderr)(message)


def _stderr(message: str) -> None:
    import sys

    print(f"travkan-codegen: warning: {message}", file=sys.stderr)


@dataclass(frozen=True)
class ShardFolder:
    """One table folder ``feature_shards`` completed: its rows, shards and complete sequences."""

    path: Path
    rows: int
    shards: int
    sequences: int


def feature_shards(dataset: str, root: PathLike, out: PathLike, *, sequences: Sequence[str] | str | None = None,
                   features: str = DEFAULT_FEATURE_SET, eigen: str = DEFAULT_EIGEN, terrain: str = "reference",
                   unlabelled: bool = False, split: str = "none", seed: int = 0, grid: PolarGrid | None = None,
                   shard_rows: int = DEFAULT_MAX_ROWS, jobs: int = 1, topic: str | None = None,
                   intensity_field: str | None = None, skip_bad: bool = False, intensity_scale: float | None = None,
                   reflectivity_scale: float | None = None, scheduler: str | None = None,
                   progress: Progress | None = None, warn: Warn | None = None,
                   on_sequence: Callable[[Path, str, int], None] | None = None) -> dict[str, ShardFolder]:
    """``features`` into the folder ``out`` (``out/train``, ``val``, ``test`` with ``split``): one shard per
    sequence of at most ``shard_rows`` cells, written as the scans are read (memory: one shard) and
    resumable, for tables larger than memory. ``on_sequence(folder, sequence, rows)`` after each sequence.
    Returns {part: ShardFolder}; open a folder with ``tk.open_table``.

    >>> tk.feature_shards("semantickitti", "scans", "tables/", split="kitti")  # doctest: +SKIP
    >>> train = tk.open_table("tables/train")                                # doctest: +SKIP
    """
    check_workers(jobs, scheduler)
    if shard_rows < 1:
        raise InputError(f"{given('shard_rows', shard_rows)}: must be at least 1")
    settings = BuildSettings(grid or PolarGrid(), features, eigen, terrain, unlabelled)
    files = ScanOptions(dataset, root, sequences, topic, intensity_field, skip_bad, intensity_scale,
                        reflectivity_scale).files()
    folder = check_output(out, param("out"), "into")  # shards are added sequence by sequence (resumable)
    key = {"dataset": dataset, "features": features, "eigen": eigen, "terrain": terrain, "unlabelled": unlabelled,
           "grid": settings.grid.to_dict(), "split": split, "seed": seed, "intensity_scale": intensity_scale,
           "reflectivity_scale": reflectivity_scale, "topic": topic, "intensity_field": intensity_field,
           "shard_rows": shard_rows}
    if split == "none":
        parts = {"": list(range(len(files)))}
    else:
        parts = split_parts([f"{file_sequence(f)}/{f.frame_id}" for f in files], split, seed, warn)
    groups: dict[str, dict[str, list[ScanFile]]] = {part: {} for part in parts}
    for part, idx in parts.items():
        for i in idx:
            groups[part].setdefault(file_sequence(files[i]), []).append(files[i])
    first: list[FeatureTable] = []
    monitor, shares = _default_monitor(settings.names), {}
    step = _step(progress, len(files)) or (lambda n: None)
    with session(scheduler) as client:  # connected before the writers record their plan in ``out``
        writers = {part: ShardWriter(folder / part, {**key, "part": part}, list(groups[part]), shard_rows, param("out"))
                   for part in parts}
        todo = [(part, seq, group) for part in parts for seq, group in groups[part].items()  # not complete yet
                if not writers[part].complete(seq)]
        pending = [f for _, _, group in todo for f in group]
        step(len(files) - len(pending))
        # one stream of every pending file, so the pool or cluster stays busy across sequences; each
        # sequence's shards are written (and the manifest updated) as soon as its last file is in
        with closing(iter_file_tables(pending, settings, jobs, client)) as stream:
            for part, seq, group in todo:
                rows = writers[part].write(seq, _scan_tables(stream, len(group), first, step, warn or _stderr, monitor,
                                                             shares))
                if on_sequence:
                    on_sequence(folder / part, seq, rows)
    _warn_domain(monitor, shares, warn)
    return {part: ShardFolder(folder / part, sum(i["rows"] for i in w.manifest["shards"].values()),
                              len(w.manifest["shards"]), len(w.manifest["sequences"])) for part, w in writers.items()}


def _scan_tables(stream, n_files: int, first: list[FeatureTable], step: Callable[[int], None], warn: Warn, monitor,
                 shares: dict[str, float]):
    """The per-scan tables of the next ``n_files`` results of ``stream``, in order, each at the intensity
    scale of the run's first scan; each scan's share of cells outside the ``monitor``'s domain goes into
    ``shares``."""
    for _ in range(n_files):
        tables, warnings = next(stream)
        for message in warnings:
            warn(message)
        for table in tables:
            if not first:
                first.append(table)
            check_build_scales(first[0], table)
            if monitor is not None and len(table):
                shares.update(monitor.shares(table.X, table.frame_id))
            yield table
        step(1)


# -- train --------------------------------------------------------------------------------------------
IN_MEMORY_FAMILIES = ("psvm", "xgboost")  # their fits take arrays, not a stream of batches


def _table(value, name: str) -> AnyTable:
    """A table given as an object, or opened from its path (a file, or a folder of shards)."""
    if isinstance(value, (FeatureTable, ShardedTable)):
        return value
    return open_table(value, param(name))


def _config(config, hidden: int | None, seed: int | None, model: str):
    """The recipe: a TOML path (default travkan-coarse.toml), a dict of its keys or a TrainConfig, with overrides."""
    from ..model.training import TrainConfig, config_from_dict, load_config

    if isinstance(config, TrainConfig):
        cfg = config
    elif isinstance(config, dict):
        cfg = config_from_dict(config, param("config"))
    else:
        cfg = load_config(config)
    return cfg.with_overrides(f"{param('hidden')}/{param('seed')}", hidden=hidden, seed=seed, model=model)


def train(train: FeatureTable | PathLike, val: FeatureTable | PathLike, config=None, model: str = "travkan",
          device: str = "auto", *, hidden: int | None = None, seed: int | None = None,
          operating_point: float | None = None, out: PathLike | None = None, quiet: bool = True) -> Model:
    """Train TravKAN (or a baseline: ``model`` mlp, mlp++, transformer, psvm, xgboost) on feature tables.

    ``train`` and ``val`` are FeatureTables or paths (a folder of shards is streamed); ``config`` a
    recipe: a TOML path (default train/configs/travkan-coarse.toml), a dict of its keys or a
    TrainConfig; ``hidden``/``seed`` override it. The operating threshold is chosen on ``val`` (best
    balanced accuracy, or ``operating_point``: the untraversable recall to keep). With ``out`` the
    model is saved there (its suffix checked before training). ``device``: auto, cpu or cuda.

    >>> model = tk.train("t_train.npz", "t_val.npz", config={"hidden": 8})   # doctest: +SKIP
    """
    from ..model.threshold import check_operating_point, check_two_classes, choose_threshold
    from ..model.device import resolve_device
    from ..model.registry import DISPLAY_NAMES, SUFFIX
    from ..model.scores import table_scores
    from ..model.training import DEFAULT_CONFIG, build_travkan, check_size, fit

    if out is not None:
        check_output(out, param("out"))
    operating_point = check_operating_point(operating_point, param("operating_point"))
    cfg = _config(config, hidden, seed, model)
    auto_cpu = model == "psvm" and device == "auto"  # libsvm runs on the CPU only
    dev = resolve_device("cpu" if auto_cpu else device, arg=param("device"))
    tables = {name: _table(value, name) for name, value in (("train", train), ("val", val))}
    where = {name: given(name, _path(value)) for name, value in (("train", train), ("val", val))}
    tr, va = tables["train"], tables["val"]
    if va.feature_names != tr.feature_names:
        raise InputError(f"{where['val']}: feature set differs from {where['train']}")
    check_same(tr.scales, va.scales, where["val"], where["train"])
    if isinstance(va, FeatureTable):  # before training (a folder's labels are read once, after it)
        check_two_classes(va.y, where["val"])
    result = None
    if model != "travkan":
        from ..model.baselines.training import BASELINES

        if out is not None and Path(out).suffix != SUFFIX[model]:  # before minutes of training
            raise InputError(f"{given('out', out)}: a {model} model is saved as a {SUFFIX[model]} file")
        for name, table in tables.items():
            if model in IN_MEMORY_FAMILIES and not isinstance(table, FeatureTable):
                raise InputError(f"{where[name]}: {DISPLAY_NAMES[model]} trains on a table in memory, not a folder "
                                 "of shards (the torch families stream one)")
        module = BASELINES[model](tr, va, cfg, quiet, None, dev)
    else:
        recipe = given("config", _path(config) or (DEFAULT_CONFIG if config is None else None))
        check_size(cfg, tr.n_features, recipe)
        module = build_travkan(tr.feature_names, cfg)
        result = fit(module, tr, va, cfg, quiet=quiet, device=dev)
        if not math.isfinite(result.best_val_loss):
            raise InputError(f"{recipe}: training diverged (the validation loss was never finite); lower lr")
    module.intensity_scales = dict(tr.scales)
    if result is not None and result.val_margins is not None:  # the best epoch scored the table already
        scores, labels = result.val_margins.double().numpy(), table_labels(va)
    else:
        scores, labels = table_scores(module, va, dev)
    choice = choose_threshold(labels, scores, operating_point, where["val"])
    module.threshold = choice.threshold
    module.operating_point = operating_point  # symbolic chooses the Lite's threshold by the same rule
    fitted = Model(module, cfg.to_dict(), _training(choice.rule, dev.type, scores, labels, choice.threshold, result))
    if out is not None:
        fitted.save(out)  # its suffix checked before training
    return fitted


def _training(rule: str, device: str, scores: np.ndarray, labels: np.ndarray, threshold: float, result) -> Training:
    from ..model.metrics import MetricError, compute_metrics

    info = Training(rule, device, None, None, best_val_loss=result and result.best_val_loss,
                    pruned=result and result.pruned)
    try:
        info.at_zero, info.at_threshold = compute_metrics(labels, scores), compute_metrics(labels, scores, threshold)
    except MetricError as exc:
        info.metrics_undefined = str(exc)
    return info


# -- symbolic -----------------------------------------------------------------------------------------
FOLDER_SAMPLE_ROWS = 100_000  # the edge fits use 20,000 of them; the stage's memory grows with rows x edges


def _table_or_sample(value, name: str) -> FeatureTable:
    """A table in memory, or a uniform row sample of a table folder (read shard by shard)."""
    table = _table(value, name)
    if isinstance(table, FeatureTable):
        return table
    return sample(table, FOLDER_SAMPLE_ROWS, np.random.default_rng(0))


def _limit(value: float, name: str) -> float:
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"{given(name, value)}: must be a finite number >= 0 (points)")
    return value


def short(row: dict) -> str:
    """A point of the search in a few words: its parameters, validation drops and probes."""
    return (f"{row['params']} parameters, validation ROC AUC drop {row['val_roc_auc_drop']:.2f} pt, "
            f"balanced-accuracy drop {row['val_balanced_accuracy_drop']:.2f} pt, probe cells Lite-go-parent-stop "
            f"{row['probe_unsafe_percent']:.2f} %")


def _travkan(value, name: str = "model"):
    """The TravKAN module of a Model, a module or a checkpoint path."""
    from ..model.checkpoint import load_checkpoint
    from ..model.kan import TravKAN

    module = value.module if isinstance(value, Model) else value
    if isinstance(module, (str, os.PathLike)):
        module = load_checkpoint(module, param(name))
    if not isinstance(module, TravKAN):
        raise InputError(f"{given(name, _path(value))}: not a TravKAN checkpoint")
    return module


def symbolic(model: Model | PathLike, data: FeatureTable | PathLike, val: FeatureTable | PathLike | None = None,
             max_auc_drop: float = 0.5, max_balacc_drop: float = 1.0, max_params: int | None = None, *,
             max_unsafe: float = 1.0, shift_val: Sequence[FeatureTable | PathLike] = (),
             test: FeatureTable | PathLike | None = None, budget: float | None = None, best_effort: bool = False,
             jobs: int = 1, device: str = "cpu", out: PathLike | None = None, progress: Progress | None = None,
             on_point: Callable[[dict], None] | None = None) -> Lite:
    """The smallest TravKAN-Lite whose validation ROC AUC and balanced-accuracy drops against ``model``
    stay within ``max_auc_drop`` / ``max_balacc_drop`` points (and ``max_params``), and that says
    traversable where the model says not on at most ``max_unsafe`` percent of the probe cells (validation
    rows pushed outside the training domain, and the rows of the ``shift_val`` tables: another sensor,
    another scene; their labels unused); the Lite's own threshold is raised where that needs it.

    ``data`` is the training table (edge domains, sample density, refit rows); ``val`` the table the
    constraint is checked on (default: every 5th frame of ``data`` held out); ``test`` adds the
    Lite-vs-full figures to the report. When nothing meets the constraint an InputError says how
    close the search came, unless ``best_effort`` (the closest Lite is returned). ``budget``: the
    expert knob instead of the search (one Lite at that RMS margin error). With ``out`` the
    manifest is written there. ``device``: where the joint refits run (float64 L-BFGS): cpu (one
    thread), cuda or auto. ``on_point(row)`` hears of every point the search evaluates.

    >>> lite = tk.symbolic(model, parts["train"], val=parts["val"])         # doctest: +SKIP
    >>> lite.n_params, lite.met                                             # doctest: +SKIP
    """
    from ..model.deployment import check_table_scales
    from ..model.device import resolve_device
    from ..symbolic.pipeline import SymbolicOptions, check_table, run_pipeline
    from ..symbolic.search import Constraint

    if budget is not None and not (math.isfinite(budget) and budget > 0):
        raise InputError(f"{given('budget', budget)}: must be a positive number")
    check_count(jobs, param("jobs"))
    if max_params is not None and max_params < 1:
        raise InputError(f"{given('max_params', max_params)}: must be >= 1")
    if not (math.isfinite(max_unsafe) and 0.0 <= max_unsafe <= 100.0):
        raise InputError(f"{given('max_unsafe', max_unsafe)}: must be a share of probe cells in 0..100 (percent)")
    constraint = Constraint(_limit(max_auc_drop, "max_auc_drop"), _limit(max_balacc_drop, "max_balacc_drop"),
                            max_params, max_unsafe)
    dev = resolve_device(device, arg=param("device"))
    if out is not None:
        check_output(out, param("out"))
    module = _travkan(model)
    model_where = given("model", _path(model))
    tables, where = {}, {}
    for name, value in (("data", data), ("val", val), ("test", test)):
        if value is None:
            continue
        tables[name], where[name] = _table_or_sample(value, name), given(name, _path(value))
        check_table(module, tables[name], where[name])
        check_table_scales(module, tables[name].scales, where[name], model_where)
    shift = []
    for value in shift_val:  # any intensity scale: probes, compared with the parent's own margins
        name = given("shift_val", _path(value))
        table = _table_or_sample(value, "shift_val")
        check_table(module, table, name)
        if len(table) == 0:
            raise InputError(f"{name}: no rows")
        shift.append((name, table))
    n_edges = int(module.layers[0].coef.shape[0] * module.layers[0].coef.shape[1] + module.layers[1].coef.shape[0])
    options = SymbolicOptions(constraint, budget, jobs, best_effort, where["data"], where.get("val", param("val")),
                              param("test"), dev, tuple(shift))
    ir, outcome = run_pipeline(module, tables["data"], options, tables.get("val"), tables.get("test"),
                               progress=_step(progress, n_edges),
                               on_point=None if on_point is None else (lambda p: on_point(p.row())))
    if budget is None and not outcome.met and not best_effort:
        kept = (f"nothing written to {given('out', out)} ({param('best_effort')} writes it)" if out is not None
                else f"{param('best_effort')} returns it")
        raise InputError(f"no Lite meets the constraint on {outcome.validation}; closest: {short(outcome.point.row())}; "
                         f"{kept}")
    if out is not None:
        write_text_atomic(out, ir.to_json())
    return Lite(ir)
