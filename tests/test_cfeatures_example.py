"""examples/firmware/scan_map.c: a real .bin scan -> generated features + model -> traversability map."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.readers import semantickitti

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "firmware"


@pytest.fixture(scope="module")
def scan_map(kitti_root, tmp_path_factory):
    """Emit a seeded TravKAN (model emitter) and the features (normalised on frame 0) and build
    the example with its Makefile's `scan` target, strict flags."""
    if shutil.which("make") is None or shutil.which("cc") is None:
        pytest.skip("make / cc not installed")
    import torch

    from travkan_codegen.emit.c import emit_c
    from travkan_codegen.emit.features import emit_features
    from travkan_codegen.ir.lowering import ir_from_model
    from travkan_codegen.model.kan import TravKAN

    out = tmp_path_factory.mktemp("scanmap")
    _, X = F.compute_features(semantickitti.read(kitti_root / "sequences" / "00" / "velodyne" / "000000.bin"))
    model = TravKAN(F.feature_names(), hidden=6, grid_size=5, seed=1)
    model.set_normalization(torch.from_numpy(X.astype(np.float32)))
    ir = ir_from_model(model)
    for fname, text in emit_c(ir, "tkm").items():
        (out / fname).write_text(text)
    emit_features(out, "travkan", None, None, ir, ood="decide")  # untrained: its grid spans few cells
    r = subprocess.run(["make", "-s", "-C", str(EXAMPLE), "scan", f"MODEL_DIR={out}", "NAME=tkm", f"BUILD={out / 'build'}"],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    return out / "build" / "scan_map", ir


def run(exe: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("frame", [1])
def test_cfeatures_example_scan_map(scan_map, kitti_root, tmp_path, frame):
    from travkan_codegen.ir.reference import forward

    exe, ir = scan_map
    path = kitti_root / "sequences" / "00" / "velodyne" / f"{frame:06d}.bin"
    pgm = tmp_path / "map.pgm"
    r = run(exe, str(path), str(pgm))
    assert r.returncode == 0, r.stderr
    rows = r.stdout.splitlines()
    assert len(rows) == 64 and all(len(row) == 128 for row in rows)
    m = re.search(r"(\d+) points, 0 non-finite, \d+ outside, (\d+) valid cells, (\d+) traversable", r.stderr)
    assert m, r.stderr
    ids, X = F.compute_features(semantickitti.read(path))
    logits, _ = forward(ir, X.astype(np.float32))
    margin = logits[:, 1] - logits[:, 0]
    assert int(m.group(2)) == ids.size == sum(row.count(".") + row.count("#") for row in rows)
    n_trav = int(m.group(3))
    assert n_trav == r.stdout.count(".")
    ties = int((np.abs(margin) < 1e-3).sum())
    assert abs(n_trav - int((margin > 0).sum())) <= ties
    data = pgm.read_bytes()
    assert data.startswith(b"P5\n801 801\n255\n") and len(data) == 15 + 801 * 801
    img = np.frombuffer(data[15:], dtype=np.uint8)
    assert set(np.unique(img)) <= {0, 96, 255} and (img == 255).any()


def test_cfeatures_example_bad_input(scan_map, tmp_path):
    exe, _ = scan_map
    r = run(exe, str(tmp_path / "missing.bin"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "cannot open" in r.stderr
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\0" * 18)
    r = run(exe, str(bad))
    assert r.returncode == 2 and "not a positive multiple" in r.stderr
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    assert run(exe, str(empty)).returncode == 2
    nan = tmp_path / "nan.bin"
    np.full((100, 4), np.nan, dtype="<f4").tofile(nan)
    r = run(exe, str(nan))
    assert r.returncode == 0 and "100 non-finite" in r.stderr and "0 valid cells" in r.stderr
    assert run(exe).returncode == 2
