"""The default models' decisions from the float32 extractor against the float64 one (docs/c-features.md,
"Decisions").

    .venv/bin/python scripts/f32_decisions.py [--kitti ROOT] [--scans 10]

generated/travkan_features.c's float32 and float64 paths on the first three SemanticKITTI frames of
sequence 00 (ROOT, default ../shared/data/semantickitti; skipped when absent) and the default model's
simulated test scans (seed 1, sequence 08), the committed generated/travkan_lite and travkan_spline
compiled beside it. Per model: the valid cells (valid in either path) whose validity and decision
(margin > NAME_THRESHOLD) agree, and the largest margin difference.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.sim.lidar import simulate_points
from travkan_codegen.verify.feature_parity import build

REPO = Path(__file__).resolve().parents[1]
GENERATED = REPO / "generated"
MODELS = ("travkan_lite", "travkan_spline")


def margins(c, X: np.ndarray, model: str) -> np.ndarray:
    x = np.ascontiguousarray(X, dtype=np.float32)
    logits = np.zeros((x.shape[0], 2), dtype=np.float32)
    getattr(c.lib, f"{model}_f32_batch")(c.ffi.from_buffer("float[]", x),
                                        c.ffi.from_buffer("float[]", logits, require_writable=True), x.shape[0])
    return logits[:, 1] - logits[:, 0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kitti", type=Path, default=REPO.parent / "shared" / "data" / "semantickitti")
    ap.add_argument("--scans", type=int, default=10, help="simulated test scans (default 10)")
    args = ap.parse_args()
    sources = {f"{m}{ext}": (GENERATED / f"{m}{ext}").read_text() for m in MODELS for ext in (".c", ".h")}
    c = build("tkf32dec", PolarGrid(), F.DEFAULT_FEATURE_SET, model_sources=sources,
              model_functions=tuple(f"{m}_f32_batch" for m in MODELS))
    velodyne = args.kitti / "sequences" / "00" / "velodyne"
    scans = [np.fromfile(velodyne / f"{f:06d}.bin", dtype="<f4").reshape(-1, 4)
             for f in range(3) if (velodyne / f"{f:06d}.bin").is_file()]
    n_kitti = len(scans)
    scans += [simulate_points(1, i, "hdl64", "08")[0].astype(np.float32) for i in range(args.scans)]
    same = dict.fromkeys(MODELS, 0)
    worst = dict.fromkeys(MODELS, 0.0)
    cells = 0
    for raw in scans:
        a, b = c.features(raw), c.features(raw.astype(np.float64))
        union = a.valid | b.valid
        cells += int(union.sum())
        for m in MODELS:
            threshold = np.float32(re.search(rf"#define {m.upper()}_THRESHOLD (\S+)f",
                                             (GENERATED / f"{m}.h").read_text()).group(1))
            ma, mb = margins(c, a.features[union], m), margins(c, b.features[union], m)
            same[m] += int(((a.valid == b.valid)[union] & ((ma > threshold) == (mb > threshold))).sum())
            worst[m] = max(worst[m], float(np.abs(ma - mb).max(initial=0.0)))
    print(f"{n_kitti} KITTI frames + {args.scans} simulated test scans: {cells:,} valid cells")
    for m in MODELS:
        print(f"{m}: {same[m]:,} of {cells:,} the same ({100 * same[m] / max(cells, 1):.3f} %), "
              f"largest margin difference {worst[m]:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
