"""The package face: the README's "Python" block runs end to end, the CLI verbs are the API's functions
under their flags (parameter ``a_b`` is flag ``--a-b``, both ways), refusals name the parameter in Python
and the flag on the command line, help(tk) and docs/api.md list the API."""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import os
import pydoc
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from _hostile import write_model_and_lite, write_table

import travkan_codegen as tk
from travkan_codegen import api
from travkan_codegen.cli import build_parser, main

REPO = Path(__file__).resolve().parents[1]


def _python_block() -> str:
    text = (REPO / "README.md").read_text()
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.fixture(scope="module")
def readme(tmp_path_factory):
    """The README's block, run as written in a fresh folder; its names for the tests below."""
    folder = tmp_path_factory.mktemp("readme")
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        names: dict = {}
        exec(compile(_python_block(), "README.md", "exec"), names)  # noqa: S102 (the repository's own README)
    finally:
        os.chdir(cwd)
    return folder, names


def test_readme_python_block_is_ten_lines_of_the_package_face_only():
    lines = [ln for ln in _python_block().splitlines() if ln.strip()]
    assert len(lines) <= 10 and lines[0] == "import travkan_codegen as tk"
    assert not any("import" in ln for ln in lines[1:]) and "travkan_codegen." not in _python_block()


def test_readme_block_simulates_trains_extracts_exports_and_compiles(readme):
    folder, ns = readme
    lite, X = ns["lite"], ns["X"]
    assert (folder / "scans" / "sequences" / "08" / "velodyne").is_dir()
    assert sorted(p.name for p in (folder / "generated").iterdir()) == ["travkan_lite.c", "travkan_lite.h"]
    assert isinstance(ns["model"], tk.Model) and isinstance(lite, tk.Lite) and len(X) > 100
    assert lite.n_params == lite.report["n_params"]["total"]
    compiled = tk.compile(lite)
    p = compiled.predict_proba(X)
    assert p.shape == (len(X), 2) and np.allclose(p.sum(1), 1.0)
    assert np.abs(p - lite.predict_proba(X)).max() < 1e-10
    f32 = tk.compile(lite, precision="f32").predict_proba(X)
    assert 0 < np.abs(f32 - p).max() < 1e-3  # the float32 entry point: close, not the same bits
    margin = lite.scores(X)
    clear = np.abs(margin - lite.threshold) > 1e-4  # float32 C against the float64 reference
    for ood in ("unknown", "decide"):
        assert (tk.compile(lite, ood=ood).predict(X)[clear] == lite.predict(X, ood)[clear]).all()
    assert (lite.predict(X, "decide") == (margin > lite.threshold)).all()


def test_model_and_lite_probabilities_are_their_margins(readme):
    _, ns = readme
    model, lite, X = ns["model"], ns["lite"], ns["X"][:500]
    for obj in (model, lite):
        p = obj.predict_proba(X)
        assert np.allclose(p[:, 1], 1.0 / (1.0 + np.exp(-obj.scores(X))), rtol=0, atol=1e-12)
    assert (model.predict(X) == (model.scores(X) > model.threshold)).all()
    agree = np.mean(model.predict(X) == lite.predict(X, "decide"))  # each at its own threshold
    assert agree > 0.9, agree
    with pytest.raises(tk.InputError, match=r"^X: expected feature rows of shape \[n, 29\]"):
        lite.predict_proba(X[:, :5])


def test_export_verify_and_load_round_trip(readme, tmp_path):
    _, ns = readme
    model, lite = ns["model"], ns["lite"]
    files = tk.export(model, target="numpy", out=tmp_path / "g")
    assert [p.name for p in files] == ["travkan_spline.py"]
    report = tk.verify(model, lite, data=ns["parts"]["test"], max_cells=300)
    assert report.ok and len(report.rows) > 10 and "lite C f64 vs sympy expression" in report.table()
    # by content, not by suffix: a checkpoint named .json, a manifest named .pt
    model.save(tmp_path / "m.pt")
    lite.save(tmp_path / "l.json")
    shutil.copy(tmp_path / "m.pt", tmp_path / "model.json")
    shutil.copy(tmp_path / "l.json", tmp_path / "lite.pt")
    again, lite_again = tk.load(tmp_path / "model.json"), tk.load(tmp_path / "lite.pt")
    assert isinstance(again, tk.Model) and isinstance(lite_again, tk.Lite)
    X = ns["X"][:200]
    assert np.array_equal(again.predict_proba(X), model.predict_proba(X))
    assert lite_again.ir.to_json() == lite.ir.to_json()


def test_a_lite_from_another_model_is_refused_by_verify(readme, tmp_path):
    _, ns = readme
    write_model_and_lite(tmp_path)
    with pytest.raises(tk.InputError, match="^lite: manifest is from another model"):
        tk.verify(ns["model"], tmp_path / "lite.json")


# -- the CLI is the API under its flags ----------------------------------------------------------
NOT_FLAGS = {"progress", "warn", "on_point", "on_sequence", "grid", "model_or_lite"}  # callbacks, objects
VERBS = {  # verb -> (function, flags the verb has beyond the function's parameters, and why)
    "simulate": (api.simulate, {"quiet"}),  # no progress bar
    "features": (api.features, {"quiet", "shard_rows", "rings", "sectors", "r_min", "r_max", "min_points"}),
    "train": (api.train, set()),
    "symbolic": (api.symbolic, {"quiet"}),
    "export": (api.export, {"quiet", "form", "model", "lite"}),  # the verb resolves model_or_lite from files
    "verify": (api.verify, set()),
}


def _flags(verb: str) -> set[str]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {a.dest for a in sub.choices[verb]._actions if a.option_strings and a.dest != "help"}


@pytest.mark.parametrize("verb", sorted(VERBS))
def test_every_parameter_is_the_verbs_flag_and_every_flag_a_parameter(verb):
    fn, extra = VERBS[verb]
    params = set(inspect.signature(fn).parameters) - NOT_FLAGS
    flags = _flags(verb)
    assert params <= flags, f"parameters without a flag: {sorted(params - flags)}"
    assert flags - params == extra, f"flags the API lacks: {sorted(flags - params - extra)}"
    grid = inspect.signature(tk.PolarGrid).parameters
    assert verb != "features" or set(grid) <= flags


def test_feature_shards_has_the_flags_of_features_beside_shard_rows():
    assert set(inspect.signature(api.feature_shards).parameters) - NOT_FLAGS == _flags("features") - {
        "quiet", "rings", "sectors", "r_min", "r_max", "min_points"}


def test_a_refusal_names_the_parameter_in_python_and_the_flag_in_the_cli(tmp_path, capsys, monkeypatch):
    write_table(tmp_path / "t.npz")
    missing = tmp_path / "missing.npz"
    with pytest.raises(tk.InputError, match=f"^train {re.escape(str(missing))}: no such file$"):
        tk.train(missing, tmp_path / "t.npz")
    with pytest.raises(tk.InputError, match=r"^max_auc_drop -1\.0: must be a finite number >= 0"):
        tk.symbolic("m.pt", "t.npz", max_auc_drop=-1.0)
    with pytest.raises(tk.InputError, match="^with_features: the feature extractor exists for target c only"):
        tk.export(tk.load(write_model_and_lite(tmp_path) / "lite.json"), target="numpy", with_features=True,
                  out=tmp_path / "g")
    with pytest.raises(tk.InputError, match=f"^path {re.escape(str(tmp_path))}: no such file$"):
        tk.load(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["train", "--train", "missing.npz", "--val", "t.npz", "--out", "m.pt", "--quiet"]) == 2
    assert capsys.readouterr().err == "travkan-codegen: error: --train missing.npz: no such file\n"
    assert main(["symbolic", "--model", "m.pt", "--data", "t.npz", "--out", "l.json", "--max-auc-drop", "-1"]) == 2
    assert "error: --max-auc-drop -1.0: must be a finite number >= 0" in capsys.readouterr().err
    # the deep modules, called directly, name the parameter too: only the CLI spells flags
    from travkan_codegen.model.training import load_config

    with pytest.raises(tk.InputError, match="^config "):
        load_config(missing)


def test_a_worker_process_names_parameters_as_its_parent_does(tmp_path, capsys):
    """features with jobs=2 reads scans in spawned workers: their refusal spells the parameter as the caller."""
    tk.simulate(tmp_path / "s", scans=2, seed=0)
    shutil.rmtree(tmp_path / "s" / "sequences" / "00" / "labels")
    with pytest.raises(tk.InputError, match="pass unlabelled to build a table with y = 0"):
        tk.features("semantickitti", tmp_path / "s", jobs=2)
    assert main(["features", "--dataset", "semantickitti", "--root", str(tmp_path / "s"), "--jobs", "2",
                 "--out", str(tmp_path / "t.npz"), "--quiet"]) == 2
    assert "pass --unlabelled to build a table with y = 0" in capsys.readouterr().err  # the workers' flag
    table = tk.features("semantickitti", tmp_path / "s", jobs=2, unlabelled=True)
    assert len(table) > 0 and not table.y.any()


# -- help(tk) and docs/api.md ---------------------------------------------------------------------
def test_help_lists_every_name_with_a_one_line_summary():
    text = pydoc.render_doc(tk, renderer=pydoc.plaintext)
    summary = tk.__doc__
    for name in tk.__all__:
        assert re.search(rf"\b{name}\b", text), name
        obj = getattr(tk, name)
        assert (obj.__doc__ or "").strip(), f"{name} has no docstring"
        if inspect.isfunction(obj):
            assert f"tk.{name}(" in summary, f"{name} is missing from the package docstring's list"
            assert ">>> " in obj.__doc__, f"{name}'s docstring has no example"
    assert set(tk.__all__) == set(api.__all__) and all(hasattr(api, n) for n in tk.__all__)


def test_docs_api_md_is_the_docstrings():
    spec = importlib.util.spec_from_file_location("api_doc", REPO / "scripts" / "api_doc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (REPO / "docs" / "api.md").read_text() == mod.document(), "docs/api.md is stale (scripts/api_doc.py --write)"


def test_importing_the_package_does_not_load_the_stages():
    """The CLI and every stage module import travkan_codegen first: the API loads on first use only."""
    import subprocess
    import sys

    code = "import sys, travkan_codegen; print(json.dumps(sorted(m for m in sys.modules if m.startswith('travkan'))))"
    out = subprocess.run([sys.executable, "-c", "import json; " + code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == ["travkan_codegen"]
