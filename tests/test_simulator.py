"""LiDAR simulator: determinism, geometry of the beam pattern, realistic cell statistics, the CLI."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from travkan_codegen.cli import main
from travkan_codegen.data.dataset import BuildSettings, scan_table
from travkan_codegen.data.readers import iter_scans
from travkan_codegen.errors import InputError
from travkan_codegen.sim.lidar import SENSORS, simulate_points, simulate_scan, write_dataset

TRAVERSABLE = (40, 44, 48, 49, 60)


@pytest.fixture(scope="module")
def hdl64_scans() -> list:
    return [simulate_scan(7, i, "hdl64") for i in range(4)]


@pytest.fixture(scope="module")
def hdl64_tables(hdl64_scans: list) -> list:
    return [scan_table(s, BuildSettings()) for s in hdl64_scans]


def test_simulator_same_seed_same_bytes(tmp_path: Path) -> None:
    write_dataset(tmp_path / "a", 2, 3, "hdl64")
    write_dataset(tmp_path / "b", 2, 3, "hdl64")
    for rel in ("velodyne/000000.bin", "velodyne/000001.bin", "labels/000000.label", "labels/000001.label"):
        a = (tmp_path / "a" / "sequences" / "00" / rel).read_bytes()
        assert a == (tmp_path / "b" / "sequences" / "00" / rel).read_bytes(), rel
    first = (tmp_path / "a" / "sequences" / "00" / "velodyne" / "000000.bin").read_bytes()
    second = (tmp_path / "a" / "sequences" / "00" / "velodyne" / "000001.bin").read_bytes()
    assert first != second  # each scan index is a new scene


def test_simulator_different_seed_or_sequence_differs() -> None:
    a, _ = simulate_points(3, 0, "hdl64")
    b, _ = simulate_points(4, 0, "hdl64")
    c, _ = simulate_points(3, 0, "hdl64", sequence="08")
    assert a.shape != b.shape or not np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_simulator_hdl64_beam_pattern(hdl64_scans: list) -> None:
    scan = hdl64_scans[0]
    assert scan.reflectivity is None and scan.labels.max() <= 0xFFFF
    # most of the 64 x 2000 rays return, as on KITTI (124k of ~130k)
    assert 0.8 * 64 * 2000 < scan.n_points < 64 * 2000
    rho = np.hypot(scan.xyz[:, 0], scan.xyz[:, 1])
    elev = np.degrees(np.arctan2(scan.xyz[:, 2], rho))
    assert elev.max() < 2.3 and elev.min() > -25.2
    road = scan.labels == 40
    assert np.median(scan.xyz[road & (rho < 10), 2]) == pytest.approx(-1.73, abs=0.1)
    assert 0 <= scan.remission.min() and scan.remission.max() <= 0.99
    # KITTI-like remission: asphalt darker than sidewalks, lane markings brightest of the ground
    rem = {c: scan.remission[scan.labels == c].mean() for c in (40, 48, 60) if (scan.labels == c).any()}
    assert rem[40] < rem[48]
    if 60 in rem:
        assert rem[60] > rem[48]


def test_simulator_classes_present(hdl64_scans: list) -> None:
    seen = set()
    for s in hdl64_scans:
        seen |= set(np.unique(s.labels).tolist())
    assert {40, 48, 60, 50, 70, 71, 72, 80, 10} <= seen
    assert seen <= {10, 40, 44, 48, 49, 50, 51, 60, 70, 71, 72, 80}


def test_simulator_instances_in_upper_bits() -> None:
    _, labels = simulate_points(7, 0, "hdl64")
    cars = (labels & 0xFFFF) == 10
    assert cars.any() and (labels[cars] >> 16).min() >= 1
    ground = np.isin(labels & 0xFFFF, TRAVERSABLE)
    assert ground.any() and np.all(labels[ground] >> 16 == 0)
    assert len(np.unique(labels[cars] >> 16)) >= 2


def test_simulator_cell_statistics(hdl64_tables: list) -> None:
    """features.md §3 rule on the 64 x 128 grid: realistic cell counts and class balance."""
    valid = np.array([len(t) for t in hdl64_tables])
    share = np.concatenate([t.y for t in hdl64_tables]).mean()
    assert np.all((1500 < valid) & (valid < 5000)), valid
    assert 0.30 <= share <= 0.70, share
    for t in hdl64_tables:
        assert 0 < t.y.mean() < 1  # both classes in every scan
        assert np.isfinite(t.X).all()


def test_simulator_classes_learnable_not_trivial(hdl64_tables: list) -> None:
    """A linear model on three simple cell statistics is far above chance and far from perfect."""
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import balanced_accuracy_score

    names = hdl64_tables[0].feature_names
    cols = [names.index(c) for c in ("z_std", "z_min", "z_max", "rem_mean")]

    def simple(t) -> np.ndarray:
        z_std, z_min, z_max, rem = t.X[:, cols].astype(np.float64).T
        return np.column_stack([z_std, z_max - z_min, rem])

    def fit_eval(train, test) -> float:
        X = np.concatenate([simple(t) for t in train])
        mu, sd = X.mean(0), X.std(0)
        model = LogisticRegression(max_iter=1000, class_weight="balanced")
        model.fit((X - mu) / sd, np.concatenate([t.y for t in train]))
        Xt = np.concatenate([simple(t) for t in test])
        return balanced_accuracy_score(np.concatenate([t.y for t in test]), model.predict((Xt - mu) / sd))

    score = fit_eval(hdl64_tables[:2], hdl64_tables[2:])
    assert 0.70 < score < 0.95, score


def test_simulator_os128_kitti5_layout(tmp_path: Path) -> None:
    write_dataset(tmp_path, 1, 0, "os128", sequences=("03",))
    (scan,) = iter_scans("kitti5", tmp_path, ["03"])
    assert scan.reflectivity is not None and scan.frame_id == "03/000000"
    assert 0.6 * 128 * 1024 < scan.n_points < 128 * 1024
    assert scan.reflectivity.min() >= 0 and scan.reflectivity.max() <= 255
    # reflectivity is range-independent: far and near asphalt agree within noise, remission does not
    rho = np.hypot(scan.xyz[:, 0], scan.xyz[:, 1])
    road = scan.labels == 40
    near, far = road & (rho < 8), road & (rho > 25)
    assert abs(np.median(scan.reflectivity[near]) - np.median(scan.reflectivity[far])) <= 2
    assert np.mean(scan.remission[far]) < np.mean(scan.remission[near])
    info = json.loads((tmp_path / "simulation.json").read_text())
    assert info["dataset"] == "kitti5" and info["sensor"] == "os128"


def test_simulator_written_scan_reads_back_as_simulate_scan(tmp_path: Path) -> None:
    write_dataset(tmp_path, 1, 5, "hdl64")
    (read,) = iter_scans("semantickitti", tmp_path)
    direct = simulate_scan(5, 0, "hdl64")
    np.testing.assert_array_equal(read.xyz, direct.xyz)
    np.testing.assert_array_equal(read.remission, direct.remission)
    np.testing.assert_array_equal(read.labels, direct.labels)


def test_simulator_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="^sensor vlp16: unknown sensor"):
        simulate_points(0, 0, "vlp16")
    with pytest.raises(InputError, match="^scans 0"):
        write_dataset(tmp_path, 0, 0, "hdl64")
    with pytest.raises(InputError, match="^sequences x1"):
        write_dataset(tmp_path, 1, 0, "hdl64", sequences=("x1",))
    assert set(SENSORS) == {"hdl64", "os128"}


# --- CLI -------------------------------------------------------------------------------------


def one_error_line(capsys: pytest.CaptureFixture, needle: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("travkan-codegen: error:") and needle in err[0], err


def test_simulator_cli_writes_dataset(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "sim"
    assert main(["simulate", "--out", str(out), "--scans", "2", "--seed", "1", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert sorted(p.name for p in (out / "sequences" / "00" / "velodyne").iterdir()) == ["000000.bin", "000001.bin"]
    assert sorted(p.name for p in (out / "sequences" / "00" / "labels").iterdir()) == ["000000.label", "000001.label"]
    assert [s.n_points for s in iter_scans("semantickitti", out)] == [
        simulate_points(1, i, "hdl64")[0].shape[0] for i in range(2)
    ]


def test_simulator_cli_bad_sensor(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "--out", str(tmp_path / "x"), "--sensor", "vlp16"]) == 2
    one_error_line(capsys, "--sensor vlp16")
    assert not (tmp_path / "x").exists()


def test_simulator_cli_bad_counts(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "--out", str(tmp_path / "x"), "--scans", "0"]) == 2
    one_error_line(capsys, "--scans 0")
    assert main(["simulate", "--out", str(tmp_path / "x"), "--sequences", "00,ab"]) == 2
    one_error_line(capsys, "--sequences ab")
    assert not (tmp_path / "x").exists()


def test_simulator_cli_unwritable_out(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["simulate", "--out", str(blocker / "sim"), "--scans", "1"]) == 2
    one_error_line(capsys, f"--out {blocker / 'sim'}")
    if os.geteuid() != 0:  # root writes into read-only folders anyway
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        assert main(["simulate", "--out", str(locked / "sim"), "--scans", "1"]) == 2
        one_error_line(capsys, "--out")


# --- ray casting -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cast_setup():
    from travkan_codegen.sim import lidar as sim
    from travkan_codegen.sim.scene import random_scene

    s = sim.sensor("hdl64")
    rng = np.random.default_rng(11)
    scene = random_scene(rng)
    elev, az = sim.beam_angles(s, rng)
    return sim, s, scene, elev, az, sim.ray_directions(elev, az)


def test_simulator_ground_hits_lie_on_the_heightfield(cast_setup) -> None:
    sim, s, scene, elev, az, d = cast_setup
    hits = sim.Hits.empty(d.shape[0])
    sim.cast_ground(scene, s.height, elev, az, hits)
    hit = np.flatnonzero(np.isfinite(hits.t))
    assert hit.size > 0.6 * d.shape[0]
    p = d[hit] * hits.t[hit, None]
    ground = scene.ground.height
    z = p[:, 2] + s.height
    assert np.median(np.abs(z - ground(p[:, 0], p[:, 1]))) < 0.001
    # on the surface, or on a step face (curb, vegetation edge): between the heights 2 cm either side
    u = d[hit, :2] / np.linalg.norm(d[hit, :2], axis=1, keepdims=True)
    before = ground(p[:, 0] - 0.02 * u[:, 0], p[:, 1] - 0.02 * u[:, 1])
    after = ground(p[:, 0] + 0.02 * u[:, 0], p[:, 1] + 0.02 * u[:, 1])
    on_surface = (z >= np.minimum(before, after) - 0.003) & (z <= np.maximum(before, after) + 0.003)
    assert on_surface.mean() > 0.995
    # the first crossing: hardly a ray is below the ground before its hit (the profile samples every
    # 1.5 % of the range, so a bump narrower than that may be skipped by a grazing ray)
    for f in (0.25, 0.5, 0.75, 0.95):
        q = p * f
        assert np.mean(q[:, 2] + s.height < ground(q[:, 0], q[:, 1]) - 0.003) < 0.003


def test_simulator_ray_blocks_cover_every_hit(cast_setup) -> None:
    """Culling obstacles to a block of rays loses no hit: compare with all rays, for the solid kinds."""
    sim, s, scene, elev, az, d = cast_setup
    origin = np.array([0.0, 0.0, s.height])
    solid = [ob for ob in scene.obstacles if ob.kind in ("box", "cylinder")]
    assert len(solid) > 5
    rng = np.random.default_rng(0)
    for ob in solid[:40]:
        t_all, _ = sim.HIT[ob.kind](ob, origin, d, rng)
        hit = np.flatnonzero(np.isfinite(t_all) & (t_all < s.max_range))
        block = sim._ray_block(ob, s, s.height, elev, 2 * np.pi / s.n_azimuth)
        assert np.isin(hit, block).all(), ob
