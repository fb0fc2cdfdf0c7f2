"""Readers: real scans from ../shared/data, and every kind of malformed input written in tmp_path."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.data.readers import DATASETS, iter_scans, list_scan_files, read_scan, read_scan_file
from travkan_codegen.errors import InputError

HAVE_OUSTER = importlib.util.find_spec("ouster") is not None and importlib.util.find_spec("ouster.sdk") is not None
NUSC_SCAN = "samples/LIDAR_TOP/n015-2018-08-02-17-16-37+0800__LIDAR_TOP__1533201470948018.pcd.bin"
NUSC_LABEL = "lidarseg/v1.0-trainval/5f6c1e0a0c3b444b97e78d2aa3fa34d2_lidarseg.bin"


def write_kitti(root: Path, seq: str, frame: str, points: np.ndarray, labels: np.ndarray | None) -> Path:
    velodyne = root / "sequences" / seq / "velodyne"
    velodyne.mkdir(parents=True, exist_ok=True)
    path = velodyne / f"{frame}.bin"
    points.astype("<f4").tofile(path)
    if labels is not None:
        (velodyne.parent / "labels").mkdir(exist_ok=True)
        labels.astype("<u4").tofile(velodyne.parent / "labels" / f"{frame}.label")
    return path


def some_points(n: int, k: int = 4, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-20, 20, size=(n, k)).astype(np.float32)


# --- real data -------------------------------------------------------------------------------


def test_readers_kitti_frame0(kitti_root: Path) -> None:
    files = list_scan_files("semantickitti", kitti_root, ["00"])
    assert [f.frame_id for f in files] == ["00/000000", "00/000001", "00/000002"]
    scan = read_scan_file(files[0])[0]
    assert scan.n_points == 124_668
    assert scan.xyz.dtype == np.float64 and scan.remission.dtype == np.float64
    assert scan.reflectivity is None and scan.dropped_nonfinite == 0
    assert scan.labels is not None and scan.labels.dtype == np.uint32
    assert scan.labels.max() <= 0xFFFF  # instance bits masked off
    classes = set(np.unique(scan.labels).tolist())
    assert {40, 44, 48, 50, 70, 10} <= classes
    # README: road 27.5 %, sidewalk 21.1 % of frame 0
    assert np.mean(scan.labels == 40) == pytest.approx(0.275, abs=0.005)
    assert np.mean(scan.labels == 48) == pytest.approx(0.211, abs=0.005)
    assert 0.0 <= scan.remission.min() and scan.remission.max() <= 1.0
    # the sensor sits about 1.73 m above the road
    assert np.median(scan.xyz[scan.labels == 40, 2]) == pytest.approx(-1.73, abs=0.15)


def test_readers_iter_scans_all_sequences(kitti_root: Path) -> None:
    scans = list(iter_scans("semantickitti", kitti_root))
    assert [s.n_points for s in scans] == [124_668, 124_605, 124_478]


def test_readers_nuscenes_fixture(shared_data: Path) -> None:
    root = shared_data / "nuscenes-fixture"
    scan = read_scan("nuscenes", root / NUSC_SCAN, root / NUSC_LABEL)
    assert scan.n_points == 40
    assert scan.label_scheme == "nuscenes"
    assert scan.labels is not None and scan.labels.max() <= 31
    assert 24 in scan.labels  # driveable_surface
    assert scan.remission.max() > 1.0  # intensity on the 0..255 scale
    listed = list_scan_files("nuscenes", root)
    assert len(listed) == 1 and listed[0].path.name.endswith(".pcd.bin")


def test_readers_nuscenes_sidecar_labels(tmp_path: Path) -> None:
    lidar = tmp_path / "samples" / "LIDAR_TOP"
    lidar.mkdir(parents=True)
    some_points(10, 5).tofile(lidar / "a.pcd.bin")
    seg = tmp_path / "lidarseg" / "v1.0-mini"
    seg.mkdir(parents=True)
    np.arange(10, dtype=np.uint8).tofile(seg / "a_lidarseg.bin")
    (item,) = list_scan_files("nuscenes", tmp_path)
    scan = read_scan_file(item)[0]
    np.testing.assert_array_equal(scan.labels, np.arange(10))


OUSTER = [
    ("OS-1-128_v2.3.0_1024x10_lb_n3.pcap", 3, 128, "NEAR_IR"),
    ("OS-2-128-U1_v2.3.0_1024x10.pcap", 1, 128, "SIGNAL"),
    ("OS-1-32-G_v2.1.1_1024x10.pcap", 1, 32, "SIGNAL"),
]


@pytest.mark.skipif(not HAVE_OUSTER, reason="ouster-sdk not installed (optional extra [ouster])")
def test_readers_ouster_pcaps(shared_data: Path) -> None:
    root = shared_data / "ouster"
    if not root.is_dir():
        pytest.skip(f"Ouster recordings not available under {root}")
    files = list_scan_files("ouster", root)
    by_name = {f.path.name: f for f in files}
    for name, n_scans, beams, remission_field in OUSTER:
        scans = read_scan_file(by_name[name])
        assert len(scans) == n_scans
        for scan in scans:
            assert 0.6 * beams * 1024 < scan.n_points <= beams * 1024
            assert scan.reflectivity is not None and scan.reflectivity.max() <= 255
            assert scan.meta["remission_field"] == remission_field
            assert np.linalg.norm(scan.xyz, axis=1).min() > 0.1  # zero-range returns are gone
            assert scan.labels is None
    assert len({s.frame_id for f in files for s in read_scan_file(f)}) == 5


@pytest.mark.skipif(not HAVE_OUSTER, reason="ouster-sdk not installed (optional extra [ouster])")
def test_readers_ouster_pcap_without_json(shared_data: Path, tmp_path: Path) -> None:
    pcap = shared_data / "ouster" / "OS-1-32-G_v2.1.1_1024x10.pcap"
    if not pcap.is_file():
        pytest.skip(f"{pcap} absent")
    lone = tmp_path / pcap.name
    lone.write_bytes(pcap.read_bytes())
    with pytest.raises(InputError, match=f"{lone}.*no sensor metadata json"):
        read_scan("ouster", lone)
    with pytest.raises(InputError, match="no sensor metadata json"):
        list_scan_files("ouster", tmp_path)


@pytest.mark.skipif(not HAVE_OUSTER, reason="ouster-sdk not installed (optional extra [ouster])")
def test_readers_ouster_corrupt_pcap(shared_data: Path, tmp_path: Path) -> None:
    meta = shared_data / "ouster" / "OS-1-32-G_v2.1.1_1024x10.json"
    if not meta.is_file():
        pytest.skip(f"{meta} absent")
    pcap = tmp_path / "broken.pcap"
    pcap.write_bytes(b"not a pcap at all")
    with pytest.raises(InputError, match="broken.pcap"):
        read_scan("ouster", pcap, meta)


def test_readers_ouster_missing_sdk_message(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import builtins

    real_import = builtins.__import__

    def no_ouster(name, *args, **kwargs):
        if name.startswith("ouster"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    pcap, meta = tmp_path / "x.pcap", tmp_path / "x.json"
    pcap.write_bytes(b"\0")
    meta.write_text("{}")
    monkeypatch.setattr(builtins, "__import__", no_ouster)
    with pytest.raises(InputError, match=r"install travkan-codegen\[ouster\]"):
        read_scan("ouster", pcap)


# --- synthetic round trips -------------------------------------------------------------------


def test_readers_kitti5_round_trip(tmp_path: Path) -> None:
    pts = some_points(50, 5)
    labels = (np.arange(50, dtype=np.uint32) % 3 + 40) | (7 << 16)
    write_kitti(tmp_path, "02", "000000", pts, labels)
    (scan,) = iter_scans("kitti5", tmp_path, ["02"])
    np.testing.assert_array_equal(scan.xyz, pts[:, :3].astype(np.float64))
    np.testing.assert_array_equal(scan.reflectivity, pts[:, 4].astype(np.float64))
    np.testing.assert_array_equal(scan.labels, labels & 0xFFFF)
    assert scan.frame_id == "02/000000"


def test_readers_test_split_without_labels(tmp_path: Path) -> None:
    write_kitti(tmp_path, "11", "000000", some_points(20), None)
    (scan,) = iter_scans("semantickitti", tmp_path)
    assert scan.labels is None and scan.n_points == 20


def test_readers_nonfinite_points_dropped_and_counted(tmp_path: Path) -> None:
    pts = some_points(30)
    pts[3, 0] = np.nan
    pts[7, 2] = np.inf
    pts[9, 3] = -np.inf  # a non-finite remission drops the point too
    labels = np.arange(30, dtype=np.uint32)
    path = write_kitti(tmp_path, "00", "000000", pts, labels)
    scan = read_scan("semantickitti", path, path.parents[1] / "labels" / "000000.label")
    assert scan.n_points == 27 and scan.dropped_nonfinite == 3
    assert np.isfinite(scan.xyz).all() and np.isfinite(scan.remission).all()
    np.testing.assert_array_equal(scan.labels, np.delete(labels, [3, 7, 9]))


# --- bad input: one InputError naming the file -----------------------------------------------


@pytest.mark.parametrize("dataset,record", [("semantickitti", 16), ("kitti5", 20), ("nuscenes", 20)])
def test_readers_misaligned_file(tmp_path: Path, dataset: str, record: int) -> None:
    path = tmp_path / "scan.bin"
    path.write_bytes(b"\0" * (record * 3 + 6))
    with pytest.raises(InputError, match=f"{path}: size {record * 3 + 6} bytes is not a multiple of the {record}-byte"):
        read_scan(dataset, path)


@pytest.mark.parametrize("dataset", ["semantickitti", "kitti5", "nuscenes"])
def test_readers_empty_scan(tmp_path: Path, dataset: str) -> None:
    path = tmp_path / "scan.bin"
    path.write_bytes(b"")
    with pytest.raises(InputError, match=f"{path}: empty scan"):
        read_scan(dataset, path)


def test_readers_all_nonfinite_is_empty(tmp_path: Path) -> None:
    path = tmp_path / "scan.bin"
    np.full((5, 4), np.nan, dtype="<f4").tofile(path)
    with pytest.raises(InputError, match=f"{path}: empty scan \\(all 5 points are NaN/Inf\\)"):
        read_scan("semantickitti", path)


def test_readers_label_count_mismatch(tmp_path: Path) -> None:
    path = write_kitti(tmp_path, "00", "000000", some_points(10), np.zeros(9, np.uint32))
    label = path.parents[1] / "labels" / "000000.label"
    with pytest.raises(InputError, match=f"{label}: 9 labels for 10 points"):
        read_scan_file(list_scan_files("semantickitti", tmp_path)[0])


def test_readers_label_file_misaligned(tmp_path: Path) -> None:
    path = write_kitti(tmp_path, "00", "000000", some_points(10), None)
    label = tmp_path / "x.label"
    label.write_bytes(b"\0" * 41)
    with pytest.raises(InputError, match=f"{label}: size 41 bytes"):
        read_scan("semantickitti", path, label)


def test_readers_nuscenes_label_count_mismatch(tmp_path: Path) -> None:
    scan, label = tmp_path / "a.pcd.bin", tmp_path / "a_lidarseg.bin"
    some_points(10, 5).tofile(scan)
    np.zeros(12, np.uint8).tofile(label)
    with pytest.raises(InputError, match=f"{label}: 12 labels for 10 points"):
        read_scan("nuscenes", scan, label)


def test_readers_missing_files_and_folders(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=f"{tmp_path / 'nope.bin'}: scan file not found"):
        read_scan("semantickitti", tmp_path / "nope.bin")
    with pytest.raises(InputError, match=f"{tmp_path / 'sequences'}: missing folder"):
        list_scan_files("semantickitti", tmp_path)
    write_kitti(tmp_path, "00", "000000", some_points(10), np.zeros(10, np.uint32))
    with pytest.raises(InputError, match=f"{tmp_path / 'sequences' / '08'}: missing sequence folder"):
        list_scan_files("semantickitti", tmp_path, ["00", "08"])
    (tmp_path / "sequences" / "01").mkdir()
    with pytest.raises(InputError, match="01/velodyne: missing folder"):
        list_scan_files("semantickitti", tmp_path, ["01"])
    write_kitti(tmp_path, "00", "000001", some_points(10), None)  # labels folder exists, this label doesn't
    with pytest.raises(InputError, match="000001.label: label file missing"):
        list_scan_files("semantickitti", tmp_path, ["00"])
    with pytest.raises(InputError, match="samples/LIDAR_TOP: missing folder"):
        list_scan_files("nuscenes", tmp_path)
    with pytest.raises(InputError, match=f"{tmp_path / 'none'}: missing folder"):
        list_scan_files("ouster", tmp_path / "none")


def test_readers_unknown_dataset() -> None:
    assert set(DATASETS) == {"semantickitti", "nuscenes", "ouster", "kitti5", "rosbag", "pcd"}
    with pytest.raises(InputError, match="^dataset pandaset: unknown"):
        list_scan_files("pandaset", ".")
