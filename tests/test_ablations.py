"""The ablation grid and feature-group slicing on a tiny table (the reduced CI grid, 2 x 2)."""

from __future__ import annotations

import runpy
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _synthetic import synthetic_table

from travkan_codegen.data.features import FEATURE_SETS, feature_names
from travkan_codegen.data.table import save_table
from travkan_codegen.errors import InputError
from travkan_codegen.evaluation import ablations as A
from travkan_codegen.model.metrics import METRIC_KEYS, as_percent, compute_metrics
from travkan_codegen.model.scores import model_scores
from travkan_codegen.model.training import PAPER_CONFIG, build_travkan, fit, load_config

REPO = Path(__file__).resolve().parents[1]
CI = REPO / "train" / "ablations" / "ci.toml"


@pytest.fixture(scope="module")
def full_tables():
    names = feature_names("full")
    return [synthetic_table(n, 250, s, names=names) for n, s in ((2, 0), (1, 1), (1, 2))]


def test_ablations_stages_replace_initial_grid():
    cfg = load_config(PAPER_CONFIG)  # 8 -> 40 -> 48
    assert [s.grid for s in A.stages_from(cfg, 30)] == [30, 40, 48]
    assert [s.grid for s in A.stages_from(cfg, 40)] == [40, 48]


def test_ablations_reduced_hidden_grid(full_tables):
    rows = A.hidden_grid(*full_tables, load_config(CI), hidden=(2, 4), grids=(3, 6))
    assert [(r["hidden"], r["grid"]) for r in rows] == [(2, 3), (2, 6), (4, 3), (4, 6)]
    d = len(full_tables[0].feature_names)
    # params of a [d, h, 2] KAN with G grid cells, k = 3: (d*h + 2h) * (G + 3 + 2)
    assert [r["params"] for r in rows] == [(d * h + 2 * h) * (g + 5) for h, g in ((2, 3), (2, 6), (4, 3), (4, 6))]
    # a row is the test metrics of the model that cell trains: retrain one cell directly and compare
    train, val, test = full_tables
    cfg = replace(load_config(CI), hidden=4, stages=A.stages_from(load_config(CI), 6))
    model = build_travkan(train.feature_names, cfg)
    fit(model, train, val, cfg, quiet=True)
    want = as_percent(compute_metrics(test.y, model_scores(model, test)))
    assert {k: rows[3][k] for k in METRIC_KEYS} == want
    assert all(r["roc_auc"] > 55.0 for r in rows)  # trained: column 0 carries the label (chance is 50)
    md = A.hidden_grid_markdown(rows).splitlines()
    assert len(md) == 2 + 4
    assert md[5] == "| 4 | 6 | " + " | ".join(f"{want[k]:.1f}" for k in METRIC_KEYS) + f" | {rows[3]['params']:,} |"


def test_ablations_feature_groups_slice_columns(full_tables):
    sliced = A.select_features(full_tables[0], FEATURE_SETS["geom"])
    cols = [full_tables[0].feature_names.index(n) for n in FEATURE_SETS["geom"]]
    np.testing.assert_array_equal(sliced.X, full_tables[0].X[:, cols])
    rows = A.feature_groups(*full_tables, load_config(CI), groups=("geom", "full"))
    assert [(r["group"], r["d"]) for r in rows] == [("geom", 22), ("full", 36)]
    h, g = load_config(CI).hidden, load_config(CI).stages[0].grid  # each group trains a [d, h, 2] KAN of its own
    assert [r["params"] for r in rows] == [(d * h + 2 * h) * (g + 5) for d in (22, 36)]
    assert all(set(METRIC_KEYS) <= set(r) and "note" not in r for r in rows)


def test_ablations_missing_channel_is_a_note_not_a_crash():
    tabs = [synthetic_table(1, 200, s) for s in range(3)]  # geom+remission only
    rows = A.feature_groups(*tabs, load_config(CI), groups=("full",))
    assert rows == [{"group": "full", "d": 36, "note": "not in this table (no such channel)"}]
    with pytest.raises(InputError, match="lacks feature"):
        A.select_features(tabs[0], FEATURE_SETS["full"])


def test_ablations_script_runs_ci_grid(full_tables, tmp_path, capsys):
    paths = []
    for name, t in zip(("tr", "va", "te"), full_tables):
        paths.append(tmp_path / f"{name}.npz")
        save_table(t, paths[-1])
    main = runpy.run_path(str(REPO / "train" / "ablations" / "feature_groups.py"))["main"]
    out = tmp_path / "groups.md"
    argv = ["--train", str(paths[0]), "--val", str(paths[1]), "--test", str(paths[2]), "--config", str(CI)]
    assert main(argv + ["--groups", "geom", "--out", str(out)]) == 0
    assert out.read_text().splitlines()[2].startswith("| geom | 22 |")
    assert main(argv + ["--groups", "bogus", "--out", str(tmp_path / "x.md")]) == 2
    assert "unknown group" in capsys.readouterr().err and not (tmp_path / "x.md").exists()
