"""``travkan-codegen evaluate``: the table, the JSON schema, the plots, and one-line errors (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _synthetic import synthetic_table

from travkan_codegen.cli import main
from travkan_codegen.data.features import feature_names
from travkan_codegen.data.table import save_table
from travkan_codegen.model.baselines.training import BASELINES
from travkan_codegen.model.files import load_model, save_model
from travkan_codegen.model.metrics import METRIC_KEYS, as_percent, compute_metrics
from travkan_codegen.model.registry import SUFFIX
from travkan_codegen.model.scores import model_scores
from travkan_codegen.model.training import Stage, TrainConfig


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("eval")
    train, val, test = synthetic_table(2, 300, 0), synthetic_table(1, 300, 1), synthetic_table(1, 400, 2)
    cfg = TrainConfig(stages=(Stage(8, 5),), batch_size=512)
    paths = {}
    for name, opts in (("mlp", None), ("xgboost", {"n_estimators": 30}), ("psvm", {"max_samples": 300})):
        model = BASELINES[name](train, val, cfg, True, opts)
        paths[name] = d / f"{name.replace('+', 'p')}{SUFFIX[name]}"
        save_model(model, paths[name])
    paths["test"] = d / "test.npz"
    save_table(test, paths["test"])
    paths["test_table"] = test
    return paths


def test_evaluate_writes_table_json_and_plots(files, tmp_path, capsys):
    models = ",".join(str(files[k]) for k in ("mlp", "xgboost", "psvm"))
    rc = main(["evaluate", "--test", str(files["test"]), "--models", models, "--json", str(tmp_path / "r.json"),
               "--md", str(tmp_path / "r.md"), "--plots", str(tmp_path / "plots")])
    assert rc == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith("| Model | Bal. Acc. | mIoU | F1 | ROC AUC | PR AUC |")
    data = json.loads((tmp_path / "r.json").read_text())
    assert list(data) == ["models"] and list(data["models"]) == ["MLP", "XGBoost", "P-SVM"]
    # Each row equals the metrics computed directly on that saved model's scores, in percent.
    test = files["test_table"]
    for key, label in (("mlp", "MLP"), ("xgboost", "XGBoost"), ("psvm", "P-SVM")):
        row = data["models"][label]
        assert list(row) == list(METRIC_KEYS)
        assert row == as_percent(compute_metrics(test.y, model_scores(load_model(files[key]), test))), label
    assert (tmp_path / "r.md").read_text() == out
    for png in ("roc.png", "pr.png"):
        assert (tmp_path / "plots" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_evaluate_same_family_twice_gets_distinct_rows(files, capsys):
    rc = main(["evaluate", "--test", str(files["test"]), "--models", f"{files['mlp']},{files['mlp']}"])
    assert rc == 0
    rows = [line.split("|")[1].strip() for line in capsys.readouterr().out.splitlines()[2:]]
    assert rows == ["MLP", "MLP (mlp)"]


def _table(tmp_path, n_rows=50, names=None, one_class=False):
    t = synthetic_table(1, max(n_rows, 10), 5, names=names)
    t = t.subset(np.arange(n_rows))
    if one_class:
        t.y[:] = 1
    p = tmp_path / "t.npz"
    save_table(t, p)
    return p


@pytest.mark.parametrize("case,match", [
    ("unknown_suffix", "unknown model file type"),
    ("missing_model", "no such file"),
    ("other_features", "model expects 29 features, table has 22"),
    ("empty", "the table is empty"),
    ("one_class", "single class"),
    ("no_models", "give at least one model"),
])
def test_evaluate_bad_input_is_one_line_exit_2(files, tmp_path, capsys, case, match):
    test, models = str(files["test"]), str(files["mlp"])
    if case == "unknown_suffix":
        (tmp_path / "m.onnx").write_text("x")
        models = str(tmp_path / "m.onnx")
    elif case == "missing_model":
        models = str(tmp_path / "absent.pt")
    elif case == "other_features":
        test = str(_table(tmp_path, names=feature_names("geom")))
    elif case == "empty":
        test = str(_table(tmp_path, n_rows=0))
    elif case == "one_class":
        test = str(_table(tmp_path, one_class=True))
    elif case == "no_models":
        models = ""
    out = tmp_path / "out.json"
    rc = main(["evaluate", "--test", test, "--models", models, "--json", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and match in err and "Traceback" not in err
    assert not out.exists()


def test_evaluate_ir_manifest_runs_through_generated_c(files, tmp_path, capsys):
    """--lite takes an IR manifest; a spline-form one must reproduce the torch model's metrics."""
    import torch

    from travkan_codegen.ir.lowering import ir_from_model
    from travkan_codegen.model.checkpoint import save_checkpoint
    from travkan_codegen.model.kan import TravKAN

    test = files["test_table"]
    kan = TravKAN(test.feature_names, hidden=3, grid_size=5)
    kan.set_normalization(torch.from_numpy(test.X))
    save_checkpoint(kan, tmp_path / "kan.pt")
    ir_from_model(kan).save(tmp_path / "spline.json")
    rc = main(["evaluate", "--test", str(files["test"]), "--models", str(tmp_path / "kan.pt"),
               "--lite", str(tmp_path / "spline.json"), "--json", str(tmp_path / "r.json")])
    assert rc == 0, capsys.readouterr().err
    rows = json.loads((tmp_path / "r.json").read_text())["models"]
    assert list(rows) == ["TravKAN", "TravKAN spline (C)"]
    assert rows["TravKAN"] == rows["TravKAN spline (C)"]


def test_evaluate_lite_with_other_features_is_refused(files, tmp_path, capsys):
    from travkan_codegen.ir.lowering import ir_from_model
    from travkan_codegen.model.kan import TravKAN

    ir_from_model(TravKAN(feature_names("geom"), hidden=2, grid_size=3)).save(tmp_path / "g.json")
    rc = main(["evaluate", "--test", str(files["test"]), "--lite", str(tmp_path / "g.json")])
    assert rc == 2 and "model expects 22 features" in capsys.readouterr().err
