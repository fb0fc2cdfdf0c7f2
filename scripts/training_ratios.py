"""The training benchmark's figures (tests/bench/test_bench_training.py) from its pytest-benchmark JSON:
CPU seconds per million cell-epochs (median and spread of the rounds), each case's ratio to the MLP of
the same run, and the epoch machinery's overhead over the bare steps.

    .venv/bin/python scripts/training_ratios.py build/bench-training.json [more runs ...]

Prints one Markdown table per run and, for several runs, the ratios' range across them.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

TARGETS = {"train_G8": 1.5, "train_G48": 2.0, "folder_G8": 1.5}


def run_figures(path: Path) -> dict[str, dict]:
    data = json.loads(path.read_text())
    out = {}
    for bench in data["benchmarks"]:
        if bench["group"] != "training":
            continue
        unit = bench["extra_info"]["million_cell_epochs"]
        rounds = bench["stats"]["data"]
        out[bench["param"]] = {"median": statistics.median(rounds) / unit, "min": min(rounds) / unit,
                               "max": max(rounds) / unit, "rounds": len(rounds), "rows": bench["extra_info"]["rows"]}
    return out


def table(figs: dict[str, dict]) -> tuple[str, dict[str, float]]:
    mlp = figs["mlp"]["median"]
    ratios = {case: f["median"] / mlp for case, f in figs.items()}
    lines = ["| case | CPU s per million cell-epochs (median, min-max of rounds) | x MLP | target |", "|---|---:|---:|---|"]
    for case, f in figs.items():
        target = TARGETS.get(case)
        mark = "" if target is None else f"<= {target} ({'met' if ratios[case] <= target else 'NOT met'})"
        lines.append(f"| {case} | {f['median']:.2f} ({f['min']:.2f}-{f['max']:.2f}) | {ratios[case]:.2f} | {mark} |")
    for grid in (8, 48):
        steps, fit, train = (figs.get(f"{case}_G{grid}") for case in ("steps", "fit", "train"))
        if steps and fit:
            over = fit["median"] / steps["median"] - 1
            lines.append(f"| epoch machinery (fit over steps), G = {grid} | {100 * over:+.0f} % | | <= 20 % "
                         f"({'met' if over <= 0.2 else 'NOT met'}) |")
        if steps and train:
            lines.append(f"| the whole verb over the steps, G = {grid} | {100 * (train['median'] / steps['median'] - 1):+.0f} % | | |")
    return "\n".join(lines), ratios


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="pytest-benchmark JSON files (--benchmark-json)")
    args = ap.parse_args()
    every = []
    for path in args.runs:
        figs = run_figures(path)
        text, ratios = table(figs)
        print(f"### {path} ({next(iter(figs.values()))['rows']:,} rows)\n\n{text}\n")
        every.append(ratios)
    if len(every) > 1:
        for case in every[0]:
            values = [r[case] for r in every if case in r]
            print(f"{case}: x MLP {min(values):.2f}-{max(values):.2f} over {len(values)} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
