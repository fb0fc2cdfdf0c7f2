"""``travkan-codegen map``: a recording -> bird's-eye traversability pictures, one per scan.

The map stage is imported when the verb runs: its C backend pulls in the emitter's sympy and the
IR reference's scipy, a second or more of start-up that ``--help`` and the other verbs do without.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..api.pipeline import check_workers
from ..data.cluster import session
from ..data.labels import TERRAIN_POLICIES
from ..data.readers import count_scans
from ..errors import InputError
from ..progress import progress_bar
from .features import add_grid_arguments, add_source_arguments, add_worker_arguments, grid_of, scan_options, warn


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "map", help="traversability maps of a recording: a PNG and an .npz per scan, and an overview",
        description="Bin every scan into the polar grid, classify each cell with the model and draw the grid "
        "from above (sensor at the centre, forward up): P(traversable) per cell, unknown cells grey, and beside "
        "it the ground truth and the wrong cells where labels exist. Writes OUT/<frame>.png, OUT/<frame>.npz "
        "(cell ids, probabilities, decisions at the model's threshold), OUT/overview.png and OUT/summary.json. "
        "--backend c runs the generated C feature extractor and model over the points and reports every cell "
        "where it differs from the Python path.",
    )  # fmt: skip
    p.add_argument("--model", help="trained checkpoint (.pt); default: the packaged default model")
    p.add_argument("--lite", help="TravKAN-Lite manifest (.json) instead of a checkpoint")
    add_source_arguments(p)
    p.add_argument("--out", required=True, help="output folder (replaced as a whole when the map is complete)")
    p.add_argument("--every", type=int, default=1, help="map every N-th scan (default 1: all)")
    p.add_argument("--backend", choices=("torch", "c"), default="torch",
                   help="torch: features.py and the model in Python (a Lite manifest: its NumPy reference); "
                   "c: the generated C extractor and model through cffi, compared with the Python path")
    p.add_argument("--terrain", default="reference", choices=TERRAIN_POLICIES, help="terrain class policy of the ground truth")
    p.add_argument("--cross-sensor", action="store_true",
                   help="map scans at another intensity scale than the model was trained at (both scales right: "
                   "the features are channel / scale in [0, 1] for both sensors)")
    add_grid_arguments(p)
    add_worker_arguments(p, "worker processes drawing the pictures (default 1; about 200 MB each, and --jobs is "
                         "bounded by the memory available at 256 MiB a worker)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run)


def _report(summary: dict, out: Path, seconds: float) -> None:
    rows = summary["scans"]
    print(f"{out}: {len(rows)} scans mapped ({seconds / len(rows):.2f} s a scan), overview {out / 'overview.png'}")
    outside = sum(r["out_of_domain_cells"] for r in rows)
    print(f"  outside the model's domain (unknown, not traversable): {outside} of {sum(r['valid_cells'] for r in rows)} "
          "valid cells")
    if any("wrong_cells" in r for r in rows):
        wrong = sum(r.get("wrong_cells", 0) for r in rows)
        known = sum(r.get("labelled_cells", 0) for r in rows)
        print(f"  wrong cells: {wrong} of {known} labelled ({100.0 * wrong / max(known, 1):.2f} %)")
    if summary["backend"] == "c":
        differing = [r for r in rows if r["c_differing_cells"]]
        total = sum(r["c_differing_cells"] for r in rows)
        worst = max(r["c_max_abs_prob_diff"] for r in rows)
        print(f"  generated C vs Python: {total} differing cells over {sum(r['valid_cells'] for r in rows)} "
              f"(validity or decision), max |dP| {worst:.2e} inside the domain")
        for r in differing:
            ids = ", ".join(str(c) for c in r["c_differing_cell_ids"])
            print(f"  {r['frame_id']}: {r['c_differing_cells']} cells differ (cell ids {ids}"
                  f"{', ...' if r['c_differing_cells'] > len(r['c_differing_cell_ids']) else ''})")


def run(args: argparse.Namespace) -> int:
    from ..maps.predict import ModelSpec
    from ..ir.monitor import warning as domain_warning
    from ..maps.run import WORKER_BYTES, MapSettings, check_out, run_map

    if args.every < 1:
        raise InputError(f"--every {args.every}: must be at least 1")
    check_workers(args.jobs, args.scheduler, WORKER_BYTES)
    if args.model is not None and args.lite is not None:
        raise InputError("--model/--lite: give one of them, not both")
    out = check_out(args.out)
    settings = MapSettings(ModelSpec(args.model, args.lite), grid_of(args), args.backend, args.terrain,
                           args.cross_sensor)
    files = scan_options(args).files()
    counts = [count_scans(f) for f in files]
    total = None if None in counts else -(-sum(counts) // args.every)
    t0 = time.perf_counter()
    with session(args.scheduler) as client, progress_bar(total, "map", "scan", args.quiet) as bar:
        summary = run_map(files, settings, out, args.every, args.jobs, progress=bar.update, warn=warn, client=client)
    if not args.quiet:
        _report(summary, out, time.perf_counter() - t0)
    message = domain_warning({r["frame_id"]: r["out_of_domain_share"] for r in summary["scans"]}, summary["model"])
    if message:
        warn(message)
    return 0
