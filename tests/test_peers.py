"""The embedded peers (evaluation/peers.py): tl2cgen's C equals xgboost's margin and emlearn's C equals
scikit-learn's probability on one frame's cells; their runners time one batch call; without the optional
extra they say how to install it. Timing lives in tests/bench only."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from _synthetic import synthetic_table

from travkan_codegen.evaluation import peers
from travkan_codegen.evaluation.runners import FRAME_CELLS, NotMeasured, frame_of, peer_runner, tree_depths, xgb_runner
from travkan_codegen.model.baselines.xgb import XGBConfig, XGBModel
from travkan_codegen.verify.cffi_build import FLAGS_PARITY, WARN_FLAGS

SKIP = {p: f"{p} not installed (optional peer: {peers.EXTRA})" for p in ("tl2cgen", "treelite", "emlearn")}


def _require(package: str) -> None:
    """Skip without the package; imported through ``peers.require`` (which keeps numpy's error handling)."""
    try:
        peers.require(package)
    except NotMeasured as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def tables():
    train = synthetic_table(n_frames=3, cells=800, seed=21, noise=1.0)
    val = synthetic_table(n_frames=1, cells=800, seed=22, noise=1.0)
    frame = frame_of(synthetic_table(n_frames=1, cells=FRAME_CELLS, seed=23), FRAME_CELLS)
    return train, val, frame


@pytest.fixture(scope="module")
def forest(tables):
    """Early stopping keeps fewer trees than were boosted, so using only those is checked too."""
    train, val, _ = tables
    model = XGBModel.fit(train, val, XGBConfig(n_estimators=200, early_stopping_rounds=5))
    assert model.n_trees < model.booster.num_boosted_rounds()
    return model


@pytest.fixture(scope="module")
def tl2cgen_peer(forest):
    for package in ("tl2cgen", "treelite"):
        _require(package)
    return peers.tl2cgen_xgboost(forest)


@pytest.fixture(scope="module")
def mlp(tables):
    train, val, _ = tables
    return peers.train_mlp_peer(train, val, hidden=(8, 4), max_epochs=40, patience=3)


@pytest.fixture(scope="module")
def emlearn_peer(mlp):
    _require("emlearn")
    return peers.emlearn_mlp(mlp)


def _strict_compile(c_path, include_dirs=()):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    cmd = ["gcc", *FLAGS_PARITY, *WARN_FLAGS, *(a for d in include_dirs for a in ("-I", str(d))), "-c", str(c_path),
           "-o", "/dev/null"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stderr}"


def test_tl2cgen_c_equals_xgboost_margin(tables, forest, tl2cgen_peer):
    X = tables[2].X.copy()
    X[::7, 1] = np.nan  # missing: each split's default branch, in xgboost and in the C alike
    ref = peers.xgboost_margin(forest, X)
    out = tl2cgen_peer.outputs(X)
    assert out.shape == (FRAME_CELLS,) and np.isfinite(out).all()
    np.testing.assert_allclose(out, ref, rtol=1e-5, atol=1e-5)
    all_rounds = forest.booster.inplace_predict(X, predict_type="margin")  # the trees past the best iteration
    assert np.abs(all_rounds - ref).max() > 1e-3
    assert np.array_equal(tl2cgen_peer.scores(X) > 0, ref > 0)
    assert tl2cgen_peer.n_params == forest.n_parameters() > 0 and tl2cgen_peer.size_bytes > 0
    assert tl2cgen_peer.extra["trees"] == forest.n_trees


def test_tl2cgen_glue_is_strict_c(tl2cgen_peer):
    _strict_compile(tl2cgen_peer.sources / "peer_tl2cgen.c")


def test_mlp_peer_keeps_its_best_epoch(tables, mlp):
    train = tables[0]
    assert 1 <= mlp.epochs <= 40 and mlp.clf.t_ == mlp.epochs * len(train)  # samples seen by the kept weights
    assert mlp.n_parameters() == train.n_features * 8 + 8 + 8 * 4 + 4 + 4 + 1
    np.testing.assert_allclose(mlp.z(train.X).mean(axis=0), 0.0, atol=1e-3)


def test_emlearn_c_equals_sklearn_probability(tables, mlp, emlearn_peer):
    X = tables[2].X
    ref = mlp.proba(X)
    out = emlearn_peer.outputs(X)
    assert out.shape == (FRAME_CELLS,) and ((0 <= out) & (out <= 1)).all()
    np.testing.assert_allclose(out, ref, atol=1e-4)  # emlearn prints weights with 6 decimals
    assert np.mean((emlearn_peer.scores(X) > 0) == (ref > 0.5)) > 0.995
    assert emlearn_peer.n_params == mlp.n_parameters() and emlearn_peer.size_bytes > 0


def test_a_frame_of_another_width_is_refused_before_the_c_reads_it(tables, tl2cgen_peer, emlearn_peer):
    for peer in (tl2cgen_peer, emlearn_peer):
        with pytest.raises(ValueError, match=f"expects rows of {peer.n_in} features"):
            peer.bind(tables[2].X[:, :-1])


def test_emlearn_c_rejects_a_row_emlearns_network_does_not_take(tables, emlearn_peer):
    mean, inv_std, d = emlearn_peer.leading
    narrow = dataclasses.replace(emlearn_peer, leading=(mean, inv_std, d - 1), n_in=d - 1)
    with pytest.raises(RuntimeError, match="peer_emlearn_f32_batch rejected"):
        narrow.outputs(np.ascontiguousarray(tables[2].X[:, : d - 1]))


def test_emlearn_convert_leaves_the_working_dir_alone(tmp_path, monkeypatch, mlp, emlearn_peer):
    monkeypatch.chdir(tmp_path)
    again = peers.emlearn_mlp(mlp)
    assert list(tmp_path.iterdir()) == [] and again.sources == emlearn_peer.sources


def test_importing_a_peer_keeps_numpys_error_handling(emlearn_peer):
    """emlearn's import sets numpy.seterr(all='raise') process-wide; ``require`` undoes it (a fresh
    process, where the import really runs)."""
    code = ("import numpy as np; from travkan_codegen.evaluation import peers; before = np.geterr(); "
            "peers.require('emlearn'); assert np.geterr() == before, np.geterr()")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert np.geterr()["under"] != "raise"  # nor did building the peer in this process change it


def test_emlearn_glue_is_strict_c(emlearn_peer):
    _strict_compile(emlearn_peer.sources / "peer_emlearn.c")


def test_peer_runner_times_one_batch_over_the_frame(tables, tl2cgen_peer, emlearn_peer):
    frame = tables[2]
    for peer in (tl2cgen_peer, emlearn_peer):
        runner = peer_runner(peer, frame)
        out = runner.fn()
        np.testing.assert_array_equal(out, peer.outputs(frame.X))
        assert runner.name == peer.name and runner.n_params == peer.n_params and runner.size_bytes == peer.size_bytes


@pytest.mark.parametrize("package", ["tl2cgen", "emlearn"])
def test_missing_peer_says_how_to_install(monkeypatch, forest, mlp, package):
    monkeypatch.setitem(sys.modules, package, None)  # import fails as if not installed
    build = {"tl2cgen": lambda: peers.tl2cgen_xgboost(forest), "emlearn": lambda: peers.emlearn_mlp(mlp)}[package]
    with pytest.raises(NotMeasured) as err:
        build()
    assert str(err.value) == SKIP[package]


def test_xgb_runner_says_how_many_trees_and_how_deep(tables):
    train, val, frame = tables
    model = XGBModel.fit(train, val, XGBConfig(n_estimators=12, max_depth=3, early_stopping_rounds=None))
    runner = xgb_runner(model, frame)
    trees = json.loads(bytes(model.booster.save_raw(raw_format="json")))["learner"]["gradient_booster"]["model"]["trees"]

    def depth(left, right, node=0):
        return 0 if left[node] == -1 else 1 + max(depth(left, right, left[node]), depth(left, right, right[node]))

    expected = [depth(t["left_children"], t["right_children"]) for t in trees]
    assert tree_depths(model).tolist() == expected and max(expected) <= 3
    assert runner.extra["trees_at_max_depth"] == sum(d == 3 for d in expected)
    assert runner.label == "XGBoost 12x3 (xgboost predict)" and runner.extra["early_stopping"] is False
    assert np.asarray(runner.fn()).shape == (FRAME_CELLS,)
