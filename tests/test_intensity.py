"""Intensity scales: every reader declares its channels' full scale, the features divide by it, the
scale travels in tables, checkpoints and manifests and into the generated C extractor, and a
table or model at another scale is refused (one line, exit 2, nothing written)."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest

from _synthetic import synthetic_table
from travkan_codegen.cli import main
from travkan_codegen.data.features import compute_features
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.data.readers import read_scan
from travkan_codegen.data.table import FeatureTable, load_table, save_table
from travkan_codegen.emit.features import render_features
from travkan_codegen.ir.lowering import ir_from_model
from travkan_codegen.ir.manifest import IR
from travkan_codegen.model.checkpoint import load_checkpoint

FACTOR = 256.0  # a power of two: channel * 256 and back by * (1 / 256) are exact in float32 and float64


@pytest.fixture(scope="module")
def roots(tmp_path_factory):
    """A simulated SemanticKITTI root and the same scans with the remission channel 256 times larger."""
    base = tmp_path_factory.mktemp("intensity")
    kitti = base / "kitti"
    assert main(["simulate", "--quiet", "--out", str(kitti), "--scans", "2", "--sequences", "00,01", "--seed", "5"]) == 0
    wide = base / "wide"
    shutil.copytree(kitti, wide)
    for path in sorted(wide.glob("sequences/*/velodyne/*.bin")):
        pts = np.fromfile(path, dtype="<f4").reshape(-1, 4)
        pts[:, 3] *= np.float32(FACTOR)
        pts.tofile(path)
    return kitti, wide


def features(*args: str) -> int:
    return main(["features", "--quiet", *args])


def test_256x_channel_gives_the_same_features_with_intensity_scale_256(roots, tmp_path):
    kitti, wide = roots
    assert features("--dataset", "semantickitti", "--root", str(kitti), "--out", str(tmp_path / "k.npz")) == 0
    assert features("--dataset", "semantickitti", "--root", str(wide), "--intensity-scale", "256",
                    "--out", str(tmp_path / "w.npz")) == 0
    assert features("--dataset", "semantickitti", "--root", str(wide), "--out", str(tmp_path / "raw.npz")) == 0
    a, b, raw = (load_table(tmp_path / f"{n}.npz") for n in ("k", "w", "raw"))
    np.testing.assert_array_equal(a.X, b.X)  # bit for bit
    np.testing.assert_array_equal(a.y, b.y)
    assert a.scales == {"rem": 1.0} and b.scales == {"rem": FACTOR} and raw.scales == {"rem": 1.0}
    rem = [i for i, n in enumerate(a.feature_names) if n.startswith("rem_")]
    assert not np.allclose(raw.X[:, rem], a.X[:, rem])  # without the flag the 256x channel is off-range
    assert float(raw.X[:, rem[1]].max()) > 10.0 >= 1.0 >= float(a.X[:, rem[1]].max())  # rem_max in [0, 1]


def test_generated_extractor_bakes_the_scale(roots):
    """The C extractor emitted at scale 256 and fed the 256x points computes KITTI's features: bit for
    bit the scale-1 extractor's in both paths, and the float64 path's intensity columns features.py's."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    from travkan_codegen.verify.feature_parity import build

    kitti, wide = roots
    scan = read_scan("semantickitti", next(iter(sorted(kitti.glob("sequences/00/velodyne/*.bin")))))
    scan_wide = read_scan("semantickitti", next(iter(sorted(wide.glob("sequences/00/velodyne/*.bin")))))
    one = build("tkscale1", PolarGrid(), "geom+remission")
    wide_c = build("tkscale256", PolarGrid(), "geom+remission", intensity_scales={"rem": FACTOR})
    for dtype in (np.float32, np.float64):
        r1 = one.features(one.points(scan.xyz, scan.remission, dtype=dtype))
        r256 = wide_c.features(wide_c.points(scan_wide.xyz, scan_wide.remission, dtype=dtype))
        np.testing.assert_array_equal(r1.valid, r256.valid)
        np.testing.assert_array_equal(r1.features, r256.features)
    ids, ref = compute_features(scan)
    rem = slice(22, 29)  # the intensity columns: the same float64 operations as features.py
    np.testing.assert_allclose(r256.features[ids][:, rem], ref[:, rem], rtol=1e-9, atol=1e-12)
    header = render_features("tkh", PolarGrid(), "geom+remission", None, {"rem": FACTOR})["tkh_features.h"]
    assert float(re.search(r"TKH_FEATURES_REMISSION_SCALE (\S+)\n", header).group(1)) == FACTOR


def test_readers_declare_their_scales(shared_data, tmp_path):
    nus = shared_data / "nuscenes-fixture" / "samples" / "LIDAR_TOP"
    scan = read_scan("nuscenes", next(iter(sorted(nus.glob("*.pcd.bin")))))
    assert scan.remission_scale == 255.0
    assert read_scan("semantickitti", next(iter(sorted(
        (shared_data / "semantickitti").glob("sequences/00/velodyne/*.bin"))))).remission_scale == 1.0


def test_pcd_fields_scales_and_override(tmp_path):
    from _clouds import write_pcd

    rng = np.random.default_rng(0)
    xyz = {n: rng.uniform(-20, 20, 500).astype(np.float32) for n in "xyz"}
    f32 = dict.fromkeys(["x", "y", "z", "intensity", "remission", "signal"], np.float32)
    for field, scale in (("intensity", 255.0), ("remission", 1.0)):
        write_pcd(tmp_path / f"{field}.pcd", {**xyz, field: rng.uniform(0, scale, 500).astype(np.float32)}, f32, "binary")
        assert read_scan("pcd", tmp_path / f"{field}.pcd").remission_scale == scale
    (tmp_path / "sig").mkdir()
    write_pcd(tmp_path / "sig" / "s.pcd", {**xyz, "signal": rng.uniform(0, 900, 500).astype(np.float32)}, f32, "binary")
    out = tmp_path / "t.npz"
    assert features("--dataset", "pcd", "--root", str(tmp_path / "sig"), "--unlabelled", "--intensity-field",
                    "signal", "--out", str(out)) == 2 and not out.exists()  # no declared scale for "signal"
    assert features("--dataset", "pcd", "--root", str(tmp_path / "sig"), "--unlabelled", "--intensity-field",
                    "signal", "--intensity-scale", "1000", "--out", str(out)) == 0
    assert load_table(out, min_rows=0).scales == {"rem": 1000.0}  # unlabelled: no cell kept


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "inf", "-inf"])
def test_bad_intensity_scale_is_one_line(roots, tmp_path, capsys, bad):
    kitti, _ = roots
    out = tmp_path / "t.npz"
    assert features("--dataset", "semantickitti", "--root", str(kitti), f"--intensity-scale={bad}", "--out", str(out)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--intensity-scale" in err[0] and not out.exists()


def test_scale_travels_through_table_checkpoint_manifest_and_c(tmp_path, capsys):
    train = synthetic_table(seed=1)
    train.scales = {"rem": 255.0}
    val = synthetic_table(seed=2)
    val.scales = {"rem": 255.0}
    save_table(train, tmp_path / "tr.npz")
    save_table(val, tmp_path / "va.npz")
    assert load_table(tmp_path / "tr.npz").scales == {"rem": 255.0}
    cfg = tmp_path / "tiny.toml"
    cfg.write_text("hidden = 3\nbatch_size = 2000\ngrid_update_epochs = 1\n[[stages]]\ngrid = 4\nepochs = 2\n")
    model_path = tmp_path / "m.pt"
    assert main(["train", "--quiet", "--train", str(tmp_path / "tr.npz"), "--val", str(tmp_path / "va.npz"),
                 "--config", str(cfg), "--out", str(model_path)]) == 0
    assert "remission / 255" in capsys.readouterr().out
    model = load_checkpoint(model_path)
    assert model.intensity_scales == {"rem": 255.0}
    ir = ir_from_model(model)
    assert IR.from_dict(ir.to_dict()).intensity_scales == {"rem": 255.0}
    out = tmp_path / "gen"
    assert main(["export", "--quiet", "--target", "c", "--form", "spline", "--model", str(model_path),
                 "--with-features", "--out", str(out)]) == 0
    macro = re.search(r"TRAVKAN_FEATURES_REMISSION_SCALE (\S+)\n", (out / "travkan_features.h").read_text())
    assert float(macro.group(1)) == 255.0
    # the same model on a KITTI-scale table: refused, unless both scales are declared right
    kitti_scale = synthetic_table(seed=3)
    save_table(kitti_scale, tmp_path / "te1.npz")
    capsys.readouterr()
    assert main(["evaluate", "--quiet", "--test", str(tmp_path / "te1.npz"), "--models", str(model_path),
                 "--json", str(tmp_path / "r.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "te1.npz" in err[0] and "remission / 1" in err[0] and not (tmp_path / "r.json").exists()
    assert main(["evaluate", "--quiet", "--cross-sensor", "--test", str(tmp_path / "te1.npz"), "--models",
                 str(model_path)]) == 0
    # symbolic and train refuse a table at another scale too
    assert main(["symbolic", "--quiet", "--model", str(model_path), "--data", str(tmp_path / "te1.npz"),
                 "--out", str(tmp_path / "l.json")]) == 2 and not (tmp_path / "l.json").exists()
    assert main(["train", "--quiet", "--train", str(tmp_path / "tr.npz"), "--val", str(tmp_path / "te1.npz"),
                 "--config", str(cfg), "--out", str(tmp_path / "m2.pt")]) == 2 and not (tmp_path / "m2.pt").exists()


def test_legacy_table_reads_as_scale_one(tmp_path):
    t = synthetic_table()
    with open(tmp_path / "old.npz", "wb") as fh:  # the format before scales were recorded
        np.savez(fh, X=t.X, y=t.y, feature_names=np.asarray(t.feature_names), frame_id=t.frame_id, cell_id=t.cell_id)
    assert load_table(tmp_path / "old.npz").scales == {"rem": 1.0}
    with open(tmp_path / "bad.npz", "wb") as fh:
        np.savez(fh, X=t.X, y=t.y, feature_names=np.asarray(t.feature_names), frame_id=t.frame_id, cell_id=t.cell_id,
                 intensity_channels=np.asarray(["rem"]), intensity_scales=np.asarray([-3.0]))
    with pytest.raises(Exception, match="bad.npz: intensity scale of remission is -3.0"):
        load_table(tmp_path / "bad.npz")
    geom = FeatureTable(t.X[:, :22], t.y, t.feature_names[:22], t.frame_id, t.cell_id, {"rem": 9.0})
    assert geom.scales == {}  # no intensity feature: no scale to keep


def test_channel_beyond_its_full_scale_warns(roots, tmp_path, capsys):
    _, wide = roots
    assert features("--dataset", "semantickitti", "--root", str(wide), "--out", str(tmp_path / "w.npz")) == 0
    err = capsys.readouterr().err
    assert "above its full scale 1" in err and "--intensity-scale" in err
