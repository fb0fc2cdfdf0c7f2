"""All-or-nothing outputs: a bad output path is one line before the work, and a failing verb leaves
every target as it was (atomic.check_output and atomic.staged). CLI cases run in a subprocess."""

from __future__ import annotations

import fcntl
import os
import pty
import shutil
import struct
import subprocess
import sys
import termios

import pytest
from _hostile import (
    ERROR,
    cli,
    refused,
    tree,
    unwritable,
    write_model,
    write_model_and_lite,
    write_recipe,
    write_scans,
    write_table,
)

from travkan_codegen.data.features import feature_names


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("outputs")
    write_model_and_lite(folder)
    write_table(folder / "t.npz")
    write_recipe(folder / "r.toml")
    write_scans(folder / "scans")
    return folder


@pytest.fixture
def work(tmp_path, files):
    for name in ("model.pt", "lite.json", "t.npz", "r.toml"):
        shutil.copy(files / name, tmp_path / name)
    shutil.copytree(files / "scans", tmp_path / "scans")
    (tmp_path / "afile").write_text("not a folder")
    (tmp_path / "afolder").mkdir()
    (tmp_path / "afolder" / "keep.txt").write_text("the user's")
    return tmp_path


FEATURES = ["features", "--dataset", "semantickitti", "--root", "scans", "--quiet"]
TRAIN = ["train", "--train", "t.npz", "--val", "t.npz", "--config", "r.toml", "--quiet"]
EVALUATE = ["evaluate", "--test", "t.npz", "--models", "model.pt", "--quiet"]
EXPLAIN = ["explain", "--model", "model.pt", "--lite", "lite.json", "--data", "t.npz"]
EXPORT = ["export", "--target", "c", "--model", "model.pt", "--lite", "lite.json", "--quiet"]
CASES = {
    "features into a file's folder": (FEATURES + ["--out", "afile/t.npz"], "--out afile/t.npz: afile is a file"),
    "features split onto a folder": (FEATURES + ["--split", "kitti", "--out", "af.npz"], None),
    "train onto a folder": (TRAIN + ["--out", "afolder"], "--out afolder: is a folder"),
    "train, empty --out": (TRAIN + ["--out", ""], "--out '': an empty path"),
    "evaluate --json onto a folder": (EVALUATE + ["--json", "afolder"], "--json afolder: is a folder"),
    "evaluate --plots onto a file": (EVALUATE + ["--json", "m.json", "--md", "m.md", "--plots", "afile"],
                                     "--plots afile: exists and is not a folder"),
    "evaluate, one path twice": (EVALUATE + ["--json", "m.txt", "--md", "m.txt"], "same path"),
    "explain onto a file": (EXPLAIN + ["--out", "afile"], "--out afile: exists and is not a folder"),
    "explain onto a user's folder": (EXPLAIN + ["--out", "afolder"], "not an explain folder"),
    "export onto a file": (EXPORT + ["--out", "afile"], "--out afile: exists and is not a folder"),
    "export, empty --name": (EXPORT + ["--out", "g", "--name", ""], "--name ''"),
    "export, empty --out": (EXPORT + ["--out", ""], "--out ''"),
    "symbolic --budget inf": (["symbolic", "--model", "model.pt", "--data", "t.npz", "--out", "l.json", "--budget", "inf"],
                              "--budget inf"),
    "simulate into a user's folder": (["simulate", "--out", "afolder", "--scans", "1", "--quiet"],
                                      "not an earlier simulate output"),
    "demo with a bad recipe": (["demo", "--out", "d", "--config", "afile"], "--config afile"),
    "demo with no scans": (["demo", "--out", "d", "--scans", "0"], "--scans 0"),
    "demo onto a file": (["demo", "--out", "afile"], "--out afile"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_output_is_one_line_and_nothing_is_written(work, case):
    argv, needle = CASES[case]
    if case == "features split onto a folder":
        (work / "af_val.npz").mkdir()
        needle = "--out af_val.npz: is a folder"
    before = tree(work)
    refused(cli(work, *argv), needle, work, before)


@pytest.mark.parametrize("argv", [FEATURES + ["--out", "{}/x/t.npz"], TRAIN + ["--out", "{}/m.pt"],
                                  EXPORT + ["--out", "{}/gen"]], ids=["features", "train", "export"])
def test_a_folder_that_cannot_be_written_is_one_line_before_the_work(work, argv):
    blocked = unwritable(work)
    argv = [a.format(blocked) for a in argv]
    before = tree(work)
    refused(cli(work, *argv), "cannot write in", work, before)


@pytest.mark.parametrize("blocker", ["tk.h", "travkan_features.c"])
def test_export_writes_all_its_files_or_none(work, blocker):
    """A folder where one output file should go: refused before any file is moved into place."""
    write_model(work / "real.pt", names=feature_names(), hidden=2)  # the C extractor knows these columns
    (work / "gen" / blocker).mkdir(parents=True)
    before = tree(work)
    r = cli(work, "export", "--target", "c", "--form", "spline", "--model", "real.pt", "--name", "tk",
            "--with-features", "--out", "gen")
    refused(r, f"gen/{blocker}: is a folder, not replaced", work, before)


def test_symlinked_outputs_are_not_written_through(work):
    outside = work / "outside.txt"
    outside.write_text("precious")
    (work / "m.pt").symlink_to(outside)
    (work / "gen").mkdir()
    (work / "gen" / "travkan_lite.c").symlink_to(outside)
    before = tree(work)
    refused(cli(work, *TRAIN, "--out", "m.pt"), "--out m.pt: is a symbolic link", work, before)
    refused(cli(work, *EXPORT, "--out", "gen"), "gen/travkan_lite.c: is a symbolic link", work, before)
    assert outside.read_text() == "precious"


def test_simulate_replaces_its_own_earlier_output_as_a_whole(work):
    r = cli(work, "simulate", "--out", "sim", "--scans", "2", "--quiet")
    assert r.rc == 0, r.err
    r = cli(work, "simulate", "--out", "sim", "--scans", "1", "--seed", "3")
    assert r.rc == 0 and "replacing the earlier simulation" in r.out, r.out + r.err
    assert sorted(p.name for p in (work / "sim" / "sequences" / "00" / "velodyne").iterdir()) == ["000000.bin"]
    assert '"scans_per_sequence": 1' in (work / "sim" / "simulation.json").read_text()
    assert not [p for p in work.iterdir() if p.name.startswith(".")]  # no temporaries left


def test_evaluate_writes_json_md_and_plots_together(work):
    r = cli(work, *EVALUATE, "--json", "out/m.json", "--md", "out/m.md", "--plots", "afolder")
    assert r.rc == 0, r.err
    assert sorted(p.name for p in (work / "out").iterdir()) == ["m.json", "m.md"]
    assert sorted(p.name for p in (work / "afolder").iterdir()) == ["keep.txt", "pr.png", "roc.png"]


def _broken_scans(folder):
    """Three scans whose third has a truncated label file: the failure comes after the bar started."""
    write_scans(folder, n=3)
    labels = folder / "sequences" / "00" / "labels" / "000002.label"
    labels.write_bytes(labels.read_bytes()[:-8])
    return folder


@pytest.mark.parametrize("verb", ["features", "map"])
def test_a_verb_failing_after_its_progress_started_prints_only_the_error(work, verb):
    _broken_scans(work / "scans2")
    out = {"features": "t2.npz", "map": "maps"}[verb]
    before = tree(work)
    r = cli(work, verb, "--dataset", "semantickitti", "--root", "scans2", "--out", out)
    refused(r, "000002.label", work, before)


def _visible_lines(raw: bytes) -> list[str]:
    """What a terminal shows: per line, the text after the last carriage return."""
    text = raw.decode(errors="replace").replace("\r\n", "\n")
    return [line.split("\r")[-1] for line in text.split("\n") if line.split("\r")[-1].strip()]


def _on_a_terminal(folder, *argv) -> tuple[int, bytes]:
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a bar needs a width
    proc = subprocess.Popen([sys.executable, "-m", "travkan_codegen", *argv], cwd=folder, stdin=subprocess.DEVNULL,
                            stdout=slave, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return proc.wait(timeout=300), b"".join(chunks)


def test_a_failing_verb_on_a_terminal_clears_its_bar(work):
    """On a terminal features draws its bar; when the third scan fails, the error is all that is left."""
    _broken_scans(work / "scans2")
    rc, raw = _on_a_terminal(work, "features", "--dataset", "semantickitti", "--root", "scans2", "--out", "t2.npz")
    lines = _visible_lines(raw)
    assert b"features:" in raw, "no progress bar was drawn"
    assert rc == 2 and len(lines) == 1 and lines[0].startswith(ERROR) and "000002.label" in lines[0], lines
    assert not (work / "t2.npz").exists()
