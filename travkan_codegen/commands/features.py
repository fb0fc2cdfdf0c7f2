"""``travkan-codegen features``: scan folders -> feature table(s) (.npz, see table.py), or with
``--out DIR/`` a table folder of one shard per sequence (data/shards.py), written as the scans are
read and resumable."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from .. import api
from ..api.pipeline import ScanOptions, output_paths
from ..data.dataset import SPLITS
from ..data.features import DEFAULT_EIGEN, DEFAULT_FEATURE_SET, EIGEN_CONVENTIONS, FEATURE_SETS
from ..data.grid import GridError, PolarGrid
from ..data.intensity import describe
from ..data.labels import TERRAIN_POLICIES
from ..data.readers import DATASETS
from ..data.shards import DEFAULT_MAX_ROWS
from ..errors import InputError
from ..progress import progress_bar, reporter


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


def scan_options(args: argparse.Namespace) -> ScanOptions:
    """Where the scans come from, as the source arguments name it (shared with the map verb)."""
    return ScanOptions(args.dataset, args.root, args.sequences, args.topic, args.intensity_field, args.skip_bad,
                       args.intensity_scale, args.reflectivity_scale)


def grid_of(args: argparse.Namespace) -> PolarGrid:
    try:
        return PolarGrid(args.rings, args.sectors, args.r_min, args.r_max, args.min_points)
    except GridError as exc:
        raise InputError(f"--{exc.setting.replace('_', '-')} {getattr(args, exc.setting)}: {exc}") from None


def warn(message: str) -> None:
    tqdm.write(f"travkan-codegen: warning: {message}", file=sys.stderr)


def is_folder_out(out: str) -> bool:
    return out.endswith(("/", "\\")) or Path(out).is_dir()


def _source(args: argparse.Namespace) -> dict:
    """The keyword arguments of ``api.features`` / ``api.feature_shards`` the flags give."""
    return {"sequences": args.sequences, "features": args.features, "eigen": args.eigen, "terrain": args.terrain,
            "unlabelled": args.unlabelled, "split": args.split, "seed": args.seed, "jobs": args.jobs,
            "topic": args.topic, "intensity_field": args.intensity_field, "skip_bad": args.skip_bad,
            "intensity_scale": args.intensity_scale, "reflectivity_scale": args.reflectivity_scale,
            "scheduler": args.scheduler, "warn": warn}


def run(args: argparse.Namespace) -> int:
    if is_folder_out(args.out):
        return run_sharded(args)
    grid = grid_of(args)
    with progress_bar(None, "features", "file", args.quiet) as bar:
        parts = api.features(args.dataset, args.root, args.out, grid=grid, progress=reporter(bar), **_source(args))
    if not args.quiet:
        parts = {"": parts} if args.split == "none" else parts
        outputs = output_paths(args.out, args.split)
        for part, table in parts.items():
            share = 100.0 * float(table.y.mean()) if len(table) else 0.0
            print(f"{outputs[part]}: {len(table)} cells x {table.n_features} features from "
                  f"{len(set(table.frame_id.tolist()))} scans, {share:.1f} % traversable, intensity {describe(table.scales)}")
    return 0


def run_sharded(args: argparse.Namespace) -> int:
    """--out DIR/: each sequence's scans -> its shards, one sequence at a time (memory: one shard), into
    DIR/ (DIR/train/, val/, test/ with --split); sequences a previous run completed are kept."""

    def done(folder: Path, seq: str, rows: int) -> None:
        if not args.quiet:
            tqdm.write(f"{folder}: sequence {seq}: {rows} cells")

    grid = grid_of(args)
    with progress_bar(None, "features", "file", args.quiet) as bar:
        folders = api.feature_shards(args.dataset, args.root, args.out, grid=grid, shard_rows=args.shard_rows,
                                     progress=reporter(bar), on_sequence=done, **_source(args))
    if not args.quiet:
        for f in folders.values():
            print(f"{f.path}: {f.rows} cells in {f.shards} shards of {f.sequences} sequences")
    return 0
