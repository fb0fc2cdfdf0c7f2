"""Peak memory and wall time of one command and all its child processes (a verb's --jobs workers).

Runs the command, samples its process tree every 50 ms from /proc (Linux) and prints one JSON
object: the peak of the tree's summed RSS and PSS (PSS shares a page among the processes mapping
it, so it does not count the libraries every spawned worker maps twice), the peak RSS of the largest
worker (sampled) and of the largest process (exact: getrusage of the waited-for tree, the figure
/usr/bin/time -v prints), how many processes ran, the exit code, the wall time and the CPU time of
the whole tree (user + system; on a shared machine the steadier figure):

    .venv/bin/python scripts/measure_memory.py -- .venv/bin/travkan-codegen map --jobs 4 ...

Sampling misses peaks shorter than the interval. ``--write-pcd PATH --points N`` instead writes an
N-point binary PCD of a flat ring 3..40 m around the sensor (float32 x, y, z, intensity 0..255), the
input of the readers' budget figure in the README:

    .venv/bin/python scripts/measure_memory.py --write-pcd /tmp/big.pcd --points 8388608
    .venv/bin/python scripts/measure_memory.py -- .venv/bin/travkan-codegen features --dataset pcd \
        --root /tmp/big.pcd --unlabelled --out /tmp/big.npz --quiet
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

INTERVAL = 0.05


def _ppids() -> dict[int, int]:
    out = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            out[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    return out


def _tree(root: int) -> list[int]:
    parents = _ppids()
    tree, frontier = [root], [root]
    while frontier:
        frontier = [p for p, pp in parents.items() if pp in frontier]
        tree += frontier
    return tree


def _kb(pid: int, file: str, key: str) -> int:
    try:
        for line in Path(f"/proc/{pid}/{file}").read_text().splitlines():
            if line.startswith(key):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def write_pcd(path: Path, n: int) -> None:
    rng = np.random.default_rng(0)
    rho, phi = rng.uniform(3, 40, n), rng.uniform(0, 2 * np.pi, n)
    points = np.stack([rho * np.cos(phi), rho * np.sin(phi), -1.7 + 0.02 * rng.normal(size=n), rng.uniform(0, 255, n)],
                      axis=1).astype("<f4")
    header = (f"VERSION .7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\n"
              f"POINTS {n}\nDATA binary\n")
    path.write_bytes(header.encode() + points.tobytes())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write-pcd", type=Path, help="write an N-point PCD here instead of measuring")
    ap.add_argument("--points", type=int, default=2**23)
    ap.add_argument("command", nargs=argparse.REMAINDER, help="the command, after --")
    args = ap.parse_args()
    if args.write_pcd:
        write_pcd(args.write_pcd, args.points)
        return 0
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    t0 = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    seen: set[int] = set()
    peak = {"rss_total_mb": 0.0, "pss_total_mb": 0.0, "worker_rss_mb": 0.0}
    while proc.poll() is None:
        pids = _tree(proc.pid)
        seen.update(pids)
        rss = {p: _kb(p, "status", "VmRSS:") for p in pids}
        pss = sum(_kb(p, "smaps_rollup", "Pss:") for p in pids)
        peak["rss_total_mb"] = max(peak["rss_total_mb"], sum(rss.values()) / 1024)
        peak["pss_total_mb"] = max(peak["pss_total_mb"], pss / 1024)
        workers = [v for p, v in rss.items() if p != proc.pid]
        peak["worker_rss_mb"] = max([peak["worker_rss_mb"], *(v / 1024 for v in workers)])
        time.sleep(INTERVAL)
    wall = time.perf_counter() - t0
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(json.dumps({"rc": proc.returncode, "wall_s": round(wall, 2), "cpu_s": round(usage.ru_utime + usage.ru_stime, 2),
                      "largest_rss_mb": round(usage.ru_maxrss / 1024, 1),
                      **{k: round(v, 1) for k, v in peak.items()}, "processes": len(seen)}))
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
