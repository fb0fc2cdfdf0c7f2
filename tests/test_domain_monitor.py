"""The domain monitor: which cells lie outside a model's training domain (the generated
code's NAME_OUT_OF_DOMAIN, computed the same way everywhere), and the one warning line of
features, evaluate and map when a scan holds too many of them."""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.cli import main
from travkan_codegen.data.table import FeatureTable, load_table, save_table
from travkan_codegen.emit.inputs import default_model_dir
from travkan_codegen.ir import reference
from travkan_codegen.ir.lowering import ir_from_model
from travkan_codegen.ir.manifest import IR
from travkan_codegen.ir.monitor import WARN_SHARE, Monitor, warning
from travkan_codegen.model.checkpoint import load_checkpoint

WARNING = "outside the domain of"


@pytest.fixture(scope="module")
def scan_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("monitor")
    assert main(["simulate", "--out", str(d / "scans"), "--scans", "2", "--seed", "4", "--quiet"]) == 0
    return d


def test_the_checkpoint_the_lite_and_the_generated_flags_agree(scan_dir):
    """Monitor.of a TravKAN (its first-layer grid) and of its spline manifest mark the same cells,
    and they are the reference evaluator's FLAG_OUT_OF_DOMAIN rows."""
    model = load_checkpoint(default_model_dir() / "model.pt")
    ir = ir_from_model(model)
    rng = np.random.default_rng(0)
    mean, std = np.asarray(ir.normalization.mean), np.asarray(ir.normalization.std)
    X = mean + std * rng.normal(0, 0.2, (2000, ir.n_in))  # near the training mean: inside
    rows = np.arange(0, 2000, 2)
    cols = rng.integers(0, ir.n_in, rows.size)
    X[rows, cols] = mean[cols] + 20 * std[cols]  # one input of every other row far out of range
    outside = Monitor.of(model, "m").outside(X)
    assert 0.3 < outside.mean() < 0.7
    np.testing.assert_array_equal(Monitor.of(ir, "ir").outside(X), outside)
    _, flags = reference.forward(ir, X)
    np.testing.assert_array_equal((flags & reference.FLAG_OUT_OF_DOMAIN) != 0, outside)
    lite = IR.from_json(default_model_dir() / "lite.json")
    assert lite.domain == ir.domain  # the Lite carries its parent's domain


def test_warning_names_the_share_the_worst_scan_and_the_remedy():
    assert warning({"a": WARN_SHARE, "b": 0.0}, "M") is None
    line = warning({"a": 0.9, "b": 0.5, "c": 0.1}, "M")
    assert "\n" not in line and "2 of 3 scans" in line and "worst: a, 90.0 %" in line
    assert "(features intensity_scale)" in line and "A new sensor" in line


def test_features_warns_for_scans_at_a_wrong_intensity_scale(scan_dir, capsys):
    """The same scans: quiet at their true scale; one warning line when the declared scale makes the
    remission features 100 times their training range."""
    assert main(["features", "--dataset", "semantickitti", "--root", str(scan_dir / "scans"), "--out",
                 str(scan_dir / "ok.npz"), "--quiet"]) == 0
    assert WARNING not in capsys.readouterr().err
    assert main(["features", "--dataset", "semantickitti", "--root", str(scan_dir / "scans"), "--out",
                 str(scan_dir / "shifted.npz"), "--quiet", "--intensity-scale", "0.01"]) == 0
    err = capsys.readouterr().err
    assert err.count(WARNING) == 1 and "2 of 2 scans" in err and "the packaged default model" in err
    assert "(features --intensity-scale)" in err  # the CLI names the remedy's flag


def test_evaluate_reports_metrics_inside_and_outside_the_domain(scan_dir, capsys):
    ok = load_table(scan_dir / "ok.npz")
    X = ok.X.copy()
    half = np.arange(len(ok)) % 2 == 0
    X[half] *= 50.0  # every feature of every other cell far out of range
    mixed = FeatureTable(X, ok.y, ok.feature_names, ok.frame_id, ok.cell_id, ok.scales)
    save_table(mixed, scan_dir / "mixed.npz")
    model = str(default_model_dir() / "model.pt")
    assert main(["evaluate", "--test", str(scan_dir / "mixed.npz"), "--models", model]) == 0
    out, err = capsys.readouterr()
    n_out = int(Monitor.of(load_checkpoint(model), "m").outside(X).sum())
    assert n_out >= half.sum()
    assert f"in domain ({len(ok) - n_out} cells)" in out and f"{n_out} of {len(ok)} test cells" in out
    assert err.count(WARNING) == 1
