"""examples/firmware: build with the strict flags, run on a TKC1 cells file, compare with the model.

The reference is the artifact's own self-test main in `--eval` mode (f64 logits for the same float32
inputs), so the test checks the example's file decoding, chunking, flag attribution and decision
against the model rather than a copy of its formula. Runs against the stand-in fixture always and
against the committed generated/travkan_lite.c (the Makefile default).
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "firmware"
FIXTURES = REPO / "tests" / "firmware_fixtures"
GENERATED = REPO / "generated"


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


cells_to_bin = _load("cells_to_bin", REPO / "scripts" / "cells_to_bin.py")

TARGETS = {
    "fixture:fwstub": ("fwstub", FIXTURES),
    "generated:travkan_lite": ("travkan_lite", GENERATED),
}


def _need_tools():
    for tool in ("make", "cc"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not installed")


def _target(tid: str) -> tuple[str, Path]:
    name, model_dir = TARGETS[tid]
    assert (model_dir / f"{name}.c").is_file(), f"{model_dir / name}.c is committed; re-export it (train/make_default.sh)"
    return name, model_dir


def make(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", "-C", str(EXAMPLE), *args], capture_output=True,
                          text=True, timeout=300)


def n_in_of(name: str, model_dir: Path) -> int:
    return cells_to_bin.header_n_in(model_dir / f"{name}.h")


def edge_cells(n_in: int, n: int = 70, seed: int = 3) -> np.ndarray:
    """n cells (> 2 chunks of 32): random rows plus a NaN row, an Inf row and a huge row."""
    X = np.random.default_rng(seed).normal(0.0, 2.0, size=(n, n_in)).astype(np.float32)
    X[5, n_in // 2] = np.nan
    X[40, 0] = np.inf
    X[41, :] = np.float32(1e30)
    return X


def reference(name: str, model_dir: Path, X: np.ndarray, tmp: Path) -> tuple[np.ndarray, np.ndarray]:
    """(p_traversable from f64 logits, flags) from the artifact's self-test main --eval."""
    exe = tmp / "ref"
    up = name.upper()
    subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", f"-D{up}_WITH_SELFTEST", f"-D{up}_SELFTEST_MAIN",
                    "-I", str(model_dir), str(model_dir / f"{name}.c"), "-lm", "-o", str(exe)], check=True)
    text = "\n".join(" ".join(f"{float(v):.9g}" for v in row) for row in X) + "\n"
    out = subprocess.run([str(exe), "--eval"], input=text, capture_output=True, text=True, check=True).stdout
    rows = np.array([[float(t) for t in line.split()] for line in out.strip().splitlines()])
    l0, l1, flags = rows[:, 0], rows[:, 1], rows[:, -1].astype(int)
    return 1.0 / (1.0 + np.exp(np.clip(l0 - l1, -700.0, 700.0))), flags


def parse_output(stdout: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    lines = stdout.strip().splitlines()
    assert lines[0] == "# cell p_traversable traversable flags"
    cells = [line.split() for line in lines[1:]]
    idx = np.array([int(c[0]) for c in cells])
    p = np.array([float(c[1]) for c in cells])
    trav = np.array([int(c[2]) for c in cells])
    flags = np.array([int(c[3], 16) for c in cells])
    return idx, p, trav, flags


def build(tmp_path: Path, name: str, model_dir: Path) -> Path:
    proc = make(f"BUILD={tmp_path / 'build'}", f"NAME={name}", f"MODEL_DIR={model_dir}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "-Werror" in proc.stdout and "-ffp-contract=off" in proc.stdout and "fast-math" not in proc.stdout
    return tmp_path / "build" / "classify_cells"


@pytest.mark.parametrize("tid", list(TARGETS))
def test_example_classifies_like_the_model(tmp_path, tid):
    _need_tools()
    name, model_dir = _target(tid)
    build(tmp_path, name, model_dir)
    X = edge_cells(n_in_of(name, model_dir))
    cells = tmp_path / "cells.bin"
    cells.write_bytes(cells_to_bin.encode_cells(X))
    proc = make("run", f"BUILD={tmp_path / 'build'}", f"NAME={name}", f"MODEL_DIR={model_dir}", f"CELLS={cells}")
    assert proc.returncode == 0, proc.stderr
    idx, p, trav, flags = parse_output(proc.stdout.split("\n", 1)[1])  # drop make's echo of the command
    assert list(idx) == list(range(len(X)))
    p_ref, flags_ref = reference(name, model_dir, X, tmp_path)
    nonfinite = (flags & 1) == 1
    assert nonfinite[5] and nonfinite[40] and trav[5] == 0 and trav[40] == 0  # no decision is a "no"
    assert list(flags) == list(flags_ref)
    ok = ~nonfinite
    np.testing.assert_allclose(p[ok], p_ref[ok], atol=1e-4)  # f32 path vs f64 logits: the f32 parity budget
    clear = ok & (np.abs(p_ref - 0.5) > 1e-4)
    assert (trav[clear] == (p_ref[clear] > 0.5)).all()
    assert f"{len(X)} cells" in proc.stderr


def test_example_default_build_links_generated_lite(tmp_path):
    """`make -C examples/firmware` with no overrides: the user's command."""
    _need_tools()
    _target("generated:travkan_lite")
    proc = make(f"BUILD={tmp_path}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "generated/travkan_lite.c" in proc.stdout


@pytest.mark.parametrize("case", ["missing", "magic", "n_in", "truncated", "reserved"])
def test_example_rejects_bad_cells_files(tmp_path, case):
    _need_tools()
    exe = build(tmp_path, "fwstub", FIXTURES)
    good = cells_to_bin.encode_cells(np.zeros((3, 4), np.float32))
    data = {
        "missing": None,
        "magic": b"XXXX" + good[4:],
        "n_in": cells_to_bin.encode_cells(np.zeros((3, 5), np.float32)),
        "truncated": good[:-4],
        "reserved": good[:12] + b"\x01\x00\x00\x00" + good[16:],
    }[case]
    path = tmp_path / "cells.bin"
    if data is not None:
        path.write_bytes(data)
    proc = subprocess.run([str(exe), str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and str(path) in proc.stderr
    assert proc.stdout == ""


def test_cells_roundtrip_and_cli(tmp_path):
    X = np.random.default_rng(0).normal(size=(9, 4)).astype(np.float32)
    X[2, 1] = np.nan
    np.testing.assert_array_equal(cells_to_bin.decode_cells(cells_to_bin.encode_cells(X)), X)
    with pytest.raises(ValueError):
        cells_to_bin.decode_cells(cells_to_bin.encode_cells(X)[:-1])
    from travkan_codegen.data.table import FeatureTable, save_table

    Xf = np.nan_to_num(X, nan=0.0)
    table = FeatureTable(Xf, np.zeros(9, np.int8), ["a", "b", "c", "d"], np.array(["f0"] * 4 + ["f1"] * 5),
                         np.arange(9, dtype=np.int32))
    save_table(table, tmp_path / "t.npz")
    out = tmp_path / "c.bin"
    script = str(REPO / "scripts" / "cells_to_bin.py")
    proc = subprocess.run([sys.executable, script, str(tmp_path / "t.npz"), str(out), "--frame", "f1", "--rows", "3",
                           "--header", str(FIXTURES / "fwstub.h")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(cells_to_bin.decode_cells(out.read_bytes()), Xf[4:7])
    bad_h = REPO / "tests" / "c" / "wide.h"
    bad = tmp_path / "never.bin"
    proc = subprocess.run([sys.executable, script, str(tmp_path / "t.npz"), str(bad), "--header", str(bad_h)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--header" in proc.stderr and "Traceback" not in proc.stderr
    assert not bad.exists()
