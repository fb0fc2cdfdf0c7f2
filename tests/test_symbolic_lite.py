"""The Lite pipeline on a small trained KAN: formula == CasADi == manifest == Lite, targets, no
silent drops, determinism, and the CLI's bad-input handling."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from _symbolic_model import synthetic_table, trained

from travkan_codegen.cli import main
from travkan_codegen.data.table import FeatureTable, save_table
from travkan_codegen.ir import reference
from travkan_codegen.ir.manifest import IR
from travkan_codegen.model.checkpoint import save_checkpoint
from travkan_codegen.symbolic import assemble
from travkan_codegen.symbolic.pipeline import extract, full_logits, run_pipeline, to_ir

BUDGET = 0.2


@pytest.fixture(scope="module")
def kan():
    return trained()


@pytest.fixture(scope="module")
def lite_ir(kan):
    model, train, test = kan
    return run_pipeline(model, train, "--data", BUDGET, test=test)


def _probe(ir: IR, test: FeatureTable) -> np.ndarray:
    """Test cells plus inputs far outside every edge domain (clip and spline zero regions)."""
    z, _ = reference.normalize(ir.normalization, test.X[:400])
    rng = np.random.default_rng(3)
    far = rng.uniform(-ir.normalization.clip, ir.normalization.clip, (100, z.shape[1]))
    return np.concatenate([z, far])


def test_formula_casadi_and_manifest_agree(kan, lite_ir):
    _, _, test = kan
    ir = IR.from_dict(json.loads(lite_ir.to_json()))  # through the JSON round trip
    z = _probe(ir, test)
    ref, _ = reference.forward_normalized(ir, z)
    exprs, syms = assemble.logit_exprs(ir)
    sym = np.array(assemble.lambdify(syms, exprs)(*z.T)).T
    fn = assemble.casadi_function(ir)
    cas = np.array(fn(z.T)).T
    # absolute on the cells; relative far out, where symbolic edges extrapolate to large values
    scale = np.maximum(1.0, np.abs(ref))
    assert np.abs(sym - ref)[:400].max() <= 1e-10 and np.abs(cas - ref)[:400].max() <= 1e-10
    assert (np.abs(sym - ref) / scale).max() <= 1e-10 and (np.abs(cas - ref) / scale).max() <= 1e-10


def test_agreement_target_on_held_out_split(kan, lite_ir):
    model, _, test = kan
    lite, _ = reference.forward(lite_ir, test.X)
    full = full_logits(model, test.X)
    agreement = np.mean(lite.argmax(1) == full.argmax(1))
    assert agreement >= 0.995
    cmp_ = lite_ir.report["lite_vs_full"]
    assert cmp_["split"] == "--test" and cmp_["agreement"] == pytest.approx(agreement)
    assert cmp_["roc_auc"]["drop_points"] <= 0.5 and cmp_["pr_auc"]["drop_points"] <= 0.5


def test_lite_forward_equals_its_manifest(kan):
    """The in-memory Lite's NumPy forward (families evaluated in groups) and the IR evaluator on the
    manifest written from it (expr strings parsed by sympy) are two evaluations of one model."""
    model, train, test = kan
    lite = extract(model, train, "--data", BUDGET)
    ir = to_ir(lite, model, {})
    probe = np.concatenate([test.X[:500], _far_raw(ir)])
    want = lite.logits(probe)
    got, _ = reference.forward(ir, probe)
    assert np.abs(got - want).max() <= 1e-10 * max(1.0, np.abs(want).max())


def _far_raw(ir: IR) -> np.ndarray:
    """Raw rows whose normalised values cover [-clip, clip] (the clip and spline-zero regions)."""
    n = ir.normalization
    z = np.random.default_rng(4).uniform(-n.clip - 1, n.clip + 1, (100, ir.n_in))
    return np.asarray(n.mean) + z * np.asarray(n.std)


def test_every_edge_accounted_for(kan, lite_ir):
    model, _, _ = kan
    report = lite_ir.report
    for li, layer in enumerate(lite_ir.layers):
        pairs = sorted((e.i, e.j) for e in layer.edges)
        assert pairs == sorted((i, j) for i in range(layer.in_dim) for j in range(layer.out_dim))
        pruned = {(e.i, e.j) for e in layer.edges if e.kind == "pruned"}
        listed = {(p["i"], p["j"]) for p in report["pruned"] if p["layer"] == li}
        assert pruned == listed
        splines = {(e.i, e.j) for e in layer.edges if e.kind == "spline"}
        assert splines == {(p["i"], p["j"]) for p in report["spline_kept"] if p["layer"] == li}
    assert sum(report["families"].values()) == sum(len(layer.edges) for layer in lite_ir.layers)
    assert report["ops"]["sympy_cse"] > 0 and report["ops"]["casadi_cse"] > 0


def test_all_spline_lite_equals_the_torch_model(kan):
    model, train, test = kan
    ir = run_pipeline(model, train, "--data", 1e-9)
    assert set(ir.report["families"]) <= {"spline", "pruned"}
    full = full_logits(model, test.X)
    assert np.abs(reference.forward(ir, test.X)[0] - full).max() <= 1e-10


def test_same_inputs_give_identical_bytes(kan, lite_ir):
    model, train, test = kan
    again = run_pipeline(model, train, "--data", BUDGET, test=test)
    assert again.to_json() == lite_ir.to_json()


@pytest.fixture(scope="module")
def files(kan, tmp_path_factory):
    model, train, test = kan
    d = tmp_path_factory.mktemp("sym")
    save_checkpoint(model, d / "model.pt")
    save_table(train, d / "train.npz")
    save_table(test, d / "test.npz")
    return d


def _run(capsys, *argv) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


def test_cli_feature_mismatch(files, capsys):
    t = synthetic_table(200, 5)
    save_table(FeatureTable(t.X[:, :3], t.y, t.feature_names[:3], t.frame_id, t.cell_id), files / "three.npz")
    code, err = _run(capsys, "symbolic", "--model", str(files / "model.pt"), "--data", str(files / "three.npz"),
                     "--out", str(files / "x.json"), "--quiet")
    assert code == 2 and "three.npz" in err and "features" in err
    assert not (files / "x.json").exists()


def test_cli_too_few_rows(files, capsys):
    save_table(synthetic_table(20, 6), files / "tiny.npz")
    code, err = _run(capsys, "symbolic", "--model", str(files / "model.pt"), "--data", str(files / "tiny.npz"),
                     "--out", str(files / "x.json"), "--quiet")
    assert code == 2 and "tiny.npz" in err and "rows" in err


def test_cli_non_finite_edge_samples(kan, files, capsys):
    import copy

    bad = copy.deepcopy(kan[0])
    with torch.no_grad():
        bad.layers[1].coef[0, 0, 3] = float("inf")
    save_checkpoint(bad, files / "bad.pt")
    code, err = _run(capsys, "symbolic", "--model", str(files / "bad.pt"), "--data", str(files / "train.npz"),
                     "--out", str(files / "x.json"), "--quiet")
    assert code == 2 and "train.npz" in err and "non-finite" in err


def test_cli_bad_budget_and_missing_model(files, capsys):
    code, err = _run(capsys, "symbolic", "--model", str(files / "model.pt"), "--data", str(files / "train.npz"),
                     "--out", str(files / "x.json"), "--budget", "-1")
    assert code == 2 and "--budget" in err
    code, err = _run(capsys, "symbolic", "--model", str(files / "nope.pt"), "--data", str(files / "train.npz"),
                     "--out", str(files / "x.json"))
    assert code == 2 and "nope.pt" in err


def test_cli_symbolic_then_explain(files, capsys, tmp_path):
    out = files / "lite.json"
    code = main(["symbolic", "--model", str(files / "model.pt"), "--data", str(files / "train.npz"), "--test",
                 str(files / "test.npz"), "--out", str(out), "--budget", "1.0", "--quiet"])
    printed = capsys.readouterr().out
    assert code == 0 and out.is_file()
    assert "families:" in printed and "ROC AUC" in printed and "casadi cse" in printed
    ir = IR.from_json(out)
    code = main(["explain", "--model", str(files / "model.pt"), "--lite", str(out), "--data", str(files / "test.npz"),
                 "--out", str(tmp_path / "ex")])
    assert code == 0
    kept = [e for layer in ir.layers for e in layer.edges if e.kind != "pruned"]
    pngs = sorted((tmp_path / "ex").glob("*.png"))
    assert len(pngs) == len(kept)
    report = (tmp_path / "ex" / "report.md").read_text()
    assert "Feature ranking" in report and "Bias" in report and "height_range" in report
