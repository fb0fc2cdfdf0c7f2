"""The Lite pipeline on a small trained KAN: the constraint search (held on validation, a looser
constraint gives a smaller Lite, refusal, --best-effort, frames held out without --val), margin
form, formula == CasADi == manifest == Lite, no silent drops, determinism, the grouped formula,
and the CLI's bad-input handling."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import sympy
import torch
from _symbolic_model import synthetic_table, trained
from irfixtures import lite_ir as fixture_lite
from test_expr_tree import relabel

from travkan_codegen.cli import main
from travkan_codegen.data.table import FeatureTable, save_table
from travkan_codegen.ir import reference
from travkan_codegen.ir.manifest import IR
from travkan_codegen.model.checkpoint import save_checkpoint
from travkan_codegen.model.deployment import model_threshold
from travkan_codegen.model.metrics import balanced_accuracy, roc_auc
from travkan_codegen.symbolic import assemble
from travkan_codegen.symbolic.explain import grouped_formula
from travkan_codegen.symbolic.model_arrays import margin_layer, model_arrays
from travkan_codegen.symbolic.pipeline import SymbolicOptions, extract, full_margin, run_pipeline, to_ir
from travkan_codegen.symbolic.search import Constraint


@pytest.fixture(scope="module")
def kan():
    model, train, test = trained()
    return model, train, synthetic_table(1000, 1), test


@pytest.fixture(scope="module")
def result(kan):
    model, train, val, test = kan
    return run_pipeline(model, train, SymbolicOptions(), val, test)


@pytest.fixture(scope="module")
def lite_ir(result):
    return result[0]


def _probe(ir: IR, test: FeatureTable) -> np.ndarray:
    """Test cells plus inputs far outside every edge domain (clip region)."""
    z, _ = reference.normalize(ir.normalization, test.X[:400])
    rng = np.random.default_rng(3)
    far = rng.uniform(-ir.normalization.clip, ir.normalization.clip, (100, z.shape[1]))
    return np.concatenate([z, far])


def test_margin_form_is_exact(kan):
    """phi_j1 - phi_j0 as one spline edge per hidden node reproduces logit1 - logit0."""
    model, _, _, test = kan
    layers, norm = model_arrays(model)
    z, _ = reference.normalize(norm, test.X)
    h = layers[0].forward(z)
    got = margin_layer(layers[1]).forward(h)[:, 0]
    want = layers[1].forward(h) @ np.array([-1.0, 1.0])
    assert margin_layer(layers[1]).coef.shape[1] == 1
    assert np.abs(got - want).max() <= 1e-12 * max(1.0, np.abs(want).max())
    assert np.abs(got - full_margin(model, test.X)).max() <= 1e-10 * max(1.0, np.abs(want).max())


def test_constraint_holds_on_validation_and_the_front_is_reported(kan, result):
    model, _, val, _ = kan
    ir, outcome = result
    assert outcome.met and ir.output == "margin"
    rep = ir.report
    chosen = rep["chosen"]
    assert chosen["meets"] and chosen["val_roc_auc_drop"] <= 0.5 and chosen["val_balanced_accuracy_drop"] <= 1.0
    # the drops are those of the manifest itself on the validation table, each model at its own
    # threshold (the Lite under the default out-of-domain policy)
    fm = full_margin(model, val.X)
    full_auc, full_bal = 100 * roc_auc(val.y, fm), 100 * balanced_accuracy(val.y, fm > model_threshold(model))
    y, flags = reference.forward(ir, val.X)
    auc = 100 * roc_auc(val.y, y[:, 1] - y[:, 0])
    bal = 100 * balanced_accuracy(val.y, reference.traversable(y[:, 1] - y[:, 0], flags, ir.threshold))
    assert chosen["val_roc_auc_drop"] == pytest.approx(full_auc - auc, abs=1e-9)
    assert chosen["val_balanced_accuracy_drop"] == pytest.approx(full_bal - bal, abs=1e-9)
    front = rep["front"]
    assert len(front) >= 3 and chosen in front and front[0]["pruned_edges"] == sum(len(la.edges) for la in ir.layers)
    assert all(not p["meets"] or (p["params"], p["c_cost"]) >= (chosen["params"], chosen["c_cost"]) for p in front)
    assert {"params", "c_ops", "spline_edges", "val_roc_auc_drop", "val_balanced_accuracy_drop"} <= set(chosen)
    assert rep["n_params"]["total"] == chosen["params"] and rep["lite_vs_full"]["split"] == "test"
    assert rep["validation"]["source"] == "val" and rep["validation"]["rows"] == len(val)


def test_a_looser_constraint_gives_a_smaller_lite(kan, lite_ir):
    model, train, val, _ = kan
    loose = extract(model, train, SymbolicOptions(Constraint(5.0, 10.0)), val)
    tight = run_pipeline(model, train, SymbolicOptions(Constraint(0.05, 0.1), best_effort=True), val)[0]
    sizes = [sum(len(f.params) + (f.ppoly.n_params if f.ppoly else 0) for la in loose.layers for f in la.fits),
             lite_ir.report["n_params"]["total"], tight.report["n_params"]["total"]]
    assert sizes[0] < sizes[1] <= sizes[2]


def test_formula_casadi_and_manifest_agree(kan, lite_ir):
    _, _, _, test = kan
    ir = IR.from_dict(json.loads(lite_ir.to_json()))  # through the JSON round trip
    z = _probe(ir, test)
    ref, _ = reference.forward_normalized(ir, z)
    exprs, syms = assemble.logit_exprs(ir)
    sym = np.array(assemble.lambdify(syms, exprs)(*z.T)).T
    cas = np.array(assemble.casadi_function(ir)(z.T)).T
    scale = np.maximum(1.0, np.abs(ref))
    assert (np.abs(sym - ref) / scale).max() <= 1e-10 and (np.abs(cas - ref) / scale).max() <= 1e-10


def test_lite_forward_equals_its_manifest(kan):
    """The in-memory Lite's NumPy forward (families in groups, piecewise cubics padded) and the IR
    evaluator on the manifest written from it are two evaluations of one model."""
    model, train, val, test = kan
    lite = extract(model, train, SymbolicOptions(budget=0.05), val)
    ir = to_ir(lite, model, {})
    n = ir.normalization
    far = np.asarray(n.mean) + np.random.default_rng(4).uniform(-n.clip - 1, n.clip + 1, (100, ir.n_in)) * np.asarray(n.std)
    probe = np.concatenate([test.X[:500], far])
    want = lite.logits(probe)
    got, _ = reference.forward(ir, probe)
    assert np.abs(got - want).max() <= 1e-10 * max(1.0, np.abs(want).max())


def test_every_edge_accounted_for(lite_ir):
    report = lite_ir.report
    for li, layer in enumerate(lite_ir.layers):
        pairs = sorted((e.i, e.j) for e in layer.edges)
        assert pairs == sorted((i, j) for i in range(layer.in_dim) for j in range(layer.out_dim))
        pruned = {(e.i, e.j) for e in layer.edges if e.kind == "pruned"}
        assert pruned == {(p["i"], p["j"]) for p in report["pruned"] if p["layer"] == li}
        pieces = {(e.i, e.j) for e in layer.edges if e.kind == "ppoly"}
        assert pieces == {(p["i"], p["j"]) for p in report["spline_kept"] if p["layer"] == li}
        assert not layer.edges_of("spline") and layer.grids == ()
    assert sum(report["families"].values()) == sum(len(layer.edges) for layer in lite_ir.layers)
    assert report["ops"]["sympy_cse"] > 0 and report["ops"]["casadi_cse"] > 0


def test_same_inputs_give_identical_bytes_for_any_number_of_workers(kan, lite_ir):
    model, train, val, test = kan
    again = run_pipeline(model, train, SymbolicOptions(jobs=2), val, test)[0]
    assert again.to_json() == lite_ir.to_json()


def test_grouped_formula_is_the_lite_on_one_page(lite_ir):
    text = grouped_formula(lite_ir)
    lines = text.splitlines()
    assert lines[2] == "m =" and any(ln.startswith("  b (bias): ") for ln in lines)
    assert len(lines) <= 60 and max(map(len, lines)) <= 400
    assert re.search(r"^  L \(linear, \d+\): ", text, re.M)


@pytest.mark.parametrize("labels", ["as fitted", "custom or wrong"])
def test_grouped_formula_evaluates_to_the_margin(labels):
    """At full precision the printed formula (hidden nodes behind nonlinear output edges substituted)
    is the manifest's margin inside every edge's fitted range (where the formula is what the Lite
    computes): nothing is lost or double-counted by the grouping. It reads the expressions, so labels
    that say "custom" or name another family change nothing."""
    ir = fixture_lite(margin=True, n_spline=0, seed=7)
    if labels != "as fitted":
        wrong = relabel(ir)
        assert grouped_formula(wrong, digits=17) == grouped_formula(ir, digits=17)
        ir = wrong
    text = grouped_formula(ir, digits=17)
    names = {f"z[{f}]": f"z_{k}" for k, f in enumerate(ir.model.feature_names)}

    def node(name: str) -> str:
        block = text.split(f"\n{name} =\n", 1)[1].split("\n\n", 1)[0]
        exprs = [ln.split(": ", 1)[1] for ln in block.splitlines() if ln.startswith("  ")]
        return "(" + " + ".join(exprs) + ")"

    expr = node("m")
    for j in sorted(set(re.findall(r"\bh(\d+)\b", expr)), key=int):
        expr = re.sub(rf"\bh{j}\b", node(f"h{j}"), expr)
    for k, v in names.items():
        expr = expr.replace(k, v)
    syms = sympy.symbols(f"z_0:{ir.n_in}")
    fn = sympy.lambdify(syms, sympy.sympify(expr, locals={s.name: s for s in syms}), "numpy")
    z = np.random.default_rng(0).uniform(-2, 2, (2000, ir.n_in))
    y, flags = reference.forward_normalized(ir, z)
    inside = (flags & reference.FLAG_OUT_OF_GRID) == 0
    assert inside.sum() >= 100
    assert np.abs(fn(*z[inside].T) - (y[inside, 1] - y[inside, 0])).max() <= 1e-9


# -- the CLI ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def files(kan, tmp_path_factory):
    model, train, val, test = kan
    d = tmp_path_factory.mktemp("sym")
    save_checkpoint(model, d / "model.pt")
    for name, t in (("train", train), ("val", val), ("test", test)):
        save_table(t, d / f"{name}.npz")
    return d


def _run(capsys, files, *argv) -> tuple[int, str, str]:
    base = ["symbolic", "--model", str(files / "model.pt"), "--data", str(files / "train.npz"), "--quiet"]
    code = main(base + list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_refuses_when_nothing_meets_and_best_effort_writes_the_closest(files, capsys):
    out = files / "none.json"
    code, _, err = _run(capsys, files, "--val", str(files / "val.npz"), "--out", str(out), "--max-params", "8")
    assert code == 2 and not out.exists()
    assert len(err.strip().splitlines()) == 1 and "closest" in err and "parameters" in err and "drop" in err
    code, printed, _ = _run(capsys, files, "--val", str(files / "val.npz"), "--out", str(out), "--max-params", "8",
                            "--best-effort")
    assert code == 0 and out.is_file() and "best effort" in printed
    rep = IR.from_json(out).report
    assert rep["constraint"] == {"max_roc_auc_drop_points": 0.5, "max_balanced_accuracy_drop_points": 1.0,
                                 "max_params": 8, "max_unsafe_percent": 1.0, "met": False, "best_effort": True}
    assert rep["chosen"]["params"] <= 8


def test_cli_without_val_holds_out_whole_frames(files, capsys):
    out = files / "frames.json"
    code, printed, _ = _run(capsys, files, "--out", str(out), "--max-auc-drop", "5", "--max-balacc-drop", "10")
    assert code == 0 and "frames held out" in printed
    rep = IR.from_json(out).report
    train = np.load(files / "train.npz")
    frames = sorted(set(train["frame_id"].astype(str)))
    held = frames[4::5]
    assert rep["validation"]["rows"] == int(np.isin(train["frame_id"].astype(str), held).sum())
    assert f"{len(held)} of {len(frames)} frames held out" in rep["validation"]["source"]


@pytest.mark.parametrize("argv, needle", [
    (["--max-auc-drop", "nan"], "--max-auc-drop"), (["--max-auc-drop", "-0.1"], "--max-auc-drop"),
    (["--max-balacc-drop", "inf"], "--max-balacc-drop"), (["--max-params", "0"], "--max-params"),
    (["--budget", "-1"], "--budget"), (["--jobs", "0"], "--jobs"),
])
def test_cli_bad_arguments(files, capsys, argv, needle):
    out = files / "bad.json"
    code, _, err = _run(capsys, files, "--out", str(out), *argv)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1 and not out.exists()


def _bad_val(files, name: str, table: FeatureTable) -> str:
    path = files / f"{name}.npz"
    save_table(table, path)
    return str(path)


def test_cli_bad_validation_tables(files, capsys):
    val = synthetic_table(300, 9)
    one = FeatureTable(val.X, np.ones_like(val.y), val.feature_names, val.frame_id, val.cell_id)
    empty = val.subset(np.arange(0))
    other = FeatureTable(val.X[:, :3], val.y, val.feature_names[:3], val.frame_id, val.cell_id)
    for name, table, needle in (("one", one, "class"), ("empty", empty, "the table is empty"), ("other", other, "features")):
        path = _bad_val(files, name, table)
        out = files / "x.json"
        code, _, err = _run(capsys, files, "--val", path, "--out", str(out))
        assert code == 2 and path in err and needle in err and not out.exists(), err


def test_cli_data_of_one_frame_needs_val(files, capsys):
    t = synthetic_table(400, 8)
    one = FeatureTable(t.X, t.y, t.feature_names, np.full(len(t), "only"), t.cell_id)
    path = _bad_val(files, "oneframe", one)
    code = main(["symbolic", "--model", str(files / "model.pt"), "--data", path, "--out", str(files / "x.json"),
                 "--quiet"])
    assert code == 2 and "--val" in capsys.readouterr().err


def test_cli_feature_mismatch(files, capsys):
    t = synthetic_table(200, 5)
    save_table(FeatureTable(t.X[:, :3], t.y, t.feature_names[:3], t.frame_id, t.cell_id), files / "three.npz")
    code = main(["symbolic", "--model", str(files / "model.pt"), "--data", str(files / "three.npz"),
                 "--out", str(files / "x.json"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "three.npz" in err and "features" in err
    assert not (files / "x.json").exists()


def test_cli_too_few_rows(files, capsys):
    save_table(synthetic_table(20, 6), files / "tiny.npz")
    code = main(["symbolic", "--model", str(files / "model.pt"), "--data", str(files / "tiny.npz"),
                 "--val", str(files / "val.npz"), "--out", str(files / "x.json"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "tiny.npz" in err and "rows" in err


def test_cli_non_finite_edge_samples(kan, files, capsys):
    import copy

    bad = copy.deepcopy(kan[0])
    with torch.no_grad():
        bad.layers[1].coef[0, 0, 3] = float("inf")
    save_checkpoint(bad, files / "bad.pt")
    code = main(["symbolic", "--model", str(files / "bad.pt"), "--data", str(files / "train.npz"),
                 "--val", str(files / "val.npz"), "--out", str(files / "x.json"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "bad.pt" in err and "NaN or Inf in layers.1.coef" in err  # refused when loaded


def test_cli_missing_model(files, capsys):
    code = main(["symbolic", "--model", str(files / "nope.pt"), "--data", str(files / "train.npz"),
                 "--out", str(files / "x.json")])
    assert code == 2 and "nope.pt" in capsys.readouterr().err


def test_cli_symbolic_then_explain(files, capsys, tmp_path):
    out = files / "lite.json"
    code = main(["symbolic", "--model", str(files / "model.pt"), "--data", str(files / "train.npz"), "--val",
                 str(files / "val.npz"), "--test", str(files / "test.npz"), "--out", str(out), "--budget", "0.05",
                 "--quiet"])
    printed = capsys.readouterr().out
    assert code == 0 and out.is_file()
    assert "families:" in printed and "ROC AUC" in printed and "casadi cse" in printed
    ir = IR.from_json(out)
    assert main(["explain", "--lite", str(out)]) == 0
    assert capsys.readouterr().out == grouped_formula(ir)
    code = main(["explain", "--model", str(files / "model.pt"), "--lite", str(out), "--data", str(files / "test.npz"),
                 "--out", str(tmp_path / "ex")])
    assert code == 0
    kept = [e for layer in ir.layers for e in layer.edges if e.kind != "pruned"]
    assert len(sorted((tmp_path / "ex").glob("*.png"))) == len(kept)
    report = (tmp_path / "ex" / "report.md").read_text()
    assert "Feature ranking" in report and "b (bias)" in report and "m =" in report
    assert main(["explain", "--lite", str(out), "--out", str(tmp_path / "ex2")]) == 2
    assert "--model and --data" in capsys.readouterr().err


def test_cli_explain_reads_expressions_not_labels(files, lite_ir, capsys, tmp_path):
    """A valid manifest whose labels are "custom" (or name a family the expression is not) is explained
    exactly as the one the symbolic stage wrote: same formula, same plots, same feature ranking."""
    texts = {}
    for name, ir in (("fitted", lite_ir), ("relabelled", relabel(lite_ir))):
        ir.save(tmp_path / f"{name}.json")
        code = main(["explain", "--model", str(files / "model.pt"), "--lite", str(tmp_path / f"{name}.json"),
                     "--data", str(files / "test.npz"), "--out", str(tmp_path / name)])
        assert code == 0
        texts[name] = (capsys.readouterr().out.split("\nwrote ")[0], (tmp_path / name / "report.md").read_text(),
                       sorted(p.name for p in (tmp_path / name).glob("*.png")))
    assert {e.family for layer in relabel(lite_ir).layers for e in layer.edges_of("symbolic")} == {"custom", "linear"}
    formula, report, plots = texts["relabelled"]
    assert formula == texts["fitted"][0] and plots == texts["fitted"][2] and plots
    assert report.split("## Feature ranking")[1] == texts["fitted"][1].split("## Feature ranking")[1]
