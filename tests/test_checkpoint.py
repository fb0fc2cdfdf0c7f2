"""Checkpoint round trip, refusal of corrupt and code-carrying files, and the train CLI."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import warnings

import numpy as np
import pytest
import torch
from test_training import synthetic_table

from travkan_codegen.cli import main
from travkan_codegen.data.table import check_feature_names, save_table
from travkan_codegen.errors import InputError
from travkan_codegen.model.checkpoint import load_checkpoint, model_sha256, save_checkpoint
from travkan_codegen.model.training import Stage, TrainConfig, build_travkan


@pytest.fixture()
def model():
    cfg = TrainConfig(hidden=4, stages=(Stage(6, 1),))
    m = build_travkan(["a", "b", "c", "d"], cfg)
    m.set_normalization(torch.randn(100, 4) * 3 + 1)
    m.update_grids(torch.randn(500, 4) * 3 + 1)
    return m.eval()


def test_round_trip_gives_identical_logits_and_hash(model, tmp_path):
    path = tmp_path / "m.pt"
    save_checkpoint(model, path, {"lr": 0.1})
    loaded = load_checkpoint(path)
    x = torch.randn(300, 4) * 4
    with torch.no_grad():
        assert torch.equal(model(x), loaded(x))
    assert model_sha256(loaded) == model_sha256(model) == model_sha256(loaded.double())
    assert loaded.train_config == {"lr": 0.1}


def test_hash_changes_with_any_weight(model):
    before = model_sha256(model)
    with torch.no_grad():
        model.layers[1].coef[0, 0, 0] += 1e-6
    assert model_sha256(model) != before


def test_corrupt_file_is_refused(model, tmp_path):
    path = tmp_path / "m.pt"
    save_checkpoint(model, path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match=r"m\.pt: not a valid travkan-codegen checkpoint"):
        load_checkpoint(path)
    path.write_bytes(b"hello")
    with pytest.raises(InputError, match="not a valid"):
        load_checkpoint(path)


class Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned > /dev/null",))


def test_pickle_carrying_code_is_refused(tmp_path):
    path = tmp_path / "evil.pt"
    torch.save({"format": "travkan-codegen/checkpoint/1", "payload": Evil()}, path)
    with pytest.raises(InputError, match="refused"):
        load_checkpoint(path)
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(Evil(), protocol=4))  # torch warns of protocol 4: no second line
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(InputError, match="raw.pt"):
            load_checkpoint(raw)
    assert caught == []


def test_foreign_and_mismatched_checkpoints_are_refused(model, tmp_path):
    path = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, path)
    with pytest.raises(InputError, match="not a travkan-codegen checkpoint"):
        load_checkpoint(path)
    good = tmp_path / "m.pt"
    save_checkpoint(model, good)
    obj = torch.load(good, weights_only=True)
    obj["state_dict"]["layers.0.coef"] = torch.zeros(1)
    torch.save(obj, path)
    with pytest.raises(InputError, match="does not match its metadata"):
        load_checkpoint(path)


@pytest.mark.parametrize("meta_json, match", [
    ("[1, 2]", "metadata is not a JSON object"),
    ('{"model_type": "psvm"}', "unknown model_type 'psvm'"),  # not a torch family: no checkpoint builder
    ('{"model_type": ["travkan"]}', r"unknown model_type \['travkan'\]"),
])
def test_checkpoint_metadata_must_name_a_torch_family(model, tmp_path, meta_json, match):
    path = tmp_path / "m.pt"
    save_checkpoint(model, path)
    obj = torch.load(path, weights_only=True)
    obj["meta_json"] = meta_json
    torch.save(obj, path)
    with pytest.raises(InputError, match=match):
        load_checkpoint(path)


@pytest.mark.parametrize("family", ["mlp", "mlp++", "transformer"])
def test_baseline_checkpoints_load_through_the_registry_alone(family, tmp_path):
    """The registry rebuilds every torch family; loading one imports no other family (xgboost)."""
    from travkan_codegen.model.registry import MODEL_TYPES

    names = ["a", "b", "c", "d"]
    built = MODEL_TYPES[family].from_meta({"model_type": family, "feature_names": names, "hidden": [3],
                                            "d_model": 8, "n_layers": 1, "n_heads": 2, "ff": 16, "dropout": 0.1})
    save_checkpoint(built, tmp_path / "m.pt")
    code = ("import sys; from travkan_codegen.model.checkpoint import load_checkpoint; "
            f"m = load_checkpoint({str(tmp_path / 'm.pt')!r}); "
            "assert 'xgboost' not in sys.modules; print(m.meta()['model_type'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == family


def test_feature_mismatch_is_named(model):
    with pytest.raises(InputError, match="expects 4 features, table has 3"):
        check_feature_names(model.feature_names, ["a", "b", "c"], "--data t.npz")
    with pytest.raises(InputError, match="feature 2 is 'x'"):
        check_feature_names(model.feature_names, ["a", "b", "x", "d"], "--data t.npz")


def test_train_cli_end_to_end_and_bad_input(tmp_path, capsys):
    save_table(synthetic_table(1500, 0), tmp_path / "tr.npz")
    save_table(synthetic_table(500, 1), tmp_path / "va.npz")
    cfg = tmp_path / "c.toml"
    cfg.write_text("hidden = 4\nbatch_size = 512\n[[stages]]\ngrid = 5\nepochs = 3\n[[stages]]\ngrid = 10\nepochs = 2\n")
    out = tmp_path / "m.pt"
    assert main(["train", "--train", str(tmp_path / "tr.npz"), "--val", str(tmp_path / "va.npz"),
                 "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    assert "bal.acc" in capsys.readouterr().out
    assert load_checkpoint(out).grid_size == 10
    missing = tmp_path / "nope.npz"
    proc = subprocess.run([sys.executable, "-m", "travkan_codegen", "train", "--train", str(missing), "--val",
                           str(tmp_path / "va.npz"), "--out", str(tmp_path / "x.pt")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "nope.npz" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.pt").exists()
    np.savez(tmp_path / "bad.npz", X=np.zeros((3, 2)))
    assert main(["train", "--train", str(tmp_path / "bad.npz"), "--val", str(tmp_path / "va.npz"),
                 "--out", str(tmp_path / "y.pt")]) == 2
    assert "missing y" in capsys.readouterr().err
