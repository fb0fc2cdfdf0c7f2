"""examples/firmware/cortex-m: the exported extractor + Lite built bare metal for the three QEMU MPS2
boards with its Makefile and its CMake project (the arm-none-eabi toolchain file), and run under
qemu-system-arm, where its counts must be the host's (the same C through cffi)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.verify.feature_parity import build

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "firmware" / "cortex-m"
GENERATED = REPO / "generated"
BOARDS = ("an386", "an500", "an385")

pytestmark = pytest.mark.firmware


def need(*tools: str) -> None:
    for tool in tools:
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not installed (scripts/firmware_check.sh --install)")


def small_scan(path: Path) -> Path:
    """2,000 points on a ground ring: enough for a build (the embedded scan is any .bin)."""
    rng = np.random.default_rng(0)
    r, a = rng.uniform(4.0, 30.0, 2000), rng.uniform(-np.pi, np.pi, 2000)
    pts = np.stack([r * np.cos(a), r * np.sin(a), -1.73 + 0.02 * rng.standard_normal(2000), rng.uniform(0, 1, 2000)], 1)
    pts.astype("<f4").tofile(path)
    return path


def make(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "--no-print-directory", "-C", str(EXAMPLE), *args], capture_output=True, text=True,
                          timeout=600)


def test_makefile_builds_every_board(tmp_path):
    need("make", "arm-none-eabi-gcc")
    scan = small_scan(tmp_path / "scan.bin")
    for board in BOARDS:
        proc = make(f"BOARD={board}", f"BUILD={tmp_path / board}", f"SCAN={scan}")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "-Werror" in proc.stdout and "-ffp-contract=off" in proc.stdout and "fast-math" not in proc.stdout
        assert (tmp_path / board / "travkan.elf").is_file()
    proc = make("BOARD=m0", f"BUILD={tmp_path / 'm0'}", f"SCAN={scan}")
    assert proc.returncode != 0 and "choose an386, an500 or an385" in proc.stdout + proc.stderr


def test_cmake_project_builds_with_the_toolchain_file(tmp_path):
    need("cmake", "arm-none-eabi-gcc")
    scan = small_scan(tmp_path / "scan.bin")
    out = tmp_path / "build"
    proc = subprocess.run(["cmake", "-S", str(EXAMPLE), "-B", str(out), f"-DCMAKE_TOOLCHAIN_FILE={EXAMPLE / 'arm-none-eabi.cmake'}",
                           "-DBOARD=an385", f"-DSCAN={scan}"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    proc = subprocess.run(["cmake", "--build", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (out / "travkan.elf").is_file()
    proc = subprocess.run(["cmake", "-S", str(EXAMPLE), "-B", str(tmp_path / "bad"),
                           f"-DCMAKE_TOOLCHAIN_FILE={EXAMPLE / 'arm-none-eabi.cmake'}", "-DBOARD=an999", f"-DSCAN={scan}"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "choose an386, an500 or an385" in proc.stdout + proc.stderr


@pytest.mark.parametrize("board", BOARDS)
def test_image_on_qemu_counts_like_the_host(tmp_path, kitti_root, board):
    """The board prints the counts of the same frame through the same C on the host."""
    need("make", "arm-none-eabi-gcc", "qemu-system-arm")
    scan = kitti_root / "sequences" / "00" / "velodyne" / "000000.bin"
    proc = make("run", f"BOARD={board}", f"BUILD={tmp_path}", f"SCAN={scan}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    text = proc.stdout + proc.stderr
    m = re.search(r"travkan: (\d+) points, (\d+) skipped, (\d+) valid cells \((\d+) outside the model's domain: "
                  r"unknown\), (\d+) traversable; rc (\d+)", text)
    assert m, text
    sources = {f"travkan_lite{ext}": (GENERATED / f"travkan_lite{ext}").read_text() for ext in (".c", ".h")}
    c = build("travkan", PolarGrid(), F.DEFAULT_FEATURE_SET, model_sources=sources, model_functions=("travkan_lite_f32_batch",))
    raw = np.fromfile(scan, dtype="<f4").reshape(-1, 4)
    rc, prob, valid, st = c.classify(raw, "travkan_lite_f32_batch")
    threshold = float(re.search(r"#define TRAVKAN_LITE_THRESHOLD (\S+)f", sources["travkan_lite.h"]).group(1))
    p_go = np.float32(1.0 / (1.0 + np.exp(-threshold)))
    assert [int(v) for v in m.groups()] == [raw.shape[0], 0, st["n_valid_cells"], st["n_out_of_domain"],
                                            int((valid & (prob > p_go)).sum()), rc]
    assert re.search(r"travkan: frame \d+ core cycles", text)
    assert len([ln for ln in text.splitlines() if re.fullmatch(r"[.# ]{64}", ln)]) == 16  # the map
