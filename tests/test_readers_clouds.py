"""ROS bags and PCD files, written by rosbags / mcap / pypcd4 from the shared KITTI and Ouster scans,
read back to exactly the original points, cells and features; every kind of bad input is one line."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from _clouds import PC2, Field, cloud_message, kitti_fields, typestores, write_pcd, write_ros1, write_rosbag2
from travkan_codegen.cli import main
from travkan_codegen.data.features import compute_features
from travkan_codegen.data.readers import list_scan_files, read_scan_file, semantickitti
from travkan_codegen.data.readers.scanfile import ReaderOptions
from travkan_codegen.data.table import load_table
from travkan_codegen.errors import InputError

HAVE_OUSTER = importlib.util.find_spec("ouster") is not None and importlib.util.find_spec("ouster.sdk") is not None
T0 = 1_700_000_000_000_000_000  # ns
DT = 100_000_000  # 0.1 s between frames
F32 = {"x": np.float32, "y": np.float32, "z": np.float32, "intensity": np.float32}


@pytest.fixture(scope="module")
def kitti(kitti_root):
    paths = sorted((kitti_root / "sequences" / "00" / "velodyne").glob("*.bin"))
    return [semantickitti.read(p, kitti_root / "sequences" / "00" / "labels" / f"{p.stem}.label") for p in paths]


@pytest.fixture(scope="module")
def stores():
    return typestores()


def read_all(dataset: str, root: Path, **options) -> list:
    return [s for item in list_scan_files(dataset, root, None, ReaderOptions(**options)) for s in read_scan_file(item)]


def assert_same_scan(got, ref, full: bool = False) -> None:
    """Same points in the same order, and so exactly the same cells and features (compared at the
    reference's intensity scales: a cloud declares its fields' scales by name, see test_field_scales)."""
    got = replace(got, remission_scale=ref.remission_scale, reflectivity_scale=ref.reflectivity_scale)
    np.testing.assert_array_equal(got.xyz, ref.xyz)
    np.testing.assert_array_equal(got.remission, ref.remission)
    feature_set = "full" if full else "geom+remission"
    if full:
        np.testing.assert_array_equal(got.reflectivity, ref.reflectivity)
    ids, X = compute_features(got, feature_set=feature_set)
    ids0, X0 = compute_features(ref, feature_set=feature_set)
    np.testing.assert_array_equal(ids, ids0)
    np.testing.assert_array_equal(X, X0)


# --- KITTI scans in every container and layout ---------------------------------------------------


@pytest.mark.parametrize("container,layout", [
    ("db3", "plain"), ("mcap", "shuffled+padded"), ("bag", "big-endian"), ("db3", "remission-field"),
])  # fmt: skip
def test_kitti_frame_through_bag(tmp_path, kitti, stores, container, layout):
    ts2, ts1 = stores
    ts = ts1 if container == "bag" else ts2
    scan = kitti[0]
    name = "remission" if layout == "remission-field" else "intensity"
    fields = kitti_fields(scan, intensity=name, shuffled=layout == "shuffled+padded")
    msg = cloud_message(ts, fields, point_step=40 if layout == "shuffled+padded" else None,
                        big_endian=layout == "big-endian", stamp_ns=T0 + 5)
    messages = [("/velodyne_points", T0 + 7, msg, PC2)]
    if container == "bag":
        write_ros1(tmp_path / "drive.bag", messages)
    else:
        write_rosbag2(tmp_path / "drive", messages, storage="mcap" if container == "mcap" else "sqlite3")
    (got,) = read_all("rosbag", tmp_path)
    assert got.frame_id == "drive/1700000000.000000005"  # the header stamp, not the log time
    assert got.meta["intensity_field"] == name and got.meta["topic"] == "/velodyne_points"
    assert got.labels is None and got.dropped_nonfinite == 0
    assert_same_scan(got, scan)


def test_nan_points_dropped_and_counted(tmp_path, kitti, stores):
    """NaN coordinates (no return) in an unorganised cloud are dropped and counted."""
    scan = kitti[1]
    xyz = scan.xyz.copy()
    holes = np.arange(0, scan.n_points, 97)
    xyz[holes] = np.nan
    fields = [Field("x", xyz[:, 0]), Field("y", xyz[:, 1]), Field("z", xyz[:, 2]), Field("intensity", scan.remission)]
    write_rosbag2(tmp_path / "b", [("/p", T0, cloud_message(stores[0], fields), PC2)])
    (got,) = read_all("rosbag", tmp_path)
    keep = np.ones(scan.n_points, dtype=bool)
    keep[holes] = False
    assert got.dropped_nonfinite == holes.size
    np.testing.assert_array_equal(got.xyz, scan.xyz[keep])


def kitti_bag(path: Path, scans, stores, labels: bool) -> Path:
    msgs = [("/points", T0 + i * DT, cloud_message(stores[0], kitti_fields(s), stamp_ns=T0 + i * DT), PC2)
            for i, s in enumerate(scans)]
    write_rosbag2(path, msgs)
    if labels:
        sidecar = path.parent / f"{path.name}.labels"
        sidecar.mkdir()
        for i, s in enumerate(scans):
            s.labels.astype("<u4").tofile(sidecar / f"{1_700_000_000 + (i * DT) // 10**9}.{(i * DT) % 10**9:09d}.label")
    return path


def test_features_cli_bag_equals_kitti(tmp_path, kitti_root, kitti, stores):
    """features over a bag of the three KITTI frames: the same table as over the KITTI folder,
    unlabelled and, with a label sidecar, labelled. The bag carries KITTI's 0..1 remission in its
    "intensity" field, whose declared scale is the drivers' 255: --intensity-scale 1 says so."""
    kitti_bag(tmp_path / "bags" / "run", kitti, stores, labels=True)
    for extra, suffix in (([], "lab"), (["--unlabelled"], "unl")):
        assert main(["features", "--quiet", "--dataset", "rosbag", "--root", str(tmp_path / "bags"),
                     "--intensity-scale", "1", "--out", str(tmp_path / f"bag_{suffix}.npz"), *extra]) == 0
        assert main(["features", "--quiet", "--dataset", "semantickitti", "--root", str(kitti_root),
                     "--out", str(tmp_path / f"kitti_{suffix}.npz"), *extra]) == 0
        a, b = load_table(tmp_path / f"bag_{suffix}.npz"), load_table(tmp_path / f"kitti_{suffix}.npz")
        np.testing.assert_array_equal(a.X, b.X)
        np.testing.assert_array_equal(a.y, b.y)
        np.testing.assert_array_equal(a.cell_id, b.cell_id)
        assert a.scales == b.scales == {"rem": 1.0}
        assert sorted(set(a.frame_id.tolist())) == ["run/1700000000.000000000", "run/1700000000.100000000",
                                                     "run/1700000000.200000000"]
    assert load_table(tmp_path / "bag_lab.npz").y.mean() > 0.2  # real labels, not the unlabelled zeros


def test_features_cli_bag_without_labels_needs_unlabelled(tmp_path, kitti, stores, capsys):
    kitti_bag(tmp_path / "run", kitti[:1], stores, labels=False)
    assert main(["features", "--quiet", "--dataset", "rosbag", "--root", str(tmp_path / "run"),
                 "--out", str(tmp_path / "t.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--unlabelled" in err and "run" in err
    assert not (tmp_path / "t.npz").exists()


# --- an Ouster frame as an organised cloud ------------------------------------------------------


@pytest.fixture(scope="module")
def ouster_frame(shared_data):
    """The first frame of the OS-1-128 recording, organised 128 x 1024 as the Ouster ROS driver
    publishes it (no-return pixels NaN), and the Scan the pcap reader makes of it."""
    if not HAVE_OUSTER:
        pytest.skip("ouster-sdk not installed (pip install travkan-codegen[ouster])")
    pcap = shared_data / "ouster" / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap"
    if not pcap.is_file():
        pytest.skip(f"Ouster recording not available: {pcap}")
    from ouster.sdk import core, open_source

    from travkan_codegen.data.readers import ouster

    ref = next(ouster.iter_read(pcap))
    source = open_source(str(pcap), meta=[str(ouster.find_metadata(pcap))], sensor_idx=0)
    lut = core.XYZLut(source.sensor_info[0])
    frame = next(f for fs in source for f in fs if f is not None and f.complete())
    rng = frame.field("RANGE")
    xyz = lut(rng).reshape(-1, 3).copy()
    xyz[rng.reshape(-1) == 0] = np.nan
    h, w = rng.shape
    columns = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "intensity": frame.field("NEAR_IR").reshape(-1),
               "reflectivity": frame.field("REFLECTIVITY").reshape(-1), "ring": np.repeat(np.arange(h), w)}
    return ref, columns, (h, w)


@pytest.mark.parametrize("container", ["bag", "mcap"])
def test_ouster_organised_cloud(tmp_path, ouster_frame, stores, container):
    """128 x 1024 organised, float64 x/y/z, a uint16 reflectivity, a ring field, 64-byte points with
    holes and padded rows, big-endian in the ROS 1 bag: the same Scan as the pcap reader's."""
    ref, c, (h, w) = ouster_frame
    fields = [Field("x", c["x"], 8, 0), Field("y", c["y"], 8, 8), Field("z", c["z"], 8, 16),
              Field("intensity", c["intensity"], 7, 28), Field("reflectivity", c["reflectivity"], 4, 40),
              Field("ring", c["ring"], 4, 44)]
    ts2, ts1 = stores
    kwargs = dict(height=h, width=w, point_step=64, row_step=64 * w + 24)
    if container == "bag":
        write_ros1(tmp_path / "os.bag", [("/ouster/points", T0, cloud_message(ts1, fields, big_endian=True, **kwargs), PC2)])
    else:
        write_rosbag2(tmp_path / "os", [("/ouster/points", T0, cloud_message(ts2, fields, **kwargs), PC2)], storage="mcap")
    (got,) = read_all("rosbag", tmp_path)
    assert got.meta["height"] == h and got.meta["width"] == w
    assert got.meta["no_return"] == h * w - ref.n_points > 0 and got.dropped_nonfinite == 0
    assert got.meta["reflectivity_field"] == "reflectivity"
    assert_same_scan(got, ref, full=True)


# --- PCD ------------------------------------------------------------------------------------------


def kitti_columns(scan) -> dict[str, np.ndarray]:
    return {"x": scan.xyz[:, 0], "y": scan.xyz[:, 1], "z": scan.xyz[:, 2], "intensity": scan.remission}


@pytest.mark.parametrize("encoding", ["binary", "binary_compressed"])
def test_pcd_pypcd4_encodings(tmp_path, kitti, encoding):
    write_pcd(tmp_path / "f.pcd", kitti_columns(kitti[0]), F32, encoding)
    (got,) = read_all("pcd", tmp_path / "f.pcd")
    assert got.frame_id == "f" and got.meta["pcd_data"] == encoding
    assert_same_scan(got, kitti[0])


def test_pcd_ascii(tmp_path, kitti):
    """ascii with 9 significant digits (float32-exact) gives the scan exactly; pypcd4's own ascii
    (10 decimals) gives exactly the values its text holds, rounded to the declared float32."""
    from pypcd4 import Encoding, PointCloud

    scan = kitti[0]
    cols = kitti_columns(scan)
    write_pcd(tmp_path / "a.pcd", cols, F32, "ascii")
    pc = PointCloud.from_points([cols[n] for n in cols], list(cols), [F32[n] for n in cols])
    with open(tmp_path / "exact.pcd", "wb") as fh:
        fh.write(pc.metadata.compose_header(data=Encoding.ASCII).encode())
        np.savetxt(fh, np.stack([cols[n] for n in cols], axis=1).astype(np.float32), fmt="%.9g")
    (exact,) = read_all("pcd", tmp_path / "exact.pcd")
    assert_same_scan(exact, scan)
    (got,) = read_all("pcd", tmp_path / "a.pcd")
    text_values = np.array([float(f"{v:.10f}") for v in scan.xyz[:2000, 0]], dtype=np.float32)
    np.testing.assert_array_equal(got.xyz[:2000, 0], text_values)


def test_pcd_organised_labels_and_sequences(tmp_path, kitti):
    """An organised cloud drops its NaN pixels; a .label sidecar is honoured; sequence folders."""
    scan = kitti[2]
    n = 1000 * (scan.n_points // 1000)
    cols = {k: v[:n].astype(np.float32).astype(np.float64) for k, v in kitti_columns(scan).items()}
    for k in "xyz":
        cols[k][::50] = np.nan
    seq = tmp_path / "07"
    seq.mkdir()
    write_pcd(seq / "s.pcd", cols, F32, "binary_compressed", height=1000)
    scan.labels[:n].astype("<u4").tofile(seq / "s.label")
    (item,) = list_scan_files("pcd", tmp_path, ["07"])
    (got,) = read_scan_file(item)
    keep = np.ones(n, dtype=bool)
    keep[::50] = False
    assert got.frame_id == "07/s" and got.meta["no_return"] == n - keep.sum()
    np.testing.assert_array_equal(got.xyz[:, 0], cols["x"][keep])
    np.testing.assert_array_equal(got.labels, scan.labels[:n][keep])


# --- topics -------------------------------------------------------------------------------------


@pytest.fixture
def two_topic_bag(tmp_path, kitti, stores):
    ts2 = stores[0]
    small = kitti_fields(kitti[0])
    small = [Field(f.name, f.values[:5000]) for f in small]
    note = ts2.types["std_msgs/msg/String"](data="hello")
    write_rosbag2(tmp_path / "two", [("/front/points", T0, cloud_message(ts2, small), PC2),
                                     ("/rear/points", T0, cloud_message(ts2, small), PC2),
                                     ("/note", T0, note, "std_msgs/msg/String")])
    return tmp_path / "two"


def test_topic_choice(two_topic_bag):
    with pytest.raises(InputError, match=r"several PointCloud2 topics \(/front/points, /rear/points\); choose one with topic$"):
        list_scan_files("rosbag", two_topic_bag)
    (item,) = list_scan_files("rosbag", two_topic_bag, None, ReaderOptions(topic="/rear/points"))
    assert read_scan_file(item)[0].meta["topic"] == "/rear/points"
    with pytest.raises(InputError, match=r"^topic /side: not in .*two \(PointCloud2 topics: /front/points, /rear/points\)"):
        list_scan_files("rosbag", two_topic_bag, None, ReaderOptions(topic="/side"))
    with pytest.raises(InputError, match=r"^topic /note: is std_msgs/msg/String in .*, not sensor_msgs/msg/PointCloud2"):
        list_scan_files("rosbag", two_topic_bag, None, ReaderOptions(topic="/note"))


# --- bad input: one line naming the file / topic / argument, exit 2 ----------------------------


def cli_error(capsys, *argv: str) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("travkan-codegen: error: ")
    return err


def features_error(capsys, tmp_path, root: Path, *extra: str, dataset: str = "rosbag") -> str:
    out = tmp_path / "out.npz"
    err = cli_error(capsys, "features", "--quiet", "--unlabelled", "--dataset", dataset, "--root", str(root),
                    "--out", str(out), *extra)
    assert not out.exists()
    return err


def test_bag_without_pointcloud2(tmp_path, stores, capsys):
    ts2 = stores[0]
    write_rosbag2(tmp_path / "notes", [("/note", T0, ts2.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String")])
    err = features_error(capsys, tmp_path, tmp_path / "notes")
    assert "notes: no sensor_msgs/msg/PointCloud2 topic (topics: /note [std_msgs/msg/String])" in err


def test_missing_topic_cli(capsys, tmp_path, two_topic_bag):
    assert "--topic /nope: not in" in features_error(capsys, tmp_path, two_topic_bag, "--topic", "/nope")
    assert "--topic: only for --dataset rosbag" in features_error(capsys, tmp_path, two_topic_bag, "--topic", "/a",
                                                                 dataset="pcd")


def _bad_messages(stores, kitti):
    """name -> (a bad PointCloud2 message, the words the error must contain)."""
    ts2 = stores[0]
    f = [Field(x.name, x.values[:3000]) for x in kitti_fields(kitti[0])]
    no_z = cloud_message(ts2, [f[0], f[1], f[3]])
    odd = cloud_message(ts2, f)
    odd.fields[3].datatype = 13
    short = cloud_message(ts2, f)
    short.data = short.data[: short.data.size // 2]
    empty = cloud_message(ts2, [Field(x.name, x.values[:0]) for x in f], width=0)
    nan = cloud_message(ts2, [Field(x.name, np.full(3000, np.nan)) for x in f[:3]] + [f[3]], height=3)
    return {"no z": (no_z, "no 'z' field"), "unknown type": (odd, "unknown datatype 13"),
            "truncated data": (short, "truncated message"), "zero points": (empty, "no points"),
            "all NaN": (nan, "no point has a return")}


@pytest.mark.parametrize("case", ["no z", "unknown type", "truncated data", "zero points", "all NaN", "corrupt CDR"])
def test_bad_message_named_and_skippable(tmp_path, kitti, stores, capsys, case):
    """Message 1 of 3 is bad: one line with bag, topic and time, exit 2; --skip-bad reports it and goes on."""
    ts2 = stores[0]
    good = [Field(x.name, x.values[:3000]) for x in kitti_fields(kitti[0])]
    cases = _bad_messages(stores, kitti)
    bad, words = cases[case] if case in cases else (cloud_message(ts2, good), "cannot deserialise")
    msgs = [("/points", T0 + i * DT, m, PC2) for i, m in enumerate([cloud_message(ts2, good, stamp_ns=T0), bad,
                                                                     cloud_message(ts2, good, stamp_ns=T0 + 2 * DT)])]
    raw = {1: b"\x00\x01\x00\x00\x07"} if case == "corrupt CDR" else None
    write_rosbag2(tmp_path / "long", msgs, raw=raw)
    err = features_error(capsys, tmp_path, tmp_path / "long")
    assert "long: /points message 1 at bag time 1700000000.100000000" in err and words in err, err
    assert main(["features", "--quiet", "--unlabelled", "--skip-bad", "--dataset", "rosbag", "--root",
                 str(tmp_path / "long"), "--out", str(tmp_path / "t.npz")]) == 0
    assert "1700000000.100000000" in capsys.readouterr().err
    assert sorted(set(load_table(tmp_path / "t.npz").frame_id.tolist())) == ["long/1700000000.000000000",
                                                                            "long/1700000000.200000000"]


def test_corrupt_bag_files(tmp_path, kitti, stores, capsys):
    """Truncated ROS 1 bag, truncated MCAP, garbage .db3: one line naming the bag, exit 2."""
    ts2, ts1 = stores
    msgs1 = [("/p", T0 + i, cloud_message(ts1, kitti_fields(kitti[0])), PC2) for i in range(2)]
    msgs2 = [("/p", T0 + i, cloud_message(ts2, kitti_fields(kitti[0])), PC2) for i in range(2)]
    bag = write_ros1(tmp_path / "cut.bag", msgs1)
    bag.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    assert "cut.bag" in features_error(capsys, tmp_path, bag)
    m = write_rosbag2(tmp_path / "cutmcap", msgs2, storage="mcap") / "cutmcap_0.mcap"
    m.write_bytes(m.read_bytes()[: m.stat().st_size // 2])
    assert "cutmcap" in features_error(capsys, tmp_path, tmp_path / "cutmcap")
    d = write_rosbag2(tmp_path / "junk", msgs2) / "junk.db3"
    d.write_bytes(b"not a database" * 1000)
    assert "junk" in features_error(capsys, tmp_path, tmp_path / "junk")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "lone.mcap").write_bytes(b"\x89MCAP0\r\n")
    assert "lone.mcap lack the metadata.yaml" in features_error(capsys, tmp_path, tmp_path / "empty")


PCD_HEADER = "VERSION .7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {w}\nHEIGHT 1\n" \
             "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {d}\n"


def _pcd_cases(kitti) -> dict[str, tuple[bytes, str]]:
    pts = np.stack([kitti[0].xyz[:100, 0], kitti[0].xyz[:100, 1], kitti[0].xyz[:100, 2], kitti[0].remission[:100]],
                   axis=1).astype("<f4")
    head = PCD_HEADER.format(w=100, n=100, d="binary").encode()
    comp = PCD_HEADER.format(w=100, n=100, d="binary_compressed").encode()
    return {
        "truncated binary": (head + pts.tobytes()[:-16], "truncated file"),
        "forged decompressed size": (comp + np.array([16, 100 * 16], "<u4").tobytes() + b"\x00" * 16, "exceeds"),
        "corrupt lzf": (comp + np.array([40, 1600], "<u4").tobytes() + b"\xff" * 40, "corrupt LZF"),
        "points mismatch": (PCD_HEADER.format(w=100, n=7, d="binary").encode() + pts.tobytes(), "POINTS 7"),
        "unknown type": (head.replace(b"TYPE F F F F", b"TYPE F F F Q"), "unknown type Q"),
        "float16": (head.replace(b"SIZE 4 4 4 4", b"SIZE 4 4 4 2"), "unknown type F of size 2"),
        "no z": (head.replace(b"x y z", b"x y w") + pts.tobytes(), "no 'z' field"),
        "zero points": (PCD_HEADER.format(w=0, n=0, d="binary").encode(), "no points"),
        "no DATA": (b"VERSION .7\nFIELDS x\n" + b"\x00" * 70000, "no DATA line"),
        "garbage": (bytes(range(256)) * 10, "unknown header line"),
        "ascii columns": (PCD_HEADER.format(w=2, n=2, d="ascii").encode() + b"1 2 3 4\n1 2 3\n", "ascii"),
        "huge width": (PCD_HEADER.format(w=10**15, n=10**15, d="binary").encode() + pts.tobytes(), "points exceed"),
    }


def test_hostile_pcd_files(tmp_path, kitti, capsys):
    for i, (case, (blob, words)) in enumerate(_pcd_cases(kitti).items()):
        path = tmp_path / f"c{i}.pcd"
        path.write_bytes(blob)
        err = features_error(capsys, tmp_path, path, dataset="pcd")
        assert f"c{i}.pcd" in err and words in err, (case, err)


def test_bad_input_through_a_subprocess(tmp_path):
    """What a user sees: one line on stderr, exit 2, no traceback, nothing written."""
    (tmp_path / "x.pcd").write_bytes(b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 5\nPOINTS 5\nDATA binary\n")
    proc = subprocess.run([sys.executable, "-m", "travkan_codegen", "features", "--quiet", "--unlabelled", "--dataset", "pcd",
                           "--root", str(tmp_path / "x.pcd"), "--out", str(tmp_path / "t.npz")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"travkan-codegen: error: {tmp_path / 'x.pcd'}: holds 0 data bytes, "
                                                "the header's 5 points of 12 bytes need 60; truncated file"]
    assert not (tmp_path / "t.npz").exists()
