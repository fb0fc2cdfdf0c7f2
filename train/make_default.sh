#!/usr/bin/env bash
# Rebuilds the default model (train/default/model.pt + lite.json) and generated/ from simulated
# scans: 30 HDL-64E scans in sequence 00 (train/val 80/20) and 30 in 08 (test), seed 1, the
# default recipe of `train` (train/configs/travkan-coarse.toml; docs/training.md), the Lite chosen
# by `symbolic` on the validation scans. Takes about 3 CPU-minutes (4.5 minutes wall on the shared
# 2-core machine).
# The README's formula block is rewritten from the new lite.json (scripts/readme_formula.py).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
WORK=${WORK:-build/default-model}
mkdir -p "$WORK"
"$BIN/travkan-codegen" simulate --out "$WORK/scans" --scans 30 --sequences 00,08 --seed 1 --quiet
"$BIN/travkan-codegen" features --dataset semantickitti --root "$WORK/scans" --split kitti --out "$WORK/sim.npz" --jobs 2
"$BIN/travkan-codegen" train --train "$WORK/sim_train.npz" --val "$WORK/sim_val.npz" --out train/default/model.pt --quiet
"$BIN/travkan-codegen" symbolic --model train/default/model.pt --data "$WORK/sim_train.npz" --val "$WORK/sim_val.npz" \
    --test "$WORK/sim_test.npz" --out train/default/lite.json --jobs 2
"$BIN/travkan-codegen" export --target c --form lite --with-features --quiet
"$BIN/travkan-codegen" export --target c --form spline --quiet
"$BIN/travkan-codegen" export --target numpy --form lite --quiet
"$BIN/travkan-codegen" export --target numpy --form spline --quiet
"$BIN/travkan-codegen" export --target c --form lite --precision fixed --quiet
"$BIN/travkan-codegen" export --target numpy --form lite --precision fixed --quiet
"$BIN/python" scripts/readme_formula.py --write
