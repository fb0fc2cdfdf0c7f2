"""Which hidden widths give the emlearn MLP peer an accuracy comparable to the other models? (the
figures quoted in docs/evaluation.md, which justify ``peers.MLP_HIDDEN``)

    nice -n 10 .venv/bin/python scripts/mlp_peer_widths.py [--widths 16 32-16 64-32 64-64]

The tables of RESULTS.md section 1 (the full plan's simulated hdl64 scans, seed 0); each width is
trained by ``peers.train_mlp_peer`` (early stopping on the validation table) and scored on the test
cells by scikit-learn (the emlearn C equals it, tests/test_peers.py).
"""

from __future__ import annotations

import argparse
import time

from travkan_codegen.evaluation import peers
from travkan_codegen.evaluation.results import ResultsPlan, simulated_tables
from travkan_codegen.model.metrics import as_percent, compute_metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--widths", nargs="+", default=["16", "32-16", "64-32", "64-64"], help="hidden widths, a-b-...")
    args = ap.parse_args()
    plan = ResultsPlan(quick=False)
    train, val, test = simulated_tables(plan, "hdl64", plan.sim_scans, "geom+remission")
    print(f"{len(train)} / {len(val)} / {len(test)} cells\n")
    print("| hidden | weights | best epoch | Bal. Acc. | ROC AUC | fit s |\n|---|---:|---:|---:|---:|---:|")
    for width in args.widths:
        hidden = tuple(int(w) for w in width.split("-"))
        t0 = time.perf_counter()
        mlp = peers.train_mlp_peer(train, val, hidden=hidden)
        m = as_percent(compute_metrics(test.y, mlp.proba(test.X) - 0.5))
        print(f"| {width} | {mlp.n_parameters():,} | {mlp.epochs} | {m['bal_acc']:.1f} | {m['roc_auc']:.1f} | "
              f"{time.perf_counter() - t0:.0f} |")


if __name__ == "__main__":
    main()
