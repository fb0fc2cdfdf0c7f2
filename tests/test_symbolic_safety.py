"""The symbolic stage's safety check: the Lite decides at its own threshold, chosen on
validation by the parent's rule and raised where the probe cells (outside the training domain,
shifted tables) need it, so that it says go where its parent says stop on at most --max-unsafe
percent of them; a shifted table sharpens the check."""

from __future__ import annotations

import numpy as np
import pytest
from _symbolic_model import NAMES, synthetic_table, trained

from travkan_codegen.cli import main
from travkan_codegen.data.table import FeatureTable, save_table
from travkan_codegen.ir import reference
from travkan_codegen.ir.lowering import extrapolation
from travkan_codegen.ir.manifest import IR
from travkan_codegen.model.checkpoint import save_checkpoint
from travkan_codegen.model.deployment import model_threshold
from travkan_codegen.model.threshold import choose_threshold
from travkan_codegen.symbolic.pipeline import SymbolicOptions, full_margin, run_pipeline
from travkan_codegen.symbolic.probes import PUSH, Probes, pushed
from travkan_codegen.symbolic.search import Constraint


@pytest.fixture(scope="module")
def kan():
    model, train, test = trained()
    return model, train, synthetic_table(1500, 5), test


def shifted(n: int, seed: int) -> FeatureTable:
    """Cells of another 'sensor': the same features, the slope doubled and the density thinned."""
    t = synthetic_table(n, seed)
    X = t.X.copy()
    X[:, 1] *= 2.0
    X[:, 2] *= 0.3
    return FeatureTable(X, t.y, t.feature_names, t.frame_id, t.cell_id)


def test_pushed_probes_leave_the_domain_one_input_at_a_time(kan):
    model = kan[0]
    dom = extrapolation(model).domain
    z = np.zeros((4 * len(NAMES), len(NAMES)))
    zp = pushed(z, dom, 5.0)
    changed = zp != z
    assert (changed.sum(axis=1) == 1).all() and (changed.argmax(axis=1) == np.arange(len(z)) % len(NAMES)).all()
    lo, hi = np.asarray(dom.lo), np.asarray(dom.hi)
    col = np.arange(len(z)) % len(NAMES)
    v = zp[np.arange(len(z)), col]
    beyond = np.where(v > hi[col], v - hi[col], lo[col] - v)
    assert ((beyond > 0) | (np.abs(v) == 5.0)).all() and (beyond <= PUSH + 1e-12).all()
    assert (v > hi[col]).any() and (v < lo[col]).any()


def test_the_lite_is_never_less_safe_than_its_parent_on_the_probes(kan):
    """At the chosen point: the manifest's threshold is the Lite's own; on the probes (pushed rows and
    a shifted table), recomputed here from the manifest and the torch model, the Lite says go where
    the parent says stop on at most max_unsafe percent; the threshold is the validation rule's unless
    the report says it was raised, and then no lower threshold would meet the bound."""
    model, train, val, test = kan
    shift = shifted(2000, 7)
    constraint = Constraint(max_auc_drop=2.0, max_balacc_drop=3.0, max_unsafe=1.0)
    ir, outcome = run_pipeline(model, train, SymbolicOptions(constraint, shift=(("shifted", shift),)), val)
    rep = ir.report
    assert ir.threshold == rep["threshold"]["lite"] == outcome.point.threshold
    assert rep["threshold"]["parent"] == model_threshold(model)
    domain = extrapolation(model).domain
    zv = reference.normalize(ir.normalization, val.X)[0]
    zs = reference.normalize(ir.normalization, shift.X)[0]
    parts = [("pushed", pushed(zv, domain, ir.normalization.clip)), ("shifted", zs)]
    probes = Probes.build(parts, lambda z: full_margin_of(model, z), domain)
    y, flags = reference.forward_normalized(ir, probes.z)
    lite_margin = y[:, 1] - y[:, 0]
    unsafe = probes.unsafe(lite_margin, ir.threshold, model_threshold(model))
    assert 100 * unsafe.mean() <= 1.0 + 1e-9
    assert abs(100 * unsafe.mean() - rep["probes"]["unsafe_percent"]) < 1e-6
    assert set(rep["probes"]["sources"]) == {"validation rows, one input pushed past the domain", "shifted"}
    yv, fv = reference.forward_normalized(ir, zv)
    rule = choose_threshold(val.y, yv[:, 1] - yv[:, 0]).threshold
    if rep["threshold"]["raised_for_probes"]:
        assert ir.threshold > rule
        below = float(np.nextafter(np.float32(ir.threshold), np.float32(-np.inf)))
        assert 100 * probes.unsafe(lite_margin, below, model_threshold(model)).mean() > 1.0
    else:
        assert ir.threshold == rule
    assert rep["constraint"]["max_unsafe_percent"] == 1.0 and rep["chosen"]["probe_unsafe_percent"] <= 1.0


def full_margin_of(model, z: np.ndarray) -> np.ndarray:
    import torch

    with torch.no_grad():
        logits = model.double().forward_normalized(torch.as_tensor(z)).numpy()
    model.float()
    return logits[:, 1] - logits[:, 0]


def test_a_tighter_bound_raises_the_threshold_or_grows_the_lite(kan):
    """--max-unsafe 0 leaves no probe cell Lite-go-parent-stop: the search pays for it with a higher
    threshold (or a larger Lite) than the default bound of 1 %."""
    model, train, val, _ = kan
    loose = run_pipeline(model, train, SymbolicOptions(Constraint(2.0, 3.0, max_unsafe=100.0)), val)[1].point
    tight = run_pipeline(model, train, SymbolicOptions(Constraint(2.0, 3.0, max_unsafe=0.0)), val)[1].point
    assert tight.unsafe == 0.0 <= loose.unsafe
    assert tight.threshold > loose.threshold or tight.params > loose.params


def test_lite_vs_full_at_their_own_thresholds(kan):
    model, train, val, test = kan
    ir, outcome = run_pipeline(model, train, SymbolicOptions(Constraint(2.0, 3.0)), val, test)
    cmp_ = ir.report["lite_vs_full"]
    y, _ = reference.forward(ir, test.X.astype(np.float64))
    lite_go = y[:, 1] - y[:, 0] > ir.threshold
    full_go = full_margin(model, test.X) > model_threshold(model)
    assert cmp_["agreement"] == pytest.approx(np.mean(lite_go == full_go))
    assert cmp_["lite_go_full_stop_percent"] == pytest.approx(100 * np.mean(lite_go & ~full_go))


# -- the CLI ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def files(kan, tmp_path_factory):
    model, train, val, _ = kan
    d = tmp_path_factory.mktemp("safety")
    save_checkpoint(model, d / "model.pt")
    save_table(train, d / "train.npz")
    save_table(val, d / "val.npz")
    save_table(shifted(1000, 9), d / "shift.npz")
    t = synthetic_table(300, 3)
    save_table(FeatureTable(t.X[:, :3], t.y, t.feature_names[:3], t.frame_id, t.cell_id), d / "other.npz")
    return d


def _symbolic(files, *argv) -> list[str]:
    return ["symbolic", "--model", str(files / "model.pt"), "--data", str(files / "train.npz"), "--val",
            str(files / "val.npz"), "--quiet", "--max-auc-drop", "2", "--max-balacc-drop", "3", *argv]


def test_cli_shift_val_joins_the_probes(files, capsys):
    out = files / "lite.json"
    assert main(_symbolic(files, "--shift-val", str(files / "shift.npz"), "--out", str(out))) == 0
    printed = capsys.readouterr().out
    assert "probes (Lite go, full model stop)" in printed and f"--shift-val {files / 'shift.npz'}" in printed
    rep = IR.from_json(out).report
    assert rep["probes"]["sources"][f"--shift-val {files / 'shift.npz'}"]["rows"] == 1000


@pytest.mark.parametrize("argv, needle", [
    (["--max-unsafe", "-1"], "--max-unsafe -1.0: must be a share"), (["--max-unsafe", "nan"], "--max-unsafe nan"),
    (["--max-unsafe", "101"], "--max-unsafe 101.0"), (["--shift-val", "@other"], "--shift-val"),
    (["--shift-val", "@missing"], "--shift-val"),
])
def test_cli_bad_safety_arguments(files, capsys, argv, needle):
    argv = [a.replace("@other", str(files / "other.npz")).replace("@missing", str(files / "missing.npz")) for a in argv]
    out = files / "bad.json"
    code = main(_symbolic(files, "--out", str(out), *argv))
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1 and not out.exists(), err
