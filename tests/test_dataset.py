"""Dataset build and the ``features`` command: tables, splits, the process pool, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.cli import main
from travkan_codegen.data.dataset import BuildSettings, scan_table
from travkan_codegen.data.readers import read_scan
from travkan_codegen.data.table import load_table


def synthetic_scan(rng: np.random.Generator, n_fields: int = 4, n: int = 6000) -> tuple[np.ndarray, np.ndarray]:
    """A small scene: road (40) inside 15 m, vegetation (70) rising beyond; float32 records + labels."""
    rho = rng.uniform(3.5, 30.0, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    road = rho < 15.0
    z = np.where(road, -1.73 + rng.normal(0, 0.02, n), -1.73 + rng.uniform(0, 2.0, n))
    rem = np.where(road, 0.2, 0.5) + rng.uniform(0, 0.1, n)
    cols = [rho * np.cos(phi), rho * np.sin(phi), z, rem] + ([rem * 100 + 5 * rng.normal(size=n)] if n_fields == 5 else [])
    labels = np.where(road, 40, 70).astype(np.uint32) | (np.uint32(7) << 16)  # instance bits must be masked off
    return np.stack(cols, axis=1).astype(np.float32), labels


def write_root(root: Path, frames: dict[str, int], n_fields: int = 4, labels: bool = True, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    for seq, count in frames.items():
        (root / "sequences" / seq / "velodyne").mkdir(parents=True, exist_ok=True)
        if labels:
            (root / "sequences" / seq / "labels").mkdir(parents=True, exist_ok=True)
        for i in range(count):
            pts, lab = synthetic_scan(rng, n_fields)
            pts.tofile(root / "sequences" / seq / "velodyne" / f"{i:06d}.bin")
            if labels:
                lab.tofile(root / "sequences" / seq / "labels" / f"{i:06d}.label")
    return root


def features(*args: str) -> int:
    return main(["features", "--quiet", *args])


def test_scan_table_kitti_frame0(kitti_root):
    seq = kitti_root / "sequences" / "00"
    scan = read_scan("semantickitti", seq / "velodyne" / "000000.bin", seq / "labels" / "000000.label")
    table = scan_table(scan, BuildSettings())
    assert 3000 <= len(table) <= 3800 and table.n_features == 29
    assert table.X.dtype == np.float32 and np.isfinite(table.X).all()
    assert set(table.y.tolist()) == {0, 1}
    assert (table.frame_id == scan.frame_id).all() and table.cell_id.dtype == np.int32


def test_cli_on_kitti_frames(kitti_root, tmp_path, capsys):
    out = tmp_path / "kitti.npz"
    assert main(["features", "--dataset", "semantickitti", "--root", str(kitti_root), "--out", str(out)]) == 0
    table = load_table(out)
    assert sorted(set(table.frame_id.tolist())) == ["00/000000", "00/000001", "00/000002"]
    assert 9000 <= len(table) <= 11400 and table.feature_names[0] == "linearity"
    assert "kitti.npz" in capsys.readouterr().out


def test_jobs_do_not_change_the_table(tmp_path):
    root = write_root(tmp_path / "root", {"00": 3, "01": 2})
    one, two = tmp_path / "one.npz", tmp_path / "two.npz"
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", str(one)) == 0
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", str(two), "--jobs", "2") == 0
    a, b = load_table(one), load_table(two)
    assert np.array_equal(a.X, b.X) and np.array_equal(a.y, b.y) and np.array_equal(a.frame_id, b.frame_id)
    assert set(a.y.tolist()) == {0, 1} and a.frame_id[0] == "00/000000" and a.frame_id[-1] == "01/000001"


def test_kitti_split(tmp_path):
    root = write_root(tmp_path / "root", {"00": 4, "01": 1, "08": 2})
    out = tmp_path / "k.npz"
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", str(out), "--split", "kitti") == 0
    parts = {p: load_table(tmp_path / f"k_{p}.npz") for p in ("train", "val", "test")}
    frames = {p: set(t.frame_id.tolist()) for p, t in parts.items()}
    assert frames["test"] == {"08/000000", "08/000001"}
    assert len(frames["val"]) == 1 and len(frames["train"]) == 4  # round(0.2 * 5) scans
    assert not frames["train"] & frames["val"] and not out.exists()
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", str(out), "--split", "kitti") == 0
    assert set(load_table(tmp_path / "k_val.npz").frame_id.tolist()) == frames["val"]  # seeded


def test_eastpark_split_with_reflectivity(tmp_path, capsys):
    root = write_root(tmp_path / "root", {s: 1 for s in ("00", "01", "02", "03", "04", "05", "06")}, n_fields=5)
    out = tmp_path / "e.npz"
    assert features("--dataset", "kitti5", "--root", str(root), "--out", str(out), "--split", "eastpark", "--features", "full") == 0
    parts = {p: load_table(tmp_path / f"e_{p}.npz") for p in ("train", "val", "test")}
    assert {p: sorted({f[:2] for f in t.frame_id.tolist()}) for p, t in parts.items()} == {
        "train": ["00", "03"], "val": ["01", "04"], "test": ["02", "05"]}  # fmt: skip
    train = parts["train"]
    assert train.n_features == 36 and train.feature_names[29] == "refl_min"
    assert train.scales == {"rem": 1.0, "refl": 255.0}  # kitti5: KITTI remission, Ouster-like 0..255 reflectivity
    refl_min, refl_max = train.X[:, 29], train.X[:, 30]
    assert 0.0 <= refl_min.min() and refl_max.max() <= 1.0 and refl_max.max() > 0.1  # 0..255 / 255
    assert "06/000000" in capsys.readouterr().err


def test_unlabelled_scans_need_the_flag(tmp_path, capsys):
    root = write_root(tmp_path / "root", {"00": 1}, labels=False)
    out = tmp_path / "u.npz"
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", str(out)) == 2
    err = capsys.readouterr().err
    assert "--unlabelled" in err and err.count("\n") == 1 and not out.exists()
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", str(out), "--unlabelled") == 0
    table = load_table(out)
    assert len(table) > 100 and (table.y == 0).all()


def test_scan_without_valid_cell_gives_an_empty_table(tmp_path, capsys):
    root = tmp_path / "root"
    (root / "sequences" / "00" / "velodyne").mkdir(parents=True)
    (root / "sequences" / "00" / "labels").mkdir(parents=True)
    np.array([[1.0, 1.0, -1.7, 0.5]] * 50, dtype=np.float32).tofile(root / "sequences" / "00" / "velodyne" / "000000.bin")
    np.full(50, 40, dtype=np.uint32).tofile(root / "sequences" / "00" / "labels" / "000000.label")
    out = tmp_path / "empty.npz"
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", str(out)) == 0
    assert "no valid cell" in capsys.readouterr().err
    table = load_table(out, min_rows=0)
    assert len(table) == 0 and table.n_features == 29


def _bad_truncated(root: Path) -> None:
    f = root / "sequences" / "00" / "velodyne" / "000001.bin"
    f.write_bytes(f.read_bytes()[:-6])


def _bad_labels(root: Path) -> None:
    f = root / "sequences" / "00" / "labels" / "000000.label"
    f.write_bytes(f.read_bytes()[:-8])


@pytest.mark.parametrize(
    "args, damage, needle",
    [
        (["--root", "{tmp}/nowhere"], None, "--root"),
        (["--out", "{tmp}/t.csv"], None, "--out"),
        (["--features", "full"], None, "reflectivity"),
        (["--jobs", "0"], None, "--jobs"),
        (["--sequences", "00,,01"], None, "--sequences"),
        (["--sequences", "07"], None, "07"),
        (["--rings", "0"], None, "--rings"),
        ([], _bad_truncated, "000001.bin"),
        (["--jobs", "2"], _bad_truncated, "000001.bin"),
        ([], _bad_labels, "000000.label"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, damage, needle):
    root = write_root(tmp_path / "root", {"00": 3})
    if damage is not None:
        damage(root)
    out = tmp_path / "out" / "t.npz"
    argv = ["--dataset", "semantickitti", "--root", str(root), "--out", str(out)]
    argv += [a.format(tmp=tmp_path) for a in args]
    assert features(*argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("travkan-codegen: error:") and err.count("\n") == 1 and needle in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
