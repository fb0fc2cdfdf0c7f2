"""``travkan-codegen report``: write RESULTS.md from fresh runs of every stage (never by hand).

The RESULTS.md builder is imported when the verb runs: it pulls in every stage (sympy, scipy,
xgboost, scikit-learn), seconds of start-up that ``--help`` does without.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ..atomic import check_output, write_text_atomic
from ..errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="train, evaluate, time and ablate everything, then write RESULTS.md",
                       description="Simulate scans, train TravKAN and the baselines, fit TravKAN-Lite, evaluate on "
                       "simulated and real scans, time every model per frame, run the ablations, and write one "
                       "Markdown report.")
    p.add_argument("--out", default="RESULTS.md", help="output Markdown (default RESULTS.md)")
    p.add_argument("--quick", action="store_true", help="tiny data and recipes: a smoke test (minutes -> seconds)")
    p.add_argument("--bench-json", help="pytest-benchmark JSON of tests/bench (per-frame group) to include")
    p.add_argument("--firmware-json", help="JSON of scripts/firmware_check.sh --only cortex-m --json (the per-board "
                   "table) to include")
    p.add_argument("--data", help="real-scan folder (default ../shared/data or $TRAVKAN_SHARED_DATA)")
    p.add_argument("--seed", type=int, default=0, help="simulator and sampling seed (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def default_data_dir() -> Path:
    repo = Path(__file__).resolve().parents[2]
    return Path(os.environ.get("TRAVKAN_SHARED_DATA", repo.parent / "shared" / "data"))


def run(args: argparse.Namespace) -> int:
    from ..evaluation.firmware import FIRMWARE_CHECK, read_firmware_json
    from ..evaluation.results import Provenance, ResultsPlan, quick_plan, read_bench, results_document, stderr_progress

    check_output(args.out, "--out")
    if args.bench_json:
        read_bench(args.bench_json)  # a bad file fails before minutes of training
    if args.firmware_json:
        read_firmware_json(args.firmware_json)
    data = Path(args.data) if args.data else default_data_dir()
    if args.data and not data.is_dir():
        raise InputError(f"--data {data}: no such folder")
    plan = quick_plan(args.seed) if args.quick else ResultsPlan(quick=False, seed=args.seed)
    made_by = "travkan-codegen report --out RESULTS.md" + (" --quick" if args.quick else "")
    provenance = Provenance(made_by, "run `make bench` with `--benchmark-json=bench.json`, then "
                            "`travkan-codegen report --bench-json bench.json`",
                            f"run `{FIRMWARE_CHECK} fw.json`, then `travkan-codegen report --firmware-json fw.json`")
    text = results_document(plan, data if data.is_dir() else None, args.bench_json, stderr_progress(args.quiet),
                            provenance, args.firmware_json)
    write_text_atomic(args.out, text)
    if not args.quiet:
        print(f"wrote {args.out}")
    return 0
