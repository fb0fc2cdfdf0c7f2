"""Every baseline trains on a small table, beats chance, and survives a save/load round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from _synthetic import synthetic_table

from travkan_codegen.errors import InputError
from travkan_codegen.evaluation.sizes import n_parameters
from travkan_codegen.model.baselines.mlp import MLP
from travkan_codegen.model.baselines.psvm import PSVM, PSVMConfig, _rbf_decision
from travkan_codegen.model.baselines.training import BASELINES
from travkan_codegen.model.baselines.transformer import FeatureTokenTransformer
from travkan_codegen.model.files import load_model, save_model
from travkan_codegen.model.metrics import roc_auc
from travkan_codegen.model.registry import SUFFIX, model_type
from travkan_codegen.model.scores import model_scores
from travkan_codegen.model.training import Stage, TrainConfig

CFG = TrainConfig(stages=(Stage(8, 12),), batch_size=512, seed=0)
OPTIONS = {
    "mlp": None,
    "mlp++": None,
    "transformer": {"d_model": 32, "n_layers": 1, "ff": 64},
    "psvm": {"max_samples": 600},
    "xgboost": {"n_estimators": 60},
}


@pytest.fixture(scope="module")
def tables():
    return synthetic_table(3, 400, 0), synthetic_table(1, 400, 1), synthetic_table(2, 400, 2)


@pytest.fixture(scope="module")
def trained(tables):
    train, val, _ = tables
    return {name: BASELINES[name](train, val, CFG, True, OPTIONS[name]) for name in BASELINES}


@pytest.mark.parametrize("name", list(BASELINES))
def test_baselines_train_beat_chance_and_round_trip(name, tables, trained, tmp_path):
    test = tables[2]
    model = trained[name]
    scores = model_scores(model, test)
    assert scores.shape == (len(test),) and np.isfinite(scores).all()
    assert roc_auc(test.y, scores) > 0.75
    path = tmp_path / f"m{SUFFIX[name]}"
    save_model(model, path)
    again = load_model(path)
    assert model_type(again) == name and again.feature_names == test.feature_names
    np.testing.assert_array_equal(model_scores(again, test), scores)
    assert n_parameters(again) == n_parameters(model) > 0


def test_baselines_mlp_is_literally_a_linear_stack(tables):
    """The paper's 'stacked linear layers': the whole MLP is one affine map (MLP++ is not)."""
    names = tables[0].feature_names
    x1, x2 = torch.randn(50, len(names)), torch.randn(50, len(names))
    mid = 0.3 * x1 + 0.7 * x2
    with torch.no_grad():
        for plus, affine in ((False, True), (True, False)):
            m = MLP(names, plus=plus).eval()
            got, want = m(mid), 0.3 * m(x1) + 0.7 * m(x2)
            assert torch.allclose(got, want, atol=1e-5) == affine
    widths = [layer.out_features for layer in MLP(names).net if isinstance(layer, torch.nn.Linear)]
    assert widths == [32, 64, 128, 256, 64, 2]
    assert sum(isinstance(layer, torch.nn.BatchNorm1d) for layer in MLP(names, plus=True).net) == 5


def test_baselines_transformer_default_size_matches_paper(tables):
    model = FeatureTokenTransformer(tables[0].feature_names)
    assert len(model.encoder.layers) == 6 and model.encoder.layers[0].self_attn.num_heads == 4
    assert model.encoder.layers[0].linear1.out_features == 1024
    assert 1.9e6 < n_parameters(model) < 2.1e6  # the paper's "2M"


def test_baselines_psvm_numpy_decision_equals_sklearn():
    from sklearn.svm import NuSVR

    rng = np.random.default_rng(3)
    x = rng.normal(size=(300, 5))
    t = np.where(x[:, 0] + 0.3 * rng.normal(size=300) > 0, 1.0, -1.0)
    svr = NuSVR(nu=0.2, C=1.0, gamma=0.08).fit(x, t)
    lv = {"sv": svr.support_vectors_, "dual": svr.dual_coef_[0], "intercept": svr.intercept_[0]}
    np.testing.assert_allclose(_rbf_decision(x, lv, 0.08, chunk=77), svr.predict(x), atol=1e-10)


def test_baselines_psvm_pyramid_inherits_predicted_labels(trained, tables):
    model = trained["psvm"]
    d = len(tables[0].feature_names)
    assert [lv["sv"].shape[1] for lv in model.levels] == [d, d + 1, d + 2]
    for l, lv in enumerate(model.levels[1:], start=1):
        assert set(np.unique(lv["sv"][:, d:])) <= {-1.0, 1.0}
    # The coarse-level labels matter: flipping them changes the fine decisions.
    fine = model.levels[-1]
    flipped = dict(fine, sv=np.column_stack([fine["sv"][:, :d], -fine["sv"][:, d:]]))
    changed = PSVM(model.feature_names, model.cfg, model.levels[:-1] + [flipped]).scores(tables[2])
    assert not np.allclose(changed, model.scores(tables[2]))


def test_baselines_psvm_score_does_not_depend_on_row_order(trained, tables):
    test = tables[2]
    perm = np.random.default_rng(0).permutation(len(test))
    np.testing.assert_allclose(trained["psvm"].scores(test.subset(perm)), trained["psvm"].scores(test)[perm])


def test_baselines_psvm_rejects_cells_outside_grid(trained, tables):
    bad = tables[2].subset(np.arange(5))
    bad.cell_id[:] = 64 * 128
    with pytest.raises(InputError, match="cell_id outside"):
        trained["psvm"].scores(bad)
    with pytest.raises(ValueError, match="do not nest"):
        PSVM.fit(tables[0], PSVMConfig(levels=((7, 16), (64, 128))))


def test_baselines_xgboost_without_early_stopping_keeps_all_trees(tables):
    train, val, _ = tables
    m = BASELINES["xgboost"](train, val, None, True, {"n_estimators": 25, "early_stopping_rounds": None})
    assert m.n_trees == 25 == m.booster.num_boosted_rounds()


@pytest.mark.parametrize("suffix,content,match", [
    (".json", "{not json", "not a JSON file"),
    (".json", json.dumps({"format": "something-else"}), "not a travkan-codegen XGBoost"),
    (".json", json.dumps({"format": "travkan-ir/1"}), "pass it with lite"),
    (".json", json.dumps({"format": "travkan-codegen/xgboost/1", "feature_names": ["a"], "n_trees": 1,
                          "booster": {"learner": 3}}), "incomplete or corrupt"),
    (".npz", "garbage", "incomplete or corrupt"),
    (".pt", "garbage", r"^models .*model\.pt: "),
    (".pkl", "x", "unknown model file type"),
])
def test_baselines_bad_model_files_are_input_errors(tmp_path, suffix, content, match):
    p = tmp_path / f"model{suffix}"
    p.write_text(content)
    with pytest.raises(InputError, match=match):
        load_model(p)


def test_baselines_psvm_file_with_wrong_shapes_is_refused(trained, tmp_path):
    p = tmp_path / "psvm.npz"
    save_model(trained["psvm"], p)
    with np.load(p) as z:
        arrays = dict(z)
    arrays["l1_sv"] = arrays["l1_sv"][:, :-1]
    np.savez(p, **arrays)
    with pytest.raises(InputError, match="inconsistent shapes"):
        load_model(p)


def test_baselines_save_needs_matching_suffix(trained, tmp_path):
    with pytest.raises(InputError, match="saved as a .json"):
        save_model(trained["xgboost"], tmp_path / "x.pt")


def test_baselines_unknown_option_is_input_error(tables):
    with pytest.raises(InputError, match="unknown option"):
        BASELINES["psvm"](tables[0], tables[1], None, True, {"bogus": 1})
