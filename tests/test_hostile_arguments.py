"""Arguments a careless user gives: one line (exit 2) before any work, never a usage block, a fork
bomb or a run that never ends. CLI cases run in a subprocess."""

from __future__ import annotations

import pytest
from _hostile import cli, refused, tree, write_model, write_scans, write_table

BIG = str(10**20)
CASES = {
    "simulate --scans 1e20": (["simulate", "--out", "s", "--scans", BIG], f"--scans {BIG}: must be in 1..100000"),
    "features --jobs 1e6": (["features", "--dataset", "semantickitti", "--root", "scans", "--out", "t2.npz", "--jobs",
                             "1000000"], "--jobs 1000000: must be in 1..256"),
    "symbolic --jobs 0": (["symbolic", "--model", "model.pt", "--data", "t.npz", "--out", "l.json", "--jobs", "0"],
                          "--jobs 0: must be in 1..256"),
    "map --jobs 1e6": (["map", "--dataset", "semantickitti", "--root", "scans", "--model", "model.pt", "--out", "m",
                        "--jobs", "1000000"], "--jobs 1000000: must be in 1..256"),
    "demo --scans 1e20": (["demo", "--out", "d", "--scans", BIG], f"--scans {BIG}: must be in 1..100000"),
    "demo --jobs 0": (["demo", "--out", "d", "--jobs", "0"], "--jobs 0: must be in 1..256"),
    "features, a grid of 6.4e9 cells": (["features", "--dataset", "semantickitti", "--root", "scans", "--out", "t2.npz",
                                         "--sectors", "100000000"], "--sectors 100000000: grid of 64 x 100000000 cells exceeds 1048576"),
    "map --backend c --r-max 1e39": (["map", "--dataset", "semantickitti", "--root", "scans", "--backend", "c", "--out",
                                      "m", "--r-max", "1e39"], "--r-max 1e+39: grid needs r_min < r_max <= 1048576 m"),
    "features --r-max nan": (["features", "--dataset", "semantickitti", "--root", "scans", "--out", "t2.npz", "--r-max",
                              "nan"], "--r-max nan: grid needs r_min < r_max <= 1048576 m"),
    "features --r-min -1": (["features", "--dataset", "semantickitti", "--root", "scans", "--out", "t2.npz", "--r-min",
                             "-1"], "--r-min -1.0: grid needs 0 <= r_min"),
    "features, rings narrower than 1 mm": (["features", "--dataset", "semantickitti", "--root", "scans", "--out", "t2.npz",
                                            "--rings", "50000", "--sectors", "16"],
                                           "--rings 50000: rings of (r_max - r_min) / rings = 0.00074 m are narrower"),
    "unknown verb": (["trian"], "invalid choice: 'trian'"),
    "unknown model family": (["train", "--train", "t.npz", "--val", "t.npz", "--out", "m.pt", "--model", "zzz"],
                             "argument --model: invalid choice: 'zzz'"),
    "not an integer": (["export", "--target", "c", "--selftest-vectors", "x"], "invalid int value: 'x'"),
    "missing argument": (["train", "--train", "t.npz"], "the following arguments are required"),
    "bench JSON without stats": (["report", "--bench-json", "bench.json", "--out", "r.md"],
                                 "--bench-json bench.json: benchmarks[0] is not a per-frame benchmark"),
    "bench JSON not a list": (["report", "--bench-json", "bench2.json", "--out", "r.md"],
                              "--bench-json bench2.json: not a pytest-benchmark JSON file"),
}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    folder = tmp_path_factory.mktemp("arguments")
    write_model(folder / "model.pt")
    write_table(folder / "t.npz")
    write_scans(folder / "scans", n=1)
    (folder / "bench.json").write_text('{"benchmarks": [{"group": "per-frame", "param": "c", "stats": {"median": "1"}}]}')
    (folder / "bench2.json").write_text('{"benchmarks": 5}')
    return folder


@pytest.mark.parametrize("case", sorted(CASES))
def test_out_of_range_number_is_one_line_before_the_work(work, case):
    argv, needle = CASES[case]
    before = tree(work)
    refused(cli(work, *argv, timeout=120), needle, work, before)
