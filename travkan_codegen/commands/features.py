"""``travkan-codegen features``: scan folders -> feature table(s) (.npz, see table.py), or with
``--out DIR/`` a table folder of one shard per sequence (data/shards.py), written as the scans are
read and resumable."""

from __future__ import annotations

import argparse
import sys
from contextlib import closing
from pathlib import Path

from tqdm import tqdm

from ..atomic import check_output, staged
from ..data.cluster import check_address, session
from ..data.dataset import (SPLITS, WORKER_BYTES, BuildSettings, build_tables, check_build_scales, file_sequence,
                            iter_file_tables, split_parts, split_tables)
from ..data.features import DEFAULT_EIGEN, DEFAULT_FEATURE_SET, EIGEN_CONVENTIONS, FEATURE_SETS
from ..data.grid import GridError, PolarGrid
from ..data.intensity import check_scale, describe
from ..data.labels import TERRAIN_POLICIES
from ..data.readers import DATASETS, NAMED_CHANNELS, ReaderOptions, ScanFile, list_scan_files
from ..data.shards import DEFAULT_MAX_ROWS, ShardWriter
from ..data.table import FeatureTable, save_table
from ..errors import InputError
from ..progress import progress_bar
from ..workers import check_jobs


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "features", help="extract polar-grid cell features and labels from scans into a feature table",
        description="Bin every scan into the polar grid, compute the per-cell features (docs/features.md) and "
        "the cell labels, and write one .npz feature table (or OUT_train/_val/_test.npz with --split), or, with "
        "--out DIR/, a folder of one .npz shard per sequence (DIR/train/, DIR/val/, DIR/test/ with --split) that a "
        "rerun completes.",
    )  # fmt: skip
    add_source_arguments(p)
    p.add_argument("--features", default=DEFAULT_FEATURE_SET, choices=tuple(FEATURE_SETS),
                   help=f"feature set: geom (22), geom+remission (29), full (36, needs reflectivity); default {DEFAULT_FEATURE_SET}")
    p.add_argument("--eigen", default=DEFAULT_EIGEN, choices=EIGEN_CONVENTIONS,
                   help=f"eigenvalue convention of the shape features (default {DEFAULT_EIGEN}; reference = P-SVM code)")
    p.add_argument("--terrain", default="reference", choices=TERRAIN_POLICIES,
                   help="terrain class policy (default reference: SemanticKITTI 72 obstacle, nuScenes 27 traversable)")
    p.add_argument("--unlabelled", action="store_true",
                   help="allow scans without labels (Ouster, ROS bags, PCD): every row gets y = 0 and no cell is dropped")
    p.add_argument("--split", default="none", choices=SPLITS,
                   help="none: one table; kitti: 08 test, other scans 80/20 train/val; eastpark: 00,03 / 01,04 / 02,05")
    p.add_argument("--seed", type=int, default=0, help="seed of the kitti train/val split (default 0)")
    add_grid_arguments(p)
    p.add_argument("--out", required=True, help="output table T.npz (with --split: T_train.npz, T_val.npz, T_test.npz), "
                   "or a folder DIR/ of shards (tables larger than memory; resumable)")
    p.add_argument("--shard-rows", type=int, default=DEFAULT_MAX_ROWS,
                   help=f"--out DIR/: cut a sequence into shards of at most this many cells (default {DEFAULT_MAX_ROWS})")
    add_worker_arguments(p, "worker processes across scan files (default 1; bounded by the memory available at "
                         "128 MiB a worker)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run)


def add_worker_arguments(p: argparse.ArgumentParser, jobs_help: str) -> None:
    """Where the per-file work runs: --jobs local processes or --scheduler a Dask cluster (shared with map)."""
    p.add_argument("--jobs", type=int, default=1, help=jobs_help)
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the files as tasks on the Dask cluster whose scheduler is at ADDRESS (tcp://HOST:PORT; "
                   "the workers read --root by the same path; pip install 'travkan-codegen[cluster]')")


def check_workers(args: argparse.Namespace, worker_bytes: int) -> None:
    """--jobs within count and memory (``worker_bytes`` a worker), or --scheduler instead."""
    check_jobs(args.jobs, "--jobs", worker_bytes)
    if args.scheduler is not None and args.jobs != 1:
        raise InputError("--jobs/--scheduler: give one (the cluster's workers are the jobs)")


def add_source_arguments(p: argparse.ArgumentParser) -> None:
    """Where the scans come from (shared with the map verb)."""
    p.add_argument("--dataset", required=True, choices=DATASETS, help="on-disk layout of --root")
    p.add_argument("--root", required=True, help="dataset root folder (rosbag, pcd: also one bag or file)")
    p.add_argument("--sequences", help="comma-separated sequence folders, e.g. 00,01 (rosbag: bag names; default: all)")
    p.add_argument("--topic", help="rosbag: the sensor_msgs/PointCloud2 topic (default: the bag's only one)")
    p.add_argument("--intensity-field", help="rosbag, pcd: the point field used as intensity "
                   "(default: the first of intensity, reflectivity, remission)")
    p.add_argument("--skip-bad", action="store_true", help="rosbag: skip (and report) unreadable messages instead of stopping")
    p.add_argument("--intensity-scale", type=float, help="full-scale value of the intensity (remission) channel as "
                   "stored: the features use channel / S in [0, 1] (default: the format's, e.g. semantickitti 1, "
                   "nuscenes 255; README: a new sensor)")
    p.add_argument("--reflectivity-scale", type=float,
                   help="full-scale value of the reflectivity channel (--features full; default: the format's, 255)")


def add_grid_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rings", type=int, default=PolarGrid.rings, help="grid rings (default 64)")
    p.add_argument("--sectors", type=int, default=PolarGrid.sectors, help="grid sectors (default 128)")
    p.add_argument("--r-min", type=float, default=PolarGrid.r_min, help="inner planar range, m (default 3)")
    p.add_argument("--r-max", type=float, default=PolarGrid.r_max, help="outer planar range, m (default 40)")
    p.add_argument("--min-points", type=int, default=PolarGrid.min_points, help="points for a valid cell (default 4)")


def source_files(args: argparse.Namespace) -> list[ScanFile]:
    """The scan files named by --dataset/--root/--sequences and the reader options."""
    if not Path(args.root).exists():
        raise InputError(f"--root {args.root}: no such folder or file")
    for flag, value, datasets in (("--topic", args.topic, ("rosbag",)), ("--skip-bad", args.skip_bad, ("rosbag",)),
                                  ("--intensity-field", args.intensity_field, NAMED_CHANNELS)):
        if value and args.dataset not in datasets:
            raise InputError(f"{flag}: only for --dataset {' or '.join(datasets)}")
    options = ReaderOptions(topic=args.topic, intensity_field=args.intensity_field, skip_bad=args.skip_bad,
                            intensity_scale=_scale(args.intensity_scale, "--intensity-scale"),
                            reflectivity_scale=_scale(args.reflectivity_scale, "--reflectivity-scale"))
    return list_scan_files(args.dataset, args.root, _sequences(args.sequences), options)


def _scale(value: float | None, arg: str) -> float | None:
    return None if value is None else check_scale(value, arg)


def _sequences(text: str | None) -> list[str] | None:
    if text is None:
        return None
    seqs = [s.strip() for s in text.split(",")]
    if not all(seqs):
        raise InputError(f"--sequences {text!r}: expected a comma-separated list such as 00,01")
    return seqs


def grid_of(args: argparse.Namespace) -> PolarGrid:
    try:
        return PolarGrid(args.rings, args.sectors, args.r_min, args.r_max, args.min_points)
    except GridError as exc:
        raise InputError(f"--{exc.setting.replace('_', '-')} {getattr(args, exc.setting)}: {exc}") from None


def output_paths(out: str, split: str) -> dict[str, Path]:
    """Where each part goes: {"": OUT} or {"train": OUT_train.npz, "val": ..., "test": ...}."""
    path = check_output(out, "--out")
    if path.suffix != ".npz":
        raise InputError(f"--out {out}: must end in .npz")
    if split == "none":
        return {"": path}
    return {part: path.with_name(f"{path.stem}_{part}.npz") for part in ("train", "val", "test")}


def warn(message: str) -> None:
    tqdm.write(f"travkan-codegen: warning: {message}", file=sys.stderr)


def is_folder_out(out: str) -> bool:
    return out.endswith(("/", "\\")) or Path(out).is_dir()


def default_monitor(names: list[str]):
    """The packaged default model's domain monitor (ir/monitor.py), for tables of its feature set."""
    from ..emit.inputs import default_model_dir
    from ..ir.manifest import IR
    from ..ir.monitor import Monitor

    path = default_model_dir() / "lite.json"
    if not path.is_file():
        return None
    lite = IR.from_json(path, "default manifest")
    return Monitor.of(lite, "the packaged default model") if list(lite.model.feature_names) == names else None


def warn_domain(monitor, shares: dict[str, float]) -> None:
    from ..ir.monitor import warning

    message = monitor and warning(shares, monitor.label)
    if message:
        warn(message)


def run(args: argparse.Namespace) -> int:
    check_workers(args, WORKER_BYTES)
    if args.scheduler is not None:
        check_address(args.scheduler)  # a malformed address before any scan is listed
    if is_folder_out(args.out):
        return run_sharded(args)
    outputs = output_paths(args.out, args.split)
    for path in outputs.values():
        check_output(path, "--out")
    settings = BuildSettings(grid_of(args), args.features, args.eigen, args.terrain, args.unlabelled)
    files = source_files(args)
    with session(args.scheduler) as client, progress_bar(len(files), "features", "file", args.quiet) as bar:
        tables = build_tables(files, settings, args.jobs, progress=bar.update, warn=warn, client=client)
    parts = split_tables(tables, args.split, settings.names, seed=args.seed, warn=warn)
    monitor = default_monitor(settings.names)
    for part, table in parts.items():
        if not len(table):
            warn(f"{outputs[part]}: empty table (no valid cell)")
        elif monitor is not None:
            warn_domain(monitor, monitor.shares(table.X, table.frame_id))
    with staged() as s:
        for part, table in parts.items():
            save_table(table, s.file(outputs[part], "--out"))
    if not args.quiet:
        for part, table in parts.items():
            share = 100.0 * float(table.y.mean()) if len(table) else 0.0
            print(f"{outputs[part]}: {len(table)} cells x {table.n_features} features from "
                  f"{len(set(table.frame_id.tolist()))} scans, {share:.1f} % traversable, intensity {describe(table.scales)}")
    return 0


def run_sharded(args: argparse.Namespace) -> int:
    """--out DIR/: each sequence's scans -> its shards, one sequence at a time (memory: one shard), into
    DIR/ (DIR/train/, val/, test/ with --split); sequences a previous run completed are kept."""
    if args.shard_rows < 1:
        raise InputError(f"--shard-rows {args.shard_rows}: must be at least 1")
    settings = BuildSettings(grid_of(args), args.features, args.eigen, args.terrain, args.unlabelled)
    files = source_files(args)
    out = check_output(args.out, "--out", "into")  # shards are added sequence by sequence (resumable)
    key = {"dataset": args.dataset, "features": args.features, "eigen": args.eigen, "terrain": args.terrain,
           "unlabelled": args.unlabelled, "grid": settings.grid.to_dict(), "split": args.split, "seed": args.seed,
           "intensity_scale": args.intensity_scale, "reflectivity_scale": args.reflectivity_scale,
           "topic": args.topic, "intensity_field": args.intensity_field, "shard_rows": args.shard_rows}
    if args.split == "none":
        parts = {"": list(range(len(files)))}
    else:
        parts = split_parts([f"{file_sequence(f)}/{f.frame_id}" for f in files], args.split, args.seed, warn)
    groups: dict[str, dict[str, list[ScanFile]]] = {part: {} for part in parts}
    for part, idx in parts.items():
        for i in idx:
            groups[part].setdefault(file_sequence(files[i]), []).append(files[i])
    first: list[FeatureTable] = []
    monitor, shares = default_monitor(settings.names), {}
    with session(args.scheduler) as client:  # connected before the writers record their plan in --out
        writers = {part: ShardWriter(out / part, {**key, "part": part}, list(groups[part]), args.shard_rows)
                   for part in parts}
        todo = [(part, seq, group) for part in parts for seq, group in groups[part].items()  # not complete yet
                if not writers[part].complete(seq)]
        pending = [f for _, _, group in todo for f in group]
        with progress_bar(len(files), "features", "file", args.quiet) as bar:
            bar.update(len(files) - len(pending))
            # one stream of every pending file, so the pool or cluster stays busy across sequences; each
            # sequence's shards are written (and the manifest updated) as soon as its last file is in
            with closing(iter_file_tables(pending, settings, args.jobs, client)) as stream:
                for part, seq, group in todo:
                    rows = writers[part].write(seq, _scan_tables(stream, len(group), first, bar, monitor, shares))
                    if not args.quiet:
                        tqdm.write(f"{out / part}: sequence {seq}: {rows} cells")
    warn_domain(monitor, shares)
    if not args.quiet:
        for part, writer in writers.items():
            kept = len(writer.manifest["sequences"])
            rows = sum(i["rows"] for i in writer.manifest["shards"].values())
            print(f"{out / part}: {rows} cells in {len(writer.manifest['shards'])} shards of {kept} sequences")
    return 0


def _scan_tables(stream, n_files: int, first: list[FeatureTable], bar, monitor, shares: dict[str, float]):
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
        bar.update(1)
