"""The NumPy metrics agree with scikit-learn on fixed arrays, ties and edge cases included."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn import metrics as skm
from sklearn.exceptions import UndefinedMetricWarning

from travkan_codegen.model import metrics as m

RNG = np.random.default_rng(7)
Y_RAND = RNG.integers(0, 2, 500)
S_RAND = RNG.normal(size=500) + 0.8 * Y_RAND
# Heavy ties: scores quantised to 5 levels, many positives and negatives share a score.
S_TIED = np.round(S_RAND * 2) / 2
Y_FIXED = np.array([1, 0, 1, 1, 0, 0, 1, 0, 1, 0])
S_FIXED = np.array([0.9, 0.8, 0.8, -0.1, 0.3, -0.5, 0.8, -0.9, 0.0, 0.3])

CASES = [(Y_RAND, S_RAND), (Y_RAND, S_TIED), (Y_FIXED, S_FIXED)]


@pytest.mark.parametrize("y,s", CASES)
def test_metrics_ranking_match_sklearn(y, s):
    assert m.roc_auc(y, s) == pytest.approx(skm.roc_auc_score(y, s), abs=1e-12)
    assert m.average_precision(y, s) == pytest.approx(skm.average_precision_score(y, s), abs=1e-12)


@pytest.mark.parametrize("y,s", CASES)
def test_metrics_label_metrics_match_sklearn(y, s):
    pred = (s > 0).astype(int)
    assert m.balanced_accuracy(y, pred) == pytest.approx(skm.balanced_accuracy_score(y, pred), abs=1e-12)
    assert m.f1_traversable(y, pred) == pytest.approx(skm.f1_score(y, pred), abs=1e-12)
    assert m.mean_iou(y, pred) == pytest.approx(skm.jaccard_score(y, pred, average="macro"), abs=1e-12)


def test_metrics_curves_match_sklearn():
    fpr, tpr, _ = m.roc_curve(Y_RAND, S_TIED)
    sk_fpr, sk_tpr, _ = skm.roc_curve(Y_RAND, S_TIED, drop_intermediate=False)
    np.testing.assert_allclose(fpr, sk_fpr)
    np.testing.assert_allclose(tpr, sk_tpr)


def test_metrics_hand_computed_fixed_case():
    # S_FIXED > 0 predicts [1,1,1,0,1,0,1,0,0,1]: tp=3 fp=3 fn=2 tn=2
    assert m.confusion(Y_FIXED, S_FIXED > 0) == (3, 3, 2, 2)
    assert m.f1_traversable(Y_FIXED, S_FIXED > 0) == pytest.approx(6 / 11)
    assert m.mean_iou(Y_FIXED, S_FIXED > 0) == pytest.approx(0.5 * (3 / 8 + 2 / 7))


def test_metrics_all_tied_scores_give_chance_auc():
    y = np.array([0, 1, 0, 1, 1])
    assert m.roc_auc(y, np.zeros(5)) == pytest.approx(0.5)
    assert m.average_precision(y, np.zeros(5)) == pytest.approx(0.6)


def test_metrics_perfect_and_inverted_ranking():
    y = np.array([0, 0, 1, 1])
    assert m.roc_auc(y, np.array([-2.0, -1, 1, 2])) == 1.0
    assert m.roc_auc(y, np.array([2.0, 1, -1, -2])) == 0.0
    assert m.compute_metrics(y, np.array([-2.0, -1, 1, 2]))["miou"] == 1.0


@pytest.mark.parametrize("y", [np.zeros(6, int), np.ones(6, int)])
def test_metrics_single_class_raises(y):
    s = np.linspace(-1, 1, 6)
    with pytest.warns(UndefinedMetricWarning):  # scikit-learn 1.9 warns and returns NaN
        assert np.isnan(skm.roc_auc_score(y, s))
    for fn in (m.roc_auc, m.average_precision, m.compute_metrics):
        with pytest.raises(m.MetricError, match="single class"):
            fn(y, s)


def test_metrics_bad_shapes_and_values():
    with pytest.raises(m.MetricError, match="entries"):
        m.roc_auc(np.array([0, 1]), np.array([0.1, 0.2, 0.3]))
    with pytest.raises(m.MetricError, match="no samples"):
        m.compute_metrics(np.array([], int), np.array([]))
    with pytest.raises(m.MetricError, match="NaN"):
        m.roc_auc(np.array([0, 1]), np.array([0.1, np.nan]))


def test_metrics_as_percent_rounds_to_one_decimal():
    assert m.as_percent({"bal_acc": 0.91234, "miou": 0.5, "f1": 0.66666, "roc_auc": 1.0, "pr_auc": 0.00049}) == {
        "bal_acc": 91.2, "miou": 50.0, "f1": 66.7, "roc_auc": 100.0, "pr_auc": 0.0}
