"""Reference statistics of simulated scans: cells per scan, traversable share, and how well a
logistic regression separates the classes (figures quoted in docs/simulator.md).

    .venv/bin/python scripts/simulator_stats.py --sensor hdl64 --scans 16 --seed 0

Scans 0..N/2-1 train, N/2..N-1 test; cells as the ``features`` command makes them (64 x 128,
3-40 m, >= 4 points, features.md §3 labels). Needs scikit-learn (the ``dev`` extra).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import balanced_accuracy_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from travkan_codegen.data.dataset import BuildSettings, scan_table
from travkan_codegen.sim.lidar import simulate_scan

CLASSES = {40: "road", 48: "sidewalk", 72: "terrain", 70: "vegetation", 50: "building", 10: "car", 60: "lane-marking"}


def simple_columns(table) -> np.ndarray:
    """z std, z range and mean remission per cell."""
    names = table.feature_names
    z_std, z_min, z_max, rem = (table.X[:, names.index(c)].astype(np.float64) for c in ("z_std", "z_min", "z_max", "rem_mean"))
    return np.column_stack([z_std, z_max - z_min, rem])


def balanced_accuracy(train, test, columns) -> float:
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000, class_weight="balanced"))
    model.fit(np.concatenate([columns(t) for t in train]), np.concatenate([t.y for t in train]))
    predicted = model.predict(np.concatenate([columns(t) for t in test]))
    return float(balanced_accuracy_score(np.concatenate([t.y for t in test]), predicted))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sensor", default="hdl64", choices=("hdl64", "os128"))
    ap.add_argument("--scans", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    settings = BuildSettings(feature_set="full" if args.sensor == "os128" else "geom+remission")
    tables, seconds, remission = [], [], {c: [] for c in CLASSES}
    for i in range(args.scans):
        start = time.process_time()
        scan = simulate_scan(args.seed, i, args.sensor)
        seconds.append(time.process_time() - start)
        tables.append(scan_table(scan, settings))
        for c in CLASSES:
            remission[c].append(scan.remission[scan.labels == c])
    cells = np.array([len(t) for t in tables])
    share = np.array([t.y.mean() for t in tables])
    half = args.scans // 2
    print(f"sensor {args.sensor}, seed {args.seed}, {args.scans} scans")
    print(f"simulation CPU time per scan: median {np.median(seconds) * 1000:.0f} ms")
    print(f"valid cells per scan: mean {cells.mean():.0f} (min {cells.min()}, max {cells.max()})")
    print(f"traversable share of valid cells: {np.concatenate([t.y for t in tables]).mean():.3f} "
          f"(per scan {share.min():.2f}..{share.max():.2f})")
    print("mean remission per class: " + ", ".join(
        f"{name} {np.concatenate(remission[c]).mean():.2f}" for c, name in CLASSES.items() if np.concatenate(remission[c]).size))
    print(f"logistic regression, balanced accuracy on scans {half}..{args.scans - 1}:")
    print(f"  z std, z range, mean remission: {balanced_accuracy(tables[:half], tables[half:], simple_columns):.3f}")
    print(f"  all {len(tables[0].feature_names)} features:            "
          f"{balanced_accuracy(tables[:half], tables[half:], lambda t: t.X.astype(np.float64)):.3f}")


if __name__ == "__main__":
    main()
