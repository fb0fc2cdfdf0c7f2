"""``travkan-codegen simulate``: write labelled synthetic LiDAR scans (SemanticKITTI / kitti5 layout)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from .. import api
from ..progress import progress_bar, reporter
from ..sim.lidar import SENSORS, sensor


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate", help="simulate labelled LiDAR scans of procedural street scenes",
        description="Ray-cast a real beam pattern (hdl64: Velodyne HDL-64E, 64 x 2000; os128: Ouster OS-1-128, "
        "128 x 1024, with reflectivity) against procedural street scenes and write SemanticKITTI-layout scans "
        "(os128: the 5-channel kitti5 layout) with per-point SemanticKITTI labels. Same seed, same bytes.",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="output dataset root (gets sequences/SS/velodyne and labels); an "
                   "earlier simulate output there is replaced as a whole, any other non-empty folder is refused")
    p.add_argument("--scans", type=int, default=10, help="scans per sequence (default 10)")
    p.add_argument("--seed", type=int, default=0, help="scene and noise seed (default 0)")
    p.add_argument("--sensor", default="hdl64", metavar="{" + ",".join(SENSORS) + "}",
                   help="beam pattern (default hdl64; os128 adds reflectivity, dataset kitti5)")
    p.add_argument("--sequences", default="00", help="comma-separated sequence folders to fill (default 00)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    earlier = _has_entries(args.out)
    start = time.perf_counter()
    with progress_bar(None, None, "scan", args.quiet) as bar:
        api.simulate(args.out, args.scans, args.seed, args.sensor, args.sequences, progress=reporter(bar))
    if not args.quiet:
        s = sensor(args.sensor)
        layout = "kitti5" if s.reflectivity else "semantickitti"
        replaced = ", replacing the earlier simulation there" if earlier else ""
        n = args.scans * len(args.sequences.split(","))
        print(f"wrote {n} {s.name} scans to {args.out} (--dataset {layout}) "
              f"in {time.perf_counter() - start:.1f} s{replaced}")
    return 0


def _has_entries(folder: str) -> bool:
    """Whether ``folder`` holds anything now (an earlier simulation the verb is about to replace)."""
    try:
        return Path(folder).is_dir() and any(Path(folder).iterdir())
    except OSError:
        return False
