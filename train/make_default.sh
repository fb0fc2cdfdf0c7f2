#!/usr/bin/env bash
# Rebuilds the default model (train/default/model.pt + lite.json) and generated/ from simulated
# scans: 30 HDL-64E scans in sequence 00 (train/val 80/20) and 30 in 08 (test), seed 1, the
# paper's protocol (train/configs/travkan.toml). Takes about 10 CPU-minutes on one core.
# The README's formula block is rewritten from the new lite.json (scripts/readme_formula.py).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-.venv/bin}
WORK=${WORK:-build/default-model}
mkdir -p "$WORK"
"$BIN/travkan-codegen" simulate --out "$WORK/scans" --scans 30 --sequences 00,08 --seed 1 --quiet
"$BIN/travkan-codegen" features --dataset semantickitti --root "$WORK/scans" --split kitti --out "$WORK/sim.npz" --jobs 2
"$BIN/travkan-codegen" train --train "$WORK/sim_train.npz" --val "$WORK/sim_val.npz" --out train/default/model.pt \
    --config train/configs/travkan.toml --quiet
"$BIN/travkan-codegen" symbolic --model train/default/model.pt --data "$WORK/sim_train.npz" --val "$WORK/sim_val.npz" \
    --test "$WORK/sim_test.npz" --out train/default/lite.json --jobs 2
"$BIN/travkan-codegen" export --target c --form lite --with-features --quiet
"$BIN/travkan-codegen" export --target c --form spline --quiet
"$BIN/travkan-codegen" export --target numpy --form lite --quiet
"$BIN/travkan-codegen" export --target numpy --form spline --quiet
"$BIN/python" scripts/readme_formula.py --write
