"""`travkan-codegen export` / `verify`: outputs, determinism, refusals (exit 2, one line, nothing written)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch
from irfixtures import lite_ir

from travkan_codegen.cli import main
from travkan_codegen.emit import inputs
from travkan_codegen.model.checkpoint import model_sha256, save_checkpoint
from travkan_codegen.model.kan import TravKAN

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model_files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    torch.manual_seed(0)
    m = TravKAN([f"f{i}" for i in range(6)], hidden=5, grid_size=8, k=3)
    X = torch.randn(500, 6) * 2 + 1
    m.set_normalization(X)
    m.update_grids(X)
    save_checkpoint(m, tmp / "model.pt")
    lite_ir(widths=(6, 5, 2), G=8, sha=model_sha256(m)).save(tmp / "lite.json")
    lite_ir(widths=(6, 5, 2), G=8, sha="f" * 64).save(tmp / "other.json")
    (tmp / "corrupt.pt").write_bytes(b"not a checkpoint")
    return tmp


def run(argv, capsys):
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_export_spline_c_and_numpy(tmp_path, model_files, capsys):
    for target, expect in (("c", {"travkan_spline.c", "travkan_spline.h"}), ("numpy", {"travkan_spline.py"})):
        rc, out, err = run(["export", "--target", target, "--form", "spline", "--model", model_files / "model.pt",
                            "--out", tmp_path], capsys)
        assert rc == 0, err
        assert expect <= {p.name for p in tmp_path.iterdir()}
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_export_is_byte_deterministic(tmp_path, model_files, capsys):
    outs = []
    for sub in ("a", "b"):
        args = ["export", "--target", "c", "--form", "lite", "--model", model_files / "model.pt", "--lite",
                model_files / "lite.json", "--out", tmp_path / sub, "--name", "det_model"]
        assert run(args, capsys)[0] == 0
        outs.append({p.name: p.read_bytes() for p in (tmp_path / sub).iterdir()})
    assert outs[0] == outs[1] and set(outs[0]) == {"det_model.c", "det_model.h"}


@pytest.mark.parametrize("name", ["int", "9x", "a-b", "x y", "static", "é"])
def test_bad_name_refused(tmp_path, model_files, capsys, name):
    rc, out, err = run(["export", "--target", "c", "--form", "spline", "--model", model_files / "model.pt", "--name", name,
                        "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "--name" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_manifest_from_another_model_refused(tmp_path, model_files, capsys):
    rc, _, err = run(["export", "--target", "c", "--model", model_files / "model.pt", "--lite", model_files / "other.json",
                      "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "another model" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("model, needle", [("absent.pt", "no such file"), ("corrupt.pt", "corrupt")])
def test_bad_model_refused(tmp_path, model_files, capsys, model, needle):
    rc, _, err = run(["export", "--target", "c", "--form", "spline", "--model", model_files / model, "--out",
                      tmp_path / "o"], capsys)
    assert rc == 2 and needle in err and str(model_files / model) in err
    assert not (tmp_path / "o").exists()


def test_out_that_is_a_file_refused(tmp_path, model_files, capsys):
    (tmp_path / "f").write_text("x")
    rc, _, err = run(["export", "--target", "c", "--form", "spline", "--model", model_files / "model.pt", "--out",
                      tmp_path / "f"], capsys)
    assert rc == 2 and "--out" in err and (tmp_path / "f").read_text() == "x"


def test_corrupt_manifest_refused(tmp_path, model_files, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "travkan-ir/1"}')
    rc, _, err = run(["export", "--target", "numpy", "--lite", bad, "--out", tmp_path / "o"], capsys)
    assert rc == 2 and str(bad) in err


def test_missing_default_model_is_a_clear_error(tmp_path, model_files, capsys, monkeypatch):
    """An install without the packaged model (or manifest) says so in one line and writes nothing."""
    empty = tmp_path / "no_default"
    empty.mkdir()
    monkeypatch.setattr(inputs, "default_model_dir", lambda: empty)
    rc, _, err = run(["export", "--target", "c", "--form", "spline", "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "no default model is packaged" in err and len(err.strip().splitlines()) == 1
    rc, _, err = run(["export", "--target", "numpy", "--form", "lite", "--model", model_files / "model.pt",
                      "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "--lite: not given and no default manifest is packaged" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_verify_passes_on_a_trained_shape_model(model_files, capsys):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    rc, out, err = run(["verify", "--model", model_files / "model.pt", "--lite", model_files / "lite.json"], capsys)
    assert rc == 0, out + err
    assert "verify: PASS" in out and "lite C f64 vs sympy expression" in out and "C f64 vs torch f64" in out


def test_export_with_features_writes_the_extractor_beside_the_model(tmp_path):
    from travkan_codegen.cli import main
    from travkan_codegen.data.features import feature_names
    from travkan_codegen.model.checkpoint import save_checkpoint
    from travkan_codegen.model.kan import TravKAN

    model = TravKAN(feature_names(), hidden=3, grid_size=5)
    save_checkpoint(model, tmp_path / "m.pt")
    out = tmp_path / "gen"
    assert main(["export", "--target", "c", "--form", "spline", "--model", str(tmp_path / "m.pt"), "--out", str(out),
                 "--with-features", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["travkan_features.c", "travkan_features.h",
                                                     "travkan_spline.c", "travkan_spline.h"]
    assert "travkan_features_classify_scan" in (out / "travkan_features.h").read_text()
    assert main(["export", "--target", "numpy", "--form", "spline", "--model", str(tmp_path / "m.pt"),
                 "--out", str(tmp_path / "np"), "--with-features"]) == 2
    assert not (tmp_path / "np").exists()
