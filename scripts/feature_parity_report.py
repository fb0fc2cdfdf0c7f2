"""Regenerate the C-vs-NumPy feature parity table of docs/c-features.md.

    .venv/bin/python scripts/feature_parity_report.py

The default extractor (verify.feature_parity.build) on the first three SemanticKITTI frames of
sequence 00 under $TRAVKAN_SHARED_DATA (default ../shared/data; skipped when absent) and two
simulated HDL-64E scans, against data/features.py and against its 40-digit eigen-solve
(verify.feature_parity.precise_reference).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.readers import semantickitti
from travkan_codegen.sim.lidar import simulate_points, simulate_scan
from travkan_codegen.verify.feature_parity import build, compare, precise_reference

REPO = Path(__file__).resolve().parents[1]


def parity_report(kitti_root: Path | None, sim: Sequence[tuple[int, int]] = ((3, 0), (11, 4))) -> str:
    """The table: C vs NumPy and vs the 40-digit reference on three KITTI frames (when present) and
    two simulated scans."""
    c = build("tkreport", PolarGrid(), F.DEFAULT_FEATURE_SET)
    names = F.feature_names()
    jobs = []
    if kitti_root is not None:
        for frame in range(3):
            path = Path(kitti_root) / "sequences" / "00" / "velodyne" / f"{frame:06d}.bin"
            jobs.append((f"kitti 00/{frame:06d}", semantickitti.read(path), np.fromfile(path, dtype="<f4").reshape(-1, 4)))
    for seed, index in sim:
        jobs.append((f"sim hdl64 {seed}/{index}", simulate_scan(seed, index, "hdl64"), simulate_points(seed, index, "hdl64")[0]))
    lines = ["scan | points | valid cells | same cells | worst rel. vs NumPy (feature) | cells > 1e-6 vs NumPy "
             "| worst rel. vs 40-digit eigh (feature) | worst rel. float32-rounded vs 40-digit",
             "---|---|---|---|---|---|---|---"]
    for label, scan, pts in jobs:
        ids, X = F.compute_features(scan)
        r = c.features(pts)
        same = bool(np.array_equal(r.cell_ids(), ids))
        a = compare(r.features[ids], X, 1e-6, 1e-12)
        _, Xp, _ = precise_reference(F.compute_features, scan)
        b = compare(r.features[ids], Xp, 1e-6, 1e-12)
        f32 = np.abs(r.features[ids].astype(np.float32).astype(np.float64) - Xp) / np.maximum(np.abs(Xp), 1e-12)
        ja, jb = int(np.argmax(a["max_rel"])), int(np.argmax(b["max_rel"]))
        lines.append(f"{label} | {pts.shape[0]} | {ids.size} | {same} | {a['max_rel'][ja]:.1e} ({names[ja]}) | "
                     f"{a['fail_rows'].size} | {b['max_rel'][jb]:.1e} ({names[jb]}) | {f32.max():.1e}")
    return "\n".join(lines)


if __name__ == "__main__":
    root = Path(os.environ.get("TRAVKAN_SHARED_DATA", REPO.parent / "shared" / "data")) / "semantickitti"
    print(parity_report(root if (root / "sequences" / "00" / "velodyne").is_dir() else None))
