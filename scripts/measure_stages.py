"""Time and peak memory of every stage of the full-dataset recipe (docs/full-dataset.md), measured
at small scale on simulated HDL-64E scans, with the per-unit rates the docs extrapolate from.

    nice -n 10 .venv/bin/python scripts/measure_stages.py --scans 20 --work /tmp/tk-stages

Each stage runs as its own ``travkan-codegen`` process under /usr/bin/time (wall seconds, peak
RSS, and CPU seconds: wall time on a shared machine says little). Training is timed per epoch at
the first and the last grid of the paper's recipe (G = 8 and 48, hidden 24, batch 30000) as the
difference between a 3-epoch and a 1-epoch run (start-up and the threshold choice cancel), so CPU
seconds per million cells per epoch can be scaled to any table.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from travkan_codegen.data.shards import open_table

TOOL = [sys.executable, "-m", "travkan_codegen"]


def timed(args: list[str], work: Path) -> dict:
    """Run one CLI stage under /usr/bin/time; its wall time and peak RSS."""
    out = work / "time.txt"
    proc = subprocess.run(["/usr/bin/time", "-f", "%e %U %S %M", "-o", str(out), *TOOL, *args], capture_output=True,
                          text=True)
    if proc.returncode:
        raise SystemExit(f"{' '.join(args[:1])} failed:\n{proc.stderr}")
    seconds, user, system, kib = out.read_text().split()[-4:]
    return {"seconds": float(seconds), "cpu_seconds": round(float(user) + float(system), 1),
            "peak_rss_mib": round(int(kib) / 1024, 1)}


def epoch_recipe(work: Path, grid: int, epochs: int) -> Path:
    path = work / f"g{grid}_e{epochs}.toml"
    path.write_text(f"hidden = 24\nbatch_size = 30000\ngrid_update_epochs = 1\n"
                    f"[[stages]]\ngrid = {grid}\nepochs = {epochs}\n")
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=20, help="simulated scans in each of sequences 00 and 08")
    ap.add_argument("--work", default="/tmp/tk-stages")
    args = ap.parse_args()
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    scans, tables = work / "scans", work / "tables"
    if not scans.is_dir():
        subprocess.run([*TOOL, "simulate", "--quiet", "--out", str(scans), "--scans", str(args.scans),
                        "--sequences", "00,08", "--seed", "7"], check=True)
    n_scans = 2 * args.scans
    res: dict = {"scans": n_scans}
    res["features"] = timed(["features", "--quiet", "--dataset", "semantickitti", "--root", str(scans), "--split",
                             "kitti", "--out", f"{tables}/"], work)
    cells = {part: len(open_table(tables / part)) for part in ("train", "val", "test")}
    res["cells"] = cells
    res["features"]["cpu_seconds_per_scan"] = round(res["features"]["cpu_seconds"] / n_scans, 3)
    for grid in (8, 48):
        runs = {e: timed(["train", "--quiet", "--device", "cpu", "--train", str(tables / "train"), "--val",
                          str(tables / "val"), "--config", str(epoch_recipe(work, grid, e)),
                          "--out", str(work / f"g{grid}_e{e}.pt")], work) for e in (1, 3)}
        epoch_cpu = (runs[3]["cpu_seconds"] - runs[1]["cpu_seconds"]) / 2
        res[f"train_G{grid}"] = {"runs": runs, "cpu_seconds_per_epoch": round(epoch_cpu, 1),
                                 "cpu_seconds_per_million_cells_epoch":
                                     round(epoch_cpu / ((cells["train"] + cells["val"]) / 1e6), 1)}
    res["symbolic"] = timed(["symbolic", "--quiet", "--best-effort", "--model", str(work / "g8_e3.pt"), "--data", str(tables / "train"),
                             "--test", str(tables / "test"), "--out", str(work / "lite.json")], work)
    res["evaluate"] = timed(["evaluate", "--quiet", "--test", str(tables / "test"), "--models", str(work / "g8_e3.pt"),
                             "--lite", str(work / "lite.json"), "--json", str(work / "results.json")], work)
    res["evaluate"]["cpu_seconds_per_million_cells"] = round(res["evaluate"]["cpu_seconds"] / (cells["test"] / 1e6), 1)
    res["export"] = timed(["export", "--quiet", "--target", "c", "--form", "lite", "--lite", str(work / "lite.json"),
                           "--model", str(work / "g8_e3.pt"), "--with-features", "--out", str(work / "firmware")], work)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
