"""The operating threshold: chosen on validation scores (balanced accuracy, or an untraversable
recall), carried by the model into the manifest, and the decision entry points of the generated C
(NAME_THRESHOLD, NAME_classify_f32_batch) and NumPy (predict) against the reference."""

from __future__ import annotations

import re
import shutil
from dataclasses import replace

import numpy as np
import pytest

from irfixtures import spline_ir
from travkan_codegen.emit import render
from travkan_codegen.errors import InputError
from travkan_codegen.model.threshold import check_operating_point, choose_threshold
from travkan_codegen.ir import reference
from travkan_codegen.ir.manifest import IR
from travkan_codegen.verify import model_parity as parity


def brute_force(y, s):
    """Every float32 score as threshold, by direct counting."""
    best = (-1.0, None)
    for t in np.unique(s.astype(np.float32)).astype(np.float64):
        pred = s > t
        bal = 0.5 * (np.mean(pred[y == 1]) + np.mean(~pred[y == 0]))
        if bal > best[0] + 1e-15:
            best = (bal, t)
    return best


def test_balanced_accuracy_threshold_matches_brute_force():
    rng = np.random.default_rng(0)
    y = (rng.random(3000) < 0.3).astype(np.int8)  # the class balance of the field differs: 30 % traversable
    s = rng.normal(0, 1, y.size) + 1.2 * y + 0.8  # shifted: logit 0 is far from the best threshold
    c = choose_threshold(y, s)
    bal, t = brute_force(y, s)
    assert c.bal_acc == pytest.approx(bal, abs=1e-12)
    pred = s > c.threshold
    assert 0.5 * (pred[y == 1].mean() + (~pred[y == 0]).mean()) == pytest.approx(c.bal_acc, abs=1e-12)
    assert float(np.float32(c.threshold)) == c.threshold  # compares alike in float32 C
    at_zero = 0.5 * ((s > 0)[y == 1].mean() + (s <= 0)[y == 0].mean())
    assert c.bal_acc > at_zero + 0.05 and c.threshold > 0.3


def test_operating_point_keeps_untraversable_recall():
    rng = np.random.default_rng(1)
    y = (rng.random(2000) < 0.5).astype(np.int8)
    s = rng.normal(0, 1, y.size) + 1.5 * y
    c = choose_threshold(y, s, 0.99)
    neg, pos = s[y == 0], s[y == 1]
    assert (neg <= c.threshold).mean() >= 0.99 and c.untraversable_recall >= 0.99
    lower = np.nextafter(np.float32(c.threshold), np.float32(-np.inf))  # the next lower float32 misses it
    assert (neg <= lower).mean() < 0.99 or not (pos > lower).any()
    assert c.traversable_recall == pytest.approx((pos > c.threshold).mean())
    assert c.threshold > choose_threshold(y, s, 0.9).threshold  # safer = higher


def test_operating_point_no_threshold_can_meet():
    y = np.array([0, 0, 1, 1], dtype=np.int8)
    s = np.array([2.0, 2.0, 1.0, 1.0])  # every traversable cell scores below every obstacle
    with pytest.raises(InputError, match="^operating_point 0.5: no threshold"):
        choose_threshold(y, s, 0.5, "--val v.npz")
    with pytest.raises(InputError, match="single class"):
        choose_threshold(np.ones(4, dtype=np.int8), s)
    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(InputError, match="^operating_point"):
            check_operating_point(bad)


@pytest.fixture(scope="module")
def thresholded(tmp_path_factory):
    """A spline IR whose threshold sits inside its margin distribution, built as C and NumPy."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    ir = spline_ir(widths=(6, 5, 2), seed=4)
    X = np.random.default_rng(2).normal(0, 2, (4000, ir.n_in))
    logits, _ = reference.forward(ir, X)
    ir = replace(ir, threshold=float(np.float32(np.median(logits[:, 1] - logits[:, 0]))))
    tmp = tmp_path_factory.mktemp("thr")
    # "decide": these rows lie far outside the fixture's domain, and the threshold is what is tested here
    files = {**render(ir, "c", "tk_thr", ood="decide"), **render(ir, "numpy", "tk_thr_np", ood="decide")}
    for name, text in files.items():
        (tmp / name).write_text(text)
    cm = parity.build_c_model(tmp / "tk_thr.c", tmp / "tk_thr.h", "tk_thr")
    return ir, cm, parity.load_numpy_source(files["tk_thr_np.py"], "tk_thr_np"), files, X


def test_threshold_macro_is_the_manifest_threshold(thresholded):
    ir, _, npm, files, _ = thresholded
    macro = re.search(r"#define TK_THR_THRESHOLD (\S+)f\n", files["tk_thr.h"]).group(1)
    assert float(np.float32(macro)) == ir.threshold != 0.0
    assert npm.THRESHOLD == ir.threshold
    assert IR.from_dict(ir.to_dict()).threshold == ir.threshold  # through the manifest


def test_classify_f32_batch_equals_reference_decisions(thresholded):
    ir, cm, npm, _, X = thresholded
    X32 = X.astype(np.float32)
    X32[5, 2], X32[6, 0], X32[7, 1] = np.nan, np.inf, -np.inf
    decided, flags = cm.classify(X32)
    assert set(np.unique(decided)) <= {0, 1}
    logits32, _ = cm.f32(X32)
    ok = np.isfinite(X32).all(axis=1)
    # exactly the float32 margin of NAME_f32_batch against NAME_THRESHOLD, and 0 for a non-finite row
    np.testing.assert_array_equal(decided.astype(bool), ok & (logits32[:, 1] - logits32[:, 0] > np.float32(ir.threshold)))
    assert not decided[5:8].any() and flags & 1
    ref, _ = reference.forward(ir, X32.astype(np.float64))
    margin = ref[:, 1] - ref[:, 0]
    clear = ok & (np.abs(margin - ir.threshold) > 1e-4)  # off the f32 rounding band around the threshold
    np.testing.assert_array_equal(decided[clear].astype(bool), margin[clear] > ir.threshold)
    assert 0.3 < decided[ok].mean() < 0.7  # the threshold splits the cells: the test has teeth
    np.testing.assert_array_equal(npm.predict(X32.astype(np.float64))[clear], margin[clear] > ir.threshold)
    assert not npm.predict(X32.astype(np.float64))[5:8].any()


def test_unknown_policy_never_calls_a_cell_out_of_the_domain_traversable(thresholded, tmp_path):
    """export --ood unknown: the same model decides every cell as "decide" does, except those flagged
    OUT_OF_DOMAIN, which are never traversable; the header and the NumPy module state the policy."""
    ir, decide_c, decide_np, _, X = thresholded
    files = {**render(ir, "c", "tk_unk", ood="unknown"), **render(ir, "numpy", "tk_unk_np", ood="unknown")}
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    macros = dict(re.findall(r"^#define (TK_UNK_OOD_\w+) (.+)$", files["tk_unk.h"], re.M))
    assert macros["TK_UNK_OOD_POLICY"] == '"unknown"' and macros["TK_UNK_OOD_UNKNOWN"] == "1"
    assert npm_policy(files["tk_unk_np.py"]) == "unknown"
    cm = parity.build_c_model(tmp_path / "tk_unk.c", tmp_path / "tk_unk.h", "tk_unk")
    npm = parity.load_numpy_source(files["tk_unk_np.py"], "tk_unk_np")
    X32 = X.astype(np.float32)
    decided, _ = cm.classify(X32)
    _, row_flags = cm.f32_rows(X32)
    ood = (row_flags & reference.FLAG_OUT_OF_DOMAIN) != 0
    assert 0.02 < ood.mean() < 0.98 and 20 <= ood.sum() <= ood.size - 20  # both kinds of rows: the test has teeth
    before, _ = decide_c.classify(X32)
    np.testing.assert_array_equal(decided, np.where(ood, 0, before))
    assert before[ood].any()  # "decide" called some of them traversable
    np.testing.assert_array_equal(npm.predict(X), decide_np.predict(X) & ~ood)
    _, ref_flags = reference.forward(ir, X32.astype(np.float64))
    np.testing.assert_array_equal((ref_flags & reference.FLAG_OUT_OF_DOMAIN) != 0, ood)


def npm_policy(text: str) -> str:
    return re.search(r'^OOD_POLICY = "(\w+)"$', text, re.M).group(1)


TINY = "hidden = 3\nbatch_size = 2000\ngrid_update_epochs = 1\n[[stages]]\ngrid = 4\nepochs = 3\n"


def test_train_chooses_and_stores_the_threshold_evaluate_reports_both(tmp_path, capsys):
    import json

    from _synthetic import synthetic_table
    from travkan_codegen.cli import main
    from travkan_codegen.data.table import save_table
    from travkan_codegen.model.checkpoint import load_checkpoint
    from travkan_codegen.model.scores import model_scores

    tables = {name: synthetic_table(seed=s, n_frames=2) for name, s in (("tr", 1), ("va", 2), ("te", 3))}
    for name, t in tables.items():
        save_table(t, tmp_path / f"{name}.npz")
    (tmp_path / "tiny.toml").write_text(TINY)
    args = ["train", "--quiet", "--train", str(tmp_path / "tr.npz"), "--val", str(tmp_path / "va.npz"),
            "--config", str(tmp_path / "tiny.toml")]
    assert main([*args, "--out", str(tmp_path / "m.pt")]) == 0
    model = load_checkpoint(tmp_path / "m.pt")
    expect = choose_threshold(tables["va"].y, model_scores(model, tables["va"]))
    assert model.threshold == expect.threshold
    assert main([*args, "--operating-point", "0.95", "--out", str(tmp_path / "safe.pt")]) == 0
    safe = load_checkpoint(tmp_path / "safe.pt")
    neg = model_scores(safe, tables["va"])[tables["va"].y == 0]
    assert (neg <= safe.threshold).mean() >= 0.95
    capsys.readouterr()
    assert main(["evaluate", "--test", str(tmp_path / "te.npz"), "--models", str(tmp_path / "safe.pt"),
                 "--json", str(tmp_path / "r.json")]) == 0
    rows = json.loads((tmp_path / "r.json").read_text())["models"]
    at = f"TravKAN @ {safe.threshold:+.4g}"
    assert list(rows)[:2] == ["TravKAN", at] and rows["TravKAN"]["roc_auc"] == rows[at]["roc_auc"]
    # then the same model at its threshold on the cells inside and outside its domain (ir/monitor.py)
    assert all(r.startswith((f"{at}, in domain (", f"{at}, out of domain (")) for r in list(rows)[2:])
    from travkan_codegen.model.metrics import as_percent, compute_metrics

    scores = model_scores(safe, tables["te"])
    assert rows[at] == as_percent(compute_metrics(tables["te"].y, scores, safe.threshold))
    assert rows["TravKAN"] == as_percent(compute_metrics(tables["te"].y, scores))
    assert (scores > safe.threshold).mean() < (scores > 0).mean()  # the two rows decide differently
    assert at in capsys.readouterr().out
    # a validation table on which no threshold keeps every obstacle and any traversable cell
    va = tables["va"]
    twins = va.subset(np.r_[np.arange(len(va)), np.arange(len(va))])
    twins.y = np.r_[np.zeros(len(va)), np.ones(len(va))].astype(np.int8)
    save_table(twins, tmp_path / "twins.npz")
    capsys.readouterr()
    assert main(["train", "--quiet", "--train", str(tmp_path / "tr.npz"), "--val", str(tmp_path / "twins.npz"),
                 "--config", str(tmp_path / "tiny.toml"), "--operating-point", "1", "--out", str(tmp_path / "x.pt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--operating-point 1" in err[0] and not (tmp_path / "x.pt").exists()
