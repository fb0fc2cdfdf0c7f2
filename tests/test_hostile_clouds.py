"""PCD files and ROS clouds as a hostile user gives them: declared sizes beyond the readers' budget
are refused before anything is allocated, decoders keep the cloud's own types until one
conversion, and every malformed header or field is one line naming the file and the culprit.
CLI cases run in a subprocess; the memory cases measure allocations with tracemalloc in-process."""

from __future__ import annotations

import re
import tracemalloc
import warnings

import lzf
import numpy as np
import pytest
from _clouds import PC2, Field, cloud_message, typestores, write_rosbag2
from _hostile import cli, refused, tree

from travkan_codegen.data.features import channel_bound, compute_features, usable_points
from travkan_codegen.data.grid import COORD_BOUND, PolarGrid
from travkan_codegen.data.readers import pcd
from travkan_codegen.data.readers.binary import MAX_CLOUD_BYTES, MAX_POINT_BYTES, MAX_POINTS
from travkan_codegen.data.readers.scanfile import ReaderOptions
from travkan_codegen.data.scan import Scan
from travkan_codegen.data.table import load_table
from travkan_codegen.errors import InputError

FEATURES = ["features", "--quiet", "--unlabelled", "--out", "t.npz"]


def header(n: int, data: str, fields: str = "x y z intensity", size: str = "4 4 4 4", types: str = "F F F F",
           count: str | None = None) -> bytes:
    count = count or " ".join("1" for _ in fields.split())
    return (f"VERSION .7\nFIELDS {fields}\nSIZE {size}\nTYPE {types}\nCOUNT {count}\nWIDTH {n}\nHEIGHT 1\n"
            f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n").encode()


def annulus(n: int, seed: int = 0) -> np.ndarray:
    """[n, 4] points on a flat ring 3..40 m around the sensor, intensity 0..255."""
    rng = np.random.default_rng(seed)
    rho, phi = rng.uniform(3, 40, n), rng.uniform(0, 2 * np.pi, n)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), -1.7 + 0.02 * rng.normal(size=n), rng.uniform(0, 255, n)], 1)


def compressed(columns: list[np.ndarray], types: str, size: str) -> bytes:
    raw = b"".join(np.ascontiguousarray(c).tobytes() for c in columns)
    packed = lzf.compress(raw)
    return header(columns[0].size, "binary_compressed", types=types, size=size) + \
        np.array([len(packed), len(raw)], "<u4").tobytes() + packed


def peak_bytes(read) -> tuple[object, int]:
    """What ``read()`` returns and the peak of the memory it allocated (NumPy reports to tracemalloc)."""
    tracemalloc.start()
    try:
        out = read()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def read_refused(path, needle: str) -> int:
    """Reading ``path`` is an InputError naming it and saying ``needle``; the peak bytes allocated."""
    def read():
        with pytest.raises(InputError, match=re.escape(f"{path}: ") + ".*" + re.escape(needle)):
            pcd.read_cloud(path, None, "", ReaderOptions())
    return peak_bytes(read)[1]


# -- the budget, before anything is allocated -------------------------------------------------
def test_compressed_cloud_of_too_many_points_is_refused_before_decoding(tmp_path):
    """A memory bomb: a small LZF stream, within LZF's 88x ratio, that declares more points than a scan
    may hold; refused from the header, before the stream is decompressed."""
    n = MAX_POINTS + 1
    unpacked = 4 * n
    blob = header(n, "binary_compressed", size="1 1 1 1", types="U U U U") + \
        np.array([unpacked // 80, unpacked], "<u4").tobytes() + bytes(unpacked // 80)
    (tmp_path / "bomb.pcd").write_bytes(blob)
    before = tree(tmp_path)
    refused(cli(tmp_path, *FEATURES, "--dataset", "pcd", "--root", "bomb.pcd"),
            f"bomb.pcd: {n} points exceed the {MAX_POINTS} a scan may hold", tmp_path, before)
    assert read_refused(tmp_path / "bomb.pcd", "points exceed") < 2 * len(blob) + 2**20  # not the declared 32 MiB


@pytest.mark.parametrize("data", ["binary", "binary_compressed", "ascii"])
def test_cloud_declaring_more_bytes_than_the_budget_is_refused_from_its_header(tmp_path, data):
    """Within the point budget but not the byte budget: 4 M points of 300 bytes (a padding field of 70
    floats), which the header alone declares."""
    n = 4_000_000
    blob = header(n, data, fields="x y z intensity _", size="4 4 4 4 4", types="F F F F F", count="1 1 1 1 71")
    (tmp_path / "wide.pcd").write_bytes(blob)
    decoded = n * (300 if data != "ascii" else 600)
    assert decoded > MAX_CLOUD_BYTES
    needle = f"{n} points of {decoded // n} bytes take {decoded / 2**30:.1f} GiB, more than the 1 GiB a cloud may take"
    assert read_refused(tmp_path / "wide.pcd", needle) < 2**20


def test_binary_file_larger_than_the_budget_is_refused_before_it_is_read(tmp_path):
    """A SemanticKITTI .bin of more points than a scan may hold (a sparse file: nothing is written)."""
    velodyne = tmp_path / "k" / "sequences" / "00" / "velodyne"
    velodyne.mkdir(parents=True)
    with open(velodyne / "000000.bin", "wb") as fh:
        fh.truncate(16 * (MAX_POINTS + 1))
    before = tree(tmp_path)
    refused(cli(tmp_path, *FEATURES, "--dataset", "semantickitti", "--root", "k"),
            f"000000.bin: {MAX_POINTS + 1} points exceed", tmp_path, before)


@pytest.mark.parametrize("kind", ["U1 compressed", "F4 binary"])
def test_decoders_keep_the_clouds_types_until_one_conversion(tmp_path, kind):
    """Reading a 400k-point cloud allocates the file, the decoded records and the float64 scan once
    (32 bytes a point); the former float64 copies of every column took four times the scan."""
    n = 400_000
    pts = annulus(n)
    if kind == "U1 compressed":
        blob = compressed([np.clip(pts[:, i] + 128, 0, 255).astype(np.uint8) for i in range(4)], "U U U U", "1 1 1 1")
    else:
        blob = header(n, "binary") + pts.astype("<f4").tobytes()
    (tmp_path / "c.pcd").write_bytes(blob)
    scan, peak = peak_bytes(lambda: pcd.read_cloud(tmp_path / "c.pcd", None, "", ReaderOptions(intensity_scale=255)))
    assert scan.n_points == n and scan.xyz.dtype == np.float64 and scan.xyz.flags.c_contiguous
    records = n * (4 if kind == "U1 compressed" else 16)
    assert peak < len(blob) + records + 1.3 * 32 * n, peak / n


# -- headers that broke the decoder ------------------------------------------------------------
def test_empty_cloud_with_a_huge_count_is_one_line(tmp_path):
    (tmp_path / "w0.pcd").write_bytes(header(0, "binary", count="1 1 1 1000000000000"))
    before = tree(tmp_path)
    refused(cli(tmp_path, *FEATURES, "--dataset", "pcd", "--root", "w0.pcd"),
            f"w0.pcd: a point record of 4000000000012 bytes exceeds the {MAX_POINT_BYTES}", tmp_path, before)


@pytest.mark.parametrize("data", ["binary", "binary_compressed", "ascii"])
@pytest.mark.parametrize("fields", ["x y z intensity _ _", "x y z intensity _pad5 _", "_ x _ y z intensity"])
def test_padding_fields_of_one_name_are_skipped(tmp_path, data, fields):
    """PCL writes padding as fields named "_", any number of them; a field may also be named like the
    decoder's own labels."""
    names = fields.split()
    pts = annulus(50)
    cols = {"x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2], "intensity": pts[:, 3], "_pad5": np.full(50, 7.0)}
    table = np.stack([cols.get(f, np.full(50, -1.0)) for f in names], 1).astype("<f4")
    size, types = " ".join("4" for _ in names), " ".join("F" for _ in names)
    if data == "binary":
        blob = header(50, data, fields, size, types) + table.tobytes()
    elif data == "ascii":
        blob = header(50, data, fields, size, types) + "".join(" ".join(f"{v:.9g}" for v in row) + "\n" for row in table).encode()
    else:
        raw = b"".join(np.ascontiguousarray(table[:, i]).tobytes() for i in range(len(names)))
        packed = lzf.compress(raw)
        blob = header(50, data, fields, size, types) + np.array([len(packed), len(raw)], "<u4").tobytes() + packed
    (tmp_path / "p.pcd").write_bytes(blob)
    scan = pcd.read_cloud(tmp_path / "p.pcd", None, "", ReaderOptions())
    np.testing.assert_array_equal(scan.xyz, pts[:, :3].astype(np.float32))
    np.testing.assert_array_equal(scan.remission, pts[:, 3].astype(np.float32))


# -- a PointCloud2 field given twice ---------------------------------------------------------
def test_pointcloud2_with_a_duplicated_field_names_it(tmp_path):
    ts2, _ = typestores()
    pts = annulus(100)
    fields = [Field("x", pts[:, 0]), Field("y", pts[:, 1]), Field("z", pts[:, 2]), Field("w", pts[:, 3])]
    msg = cloud_message(ts2, fields)
    msg.fields[3].name = "x"
    write_rosbag2(tmp_path / "dup", [("/points", 1, msg, PC2)])
    before = tree(tmp_path)
    refused(cli(tmp_path, *FEATURES, "--dataset", "rosbag", "--root", "dup"),
            "field 'x' appears twice (fields: x, y, z, x)", tmp_path, before)


# -- ascii values that do not fit their field's type -----------------------------------------
@pytest.mark.parametrize("value, field, needle", [
    ("10000000000", "U 1", "field 'intensity' (U 1) holds 1e+10 on data line 3, outside its type's integers 0..255"),
    ("-1", "U 2", "field 'intensity' (U 2) holds -1 on data line 3, outside its type's integers 0..65535"),
    ("7.5", "I 4", "field 'intensity' (I 4) holds 7.5 on data line 3"),
    ("nan", "U 1", "field 'intensity' (U 1) holds nan on data line 3"),
    ("1e39", "F 4", "field 'intensity' (F 4) holds 1e+39 on data line 3, outside its type's numbers"),
])
def test_ascii_value_outside_its_fields_type_is_one_line(tmp_path, value, field, needle):
    t, s = field.split()
    pts = annulus(5)
    lines = [f"{a:.3f} {b:.3f} {c:.3f} {int(i)}" for a, b, c, i in pts]
    lines[2] = lines[2].rsplit(" ", 1)[0] + f" {value}"
    (tmp_path / "a.pcd").write_bytes(header(5, "ascii", size=f"4 4 4 {s}", types=f"F F F {t}") +
                                     ("\n".join(lines) + "\n").encode())
    read_refused(tmp_path / "a.pcd", needle)


def test_ascii_nan_and_inf_in_float_fields_are_points_to_drop(tmp_path):
    pts = annulus(6)
    lines = [f"{a:.3f} {b:.3f} {c:.3f} {i:.3f}" for a, b, c, i in pts]
    lines[1] = "nan nan nan 3"
    lines[4] = "1.0 inf 2.0 3"
    (tmp_path / "a.pcd").write_bytes(header(6, "ascii") + ("\n".join(lines) + "\n").encode())
    scan = pcd.read_cloud(tmp_path / "a.pcd", None, "", ReaderOptions())
    assert scan.n_points == 4 and scan.dropped_nonfinite == 2


# -- finite input, finite features ------------------------------------------------------------
def _half_huge(kind: str) -> tuple[bytes, bytes]:
    """A 20k-point cloud whose even points are finite but huge (z = 3e38 in float32, 1e300 in float64),
    and the cloud of its odd points only."""
    pts = annulus(20_000)
    pts[::2, 2] = 3e38 if kind == "F4 z 3e38" else 1e300
    code, size = ("<f4", "4 4 4 4") if kind == "F4 z 3e38" else ("<f8", "8 8 8 8")
    return (header(20_000, "binary", size=size) + pts.astype(code).tobytes(),
            header(10_000, "binary", size=size) + pts[1::2].astype(code).tobytes())


@pytest.mark.parametrize("kind", ["F4 z 3e38", "F8 z 1e300"])
def test_points_beyond_the_coordinate_bound_are_dropped_and_counted_not_inf_features(tmp_path, kind):
    """Half a scan at z = 3e38 gave exit 0 with a numpy overflow warning and 3,358 of 3,361 rows Inf before; now
    the huge points are dropped and counted like NaN points, and the table is that of the other half."""
    huge, half = _half_huge(kind)
    (tmp_path / "c.pcd").write_bytes(huge)
    (tmp_path / "half.pcd").write_bytes(half)
    r = cli(tmp_path, *FEATURES[:-1], "c.npz", "--dataset", "pcd", "--root", "c.pcd", "--intensity-scale", "255")
    dropped = "travkan-codegen: warning: c.pcd: dropped 10000 points with NaN/Inf values or beyond 2^20 m or 2^20 full scales"
    assert r.rc == 0 and dropped in r.lines and "RuntimeWarning" not in r.err, r.err  # (and the domain monitor's)
    r = cli(tmp_path, *FEATURES[:-1], "half.npz", "--dataset", "pcd", "--root", "half.pcd", "--intensity-scale", "255")
    assert r.rc == 0 and "dropped" not in r.err and "RuntimeWarning" not in r.err, r.err
    got, want = load_table(tmp_path / "c.npz", "t"), load_table(tmp_path / "half.npz", "t")
    assert np.isfinite(got.X).all() and len(got) > 100
    np.testing.assert_array_equal(got.cell_id, want.cell_id)
    np.testing.assert_array_equal(got.X, want.X)


def test_pointcloud2_with_flipped_endianness_gives_a_finite_table(tmp_path):
    """Little-endian bytes declared big-endian: every value is garbage (huge, tiny, NaN), the table finite."""
    ts2, _ = typestores()
    pts = annulus(20_000)
    fields = [Field(n, pts[:, i]) for i, n in enumerate(("x", "y", "z", "intensity"))]
    msg = cloud_message(ts2, fields)
    msg.is_bigendian = True
    write_rosbag2(tmp_path / "flip", [("/points", 1, msg, PC2)])
    r = cli(tmp_path, *FEATURES, "--dataset", "rosbag", "--root", "flip")
    assert r.rc == 0 and "Traceback" not in r.err and "RuntimeWarning" not in r.err, r.err
    table = load_table(tmp_path / "t.npz", "t", min_rows=0)
    assert np.isfinite(table.X).all()


@pytest.mark.parametrize("feature_set, eigen", [("geom+remission", "textbook"), ("full", "reference")])
@pytest.mark.parametrize("scale", [255.0, 1e-3])
def test_points_at_the_bounds_give_features_finite_in_float32(feature_set, eigen, scale):
    """The worst cells the bounds allow: z at the largest float32 below 2^20 m (either sign), x and y
    across a grid of that radius, channels just below their bound; every feature is finite in float32,
    with no numpy warning. A point at the bound itself is not usable."""
    rng = np.random.default_rng(1)
    n = 4000
    below = float(np.nextafter(np.float32(COORD_BOUND), np.float32(0)))
    grid = PolarGrid(rings=4, sectors=4, r_min=0.0, r_max=COORD_BOUND)
    rho, phi = rng.uniform(1, below, n), rng.uniform(0, 2 * np.pi, n)
    xyz = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.where(rng.random(n) < 0.5, below, -below)], 1)
    top = float(np.nextafter(np.float32(channel_bound(scale)), np.float32(0)))
    channel = np.where(rng.random(n) < 0.5, top, -top)
    scan = Scan(xyz=xyz, remission=channel, reflectivity=channel[::-1].copy(), remission_scale=scale,
                reflectivity_scale=scale)
    assert usable_points(scan, feature_set) is scan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ids, X = compute_features(scan, grid, feature_set, eigen=eigen)
        assert ids.size == grid.n_cells and np.isfinite(X.astype(np.float32)).all()
    at = Scan(xyz=np.array([[1.0, 1.0, COORD_BOUND], [1.0, 1.0, 0.0]]), remission=np.array([0.0, channel_bound(scale)]),
              remission_scale=scale)
    with pytest.raises(InputError, match="no usable point"):
        usable_points(at, "geom+remission")


@pytest.mark.parametrize("scale, bound", [(1.0, 2.0**20), (255.0, 2.0**20), (0.5, 2.0**19), (1e-3, 2.0**10),
                                          (2**-20, 1.0)])
def test_channel_bound_keeps_the_scaled_value_below_2_to_the_20(scale, bound):
    assert channel_bound(scale) == bound and bound / scale <= 2.0**20


def test_channel_beyond_its_bound_is_dropped_only_where_the_features_read_it():
    """A reflectivity of 1e300 drops the point for --features full, not for geom+remission (which never
    reads it: the C extractor of that set does not see the field either)."""
    pts = annulus(100)
    refl = np.full(100, 10.0)
    refl[:7] = 1e300
    scan = Scan(xyz=pts[:, :3], remission=pts[:, 3], reflectivity=refl, remission_scale=255.0, reflectivity_scale=255.0)
    assert usable_points(scan, "geom+remission") is scan
    full = usable_points(scan, "full")
    assert full.n_points == 93 and full.dropped_nonfinite == 7
    with pytest.raises(InputError, match="out-of-bounds values in the points"):
        compute_features(scan, feature_set="full")


def test_map_does_not_paint_cells_of_huge_points(tmp_path):
    """map reads the half-huge cloud as the clean half: the same cells and probabilities."""
    huge, half = _half_huge("F4 z 3e38")
    (tmp_path / "c.pcd").write_bytes(huge)
    (tmp_path / "half.pcd").write_bytes(half)
    for name in ("c", "half"):
        r = cli(tmp_path, "map", "--quiet", "--dataset", "pcd", "--root", f"{name}.pcd", "--out", f"m_{name}",
                "--intensity-scale", "255", "--cross-sensor")
        assert r.rc == 0, r.err
    with np.load(tmp_path / "m_c" / "c.npz") as got, np.load(tmp_path / "m_half" / "half.npz") as want:
        np.testing.assert_array_equal(got["cell_id"], want["cell_id"])
        np.testing.assert_allclose(got["prob"], want["prob"], atol=1e-6)
