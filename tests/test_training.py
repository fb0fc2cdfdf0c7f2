"""The training protocol on a synthetic problem with a known nonlinear boundary."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from travkan_codegen.data.table import FeatureTable
from travkan_codegen.errors import InputError
from travkan_codegen.model.training import (DEFAULT_CONFIG, PAPER_CONFIG, PruneConfig, Stage, TrainConfig, build_travkan,
                                           config_from_dict, fit, load_config)


def synthetic_table(n: int, seed: int) -> FeatureTable:
    """y = 1 inside a wavy band: x1 > sin(2 x0) - 0.5 x2^2 (x3 is noise, features on odd scales)."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (n, 4))
    y = (X[:, 1] > np.sin(2 * X[:, 0]) - 0.5 * X[:, 2] ** 2).astype(np.int8)
    X = X * np.array([1.0, 10.0, 0.1, 3.0]) + np.array([0.0, 5.0, -1.0, 2.0])
    return FeatureTable(X.astype(np.float32), y, ["a", "b", "c", "d"], np.array(["s"] * n), np.arange(n, dtype=np.int32))


def balanced_accuracy(model: torch.nn.Module, t: FeatureTable) -> float:
    with torch.no_grad():
        pred = model(torch.from_numpy(t.X)).argmax(1).numpy()
    return float(np.mean([(pred[t.y == c] == c).mean() for c in (0, 1)]))


FAST = TrainConfig(hidden=6, batch_size=512, lr=0.02, grid_update_epochs=3, early_stop_patience=6,
                   stages=(Stage(5, 25), Stage(10, 10)))


@pytest.fixture(scope="module")
def trained():
    train, val, test = synthetic_table(6000, 0), synthetic_table(2000, 1), synthetic_table(3000, 2)
    model = build_travkan(train.feature_names, FAST)
    result = fit(model, train, val, FAST, quiet=True)
    return model, result, test


def test_reaches_95_percent_balanced_accuracy(trained):
    model, _, test = trained
    assert balanced_accuracy(model, test) >= 0.95


def test_loss_decreases_across_stages_and_grid_is_refined(trained):
    model, result, _ = trained
    by_stage = {}
    for h in result.history:
        by_stage.setdefault(h["stage"], []).append(h["val_loss"])
    assert sorted(by_stage) == [0, 1]
    assert min(by_stage[0]) < by_stage[0][0]
    assert min(by_stage[1]) <= min(by_stage[0]) + 1e-3
    assert model.grid_size == 10 and model.layers[0].grid.shape == (4, 10 + 7)
    lrs = [h["lr"] for h in result.history if h["stage"] == 1]
    assert lrs[0] == pytest.approx(FAST.lr * FAST.refine_lr_scale)


def test_early_stopping_triggers_when_nothing_improves():
    train, val = synthetic_table(600, 3), synthetic_table(300, 4)
    cfg = TrainConfig(hidden=3, batch_size=256, lr=0.0, grid_update_epochs=0, early_stop_patience=3,
                      stages=(Stage(5, 40),))
    model = build_travkan(train.feature_names, cfg)
    result = fit(model, train, val, cfg, quiet=True)
    assert result.stopped_early == [True]
    assert len(result.history) == 4  # first epoch sets the best, three more without improvement


def test_baseline_module_trains_without_grid_machinery():
    train, val = synthetic_table(1000, 5), synthetic_table(300, 6)
    net = torch.nn.Sequential(torch.nn.Linear(4, 16), torch.nn.ReLU(), torch.nn.Linear(16, 2))
    cfg = TrainConfig(batch_size=128, stages=(Stage(8, 3),))
    result = fit(net, train, val, cfg, quiet=True)
    assert len(result.history) == 3 and all(h["grid"] == 0 for h in result.history)


def test_paper_config_is_the_paper_protocol():
    cfg = load_config(PAPER_CONFIG)
    assert (cfg.lr, cfg.weight_decay, cfg.batch_size) == (0.005, 1e-5, 30000)
    assert (cfg.plateau_factor, cfg.plateau_patience, cfg.early_stop_patience) == (0.5, 5, 10)
    assert cfg.stages == (Stage(8, 50), Stage(40, 30), Stage(48, 20)) and cfg.refine_lr_scale == 0.125
    assert cfg.sparsity == 0.0 and cfg.prune is None
    nested = load_config(PAPER_CONFIG.with_name("travkan-nested.toml"))
    assert [s.grid for s in nested.stages] == [8, 24, 48]


def test_default_recipe_is_the_paper_protocol_on_one_coarse_grid():
    cfg, paper = load_config(), load_config(PAPER_CONFIG)
    assert DEFAULT_CONFIG.name == "travkan-coarse.toml" and cfg.stages == (Stage(8, 100),)
    differ = {k for k, v in cfg.to_dict().items() if paper.to_dict()[k] != v}
    assert differ == {"stages"}
    sparse = load_config(DEFAULT_CONFIG.with_name("travkan-sparse.toml"))
    assert sparse.sparsity > 0 and {k for k, v in sparse.to_dict().items() if cfg.to_dict()[k] != v} == {"sparsity"}


def test_every_committed_recipe_loads():
    recipes = sorted(PAPER_CONFIG.parent.glob("*.toml")) + sorted(PAPER_CONFIG.parents[1].glob("ablations/recipes/*.toml"))
    assert len(recipes) >= 5
    for path in recipes:
        assert load_config(path).model == "travkan", path


def test_bad_config_is_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("lr = 0.1\nlearning_rate = 3\n")
    with pytest.raises(InputError, match="learning_rate"):
        load_config(bad)
    bad.write_text("lr = [")
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(bad)


@pytest.mark.slow
def test_nested_vs_paper_schedule_on_same_data(capsys):
    """Measures the paper's schedule and the nested one on one table (run with -m slow)."""
    train, val, test = synthetic_table(20000, 7), synthetic_table(5000, 8), synthetic_table(10000, 9)
    scores = {}
    for name in ("travkan.toml", "travkan-nested.toml"):
        cfg = load_config(PAPER_CONFIG.with_name(name)).with_overrides(hidden=8, batch_size=2048)
        model = build_travkan(train.feature_names, cfg)
        fit(model, train, val, cfg, quiet=True)
        scores[name] = balanced_accuracy(model, test)
    with capsys.disabled():
        print(f"\n[schedules] balanced accuracy: {scores}")
    assert all(v > 0.95 for v in scores.values())


@pytest.mark.parametrize("text,needle", [
    ("sparsity = -0.1", "sparsity = -0.1 must be >= 0"),
    ("sparsity = nan", "sparsity = nan must be a finite number"),
    ("sparsity_entropy = inf", "sparsity_entropy = inf must be a finite number"),
    ("sparsity_l1 = true", "sparsity_l1 = True must be a finite number"),
    ('sparsity = "0.1"', "sparsity = '0.1' must be a finite number"),
    ("hidden = 2.5", "hidden = 2.5 must be an integer"),
    ("plateau_factor = 1.0", "plateau_factor = 1.0 must be < 1"),
    ("[prune]\nedge_threshold = -1e-3", "edge_threshold = -0.001 must be >= 0"),
    ("[prune]\ndistill = nan", "distill = nan must be a finite number"),
    ("[prune]\nlr_scale = 0", "lr_scale = 0.0 must be > 0"),
    ("[prune]\ngrid = -1", "grid = -1 must be >= 0"),
    ("[prune]\ntemperature = 2", "unknown [prune] option(s) temperature"),
    ("prune = 3", "prune must be a [prune] table"),
    ("[[stages]]\ngrid = 0\nepochs = 3", "grid = 0 must be >= 1"),
    ("[[stages]]\ngrid = 8\nepochs = 3\nlr = 1", "each [[stages]] needs integer 'grid' and 'epochs'"),
])
def test_bad_recipe_value_is_named_with_key_and_file(tmp_path, text, needle):
    path = tmp_path / "recipe.toml"
    path.write_text(text + "\n")
    with pytest.raises(InputError) as exc:
        load_config(path)
    message = str(exc.value)
    assert needle in message and str(path) in message and "\n" not in message


def test_bad_sparsity_weight_exits_2_and_writes_nothing(tmp_path, capsys):
    from travkan_codegen.cli import main
    from travkan_codegen.data.table import save_table

    save_table(synthetic_table(300, 0), tmp_path / "tr.npz")
    save_table(synthetic_table(100, 1), tmp_path / "va.npz")
    recipe = tmp_path / "r.toml"
    recipe.write_text("sparsity = -1e-3\n")
    out = tmp_path / "m.pt"
    code = main(["train", "--train", str(tmp_path / "tr.npz"), "--val", str(tmp_path / "va.npz"), "--out", str(out),
                 "--config", str(recipe), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.count("\n") == 0 and "sparsity" in err and str(recipe) in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["r.toml", "tr.npz", "va.npz"]


def test_recipe_with_prune_table_round_trips_through_the_checkpoint_meta(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text("sparsity = 0.002\n[prune]\nepochs = 4\ndistill = 0.5\n[[stages]]\ngrid = 6\nepochs = 3\n")
    cfg = load_config(path)
    assert cfg.sparsity == 0.002 and cfg.prune == PruneConfig(epochs=4, distill=0.5)
    assert cfg.stages == (Stage(6, 3),)
    assert config_from_dict(cfg.to_dict(), "meta") == cfg
    assert cfg.with_overrides(hidden=3).prune == cfg.prune
