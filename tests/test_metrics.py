"""The metrics (scikit-learn's, behind checks that refuse undefined cases) against counts computed
here in NumPy, on fixed arrays, ties and edge cases included: within 1e-12 of the hand-written
implementation they replaced."""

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


def _counts(y, s):
    """Cumulative true/false positives at each distinct score, highest first (tied scores one step)."""
    order = np.argsort(-s, kind="mergesort")
    s_sorted, y_sorted = s[order], y[order].astype(bool)
    last = np.r_[np.flatnonzero(np.diff(s_sorted)), y.size - 1]
    tps = np.cumsum(y_sorted)[last].astype(float)
    return tps, (last + 1) - tps, s_sorted[last]


@pytest.mark.parametrize("y,s", CASES)
def test_ranking_metrics_are_the_trapezoid_and_the_step_sum(y, s):
    tps, fps, _ = _counts(y, s)
    tpr, fpr = np.r_[0.0, tps / tps[-1]], np.r_[0.0, fps / fps[-1]]
    auc = np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) * 0.5)
    ap = np.sum(np.diff(np.r_[0.0, tps / tps[-1]]) * tps / (tps + fps))
    assert m.roc_auc(y, s) == pytest.approx(auc, abs=1e-12)
    assert m.average_precision(y, s) == pytest.approx(ap, abs=1e-12)


@pytest.mark.parametrize("y,s", CASES)
def test_label_metrics_are_the_confusion_counts(y, s):
    p = s > 0
    tp, fp, fn, tn = (np.sum(y & p), np.sum(~y.astype(bool) & p), np.sum(y & ~p), np.sum(~y.astype(bool) & ~p))
    assert m.confusion(y, p) == (tp, fp, fn, tn)
    assert m.balanced_accuracy(y, p) == pytest.approx(0.5 * (tp / (tp + fn) + tn / (tn + fp)), abs=1e-12)
    assert m.f1_traversable(y, p) == pytest.approx(2 * tp / (2 * tp + fp + fn), abs=1e-12)
    assert m.mean_iou(y, p) == pytest.approx(0.5 * (tp / (tp + fp + fn) + tn / (tn + fn + fp)), abs=1e-12)


def test_curves_hold_every_distinct_threshold_highest_score_first():
    tps, fps, thr = _counts(Y_RAND, S_TIED)
    fpr, tpr, t = m.roc_curve(Y_RAND, S_TIED)
    np.testing.assert_allclose(fpr, np.r_[0.0, fps / fps[-1]])
    np.testing.assert_allclose(tpr, np.r_[0.0, tps / tps[-1]])
    assert t[0] == np.inf and np.array_equal(t[1:], thr)
    precision, recall, t = m.precision_recall_curve(Y_RAND, S_TIED)
    np.testing.assert_allclose(precision, tps / (tps + fps))
    np.testing.assert_allclose(recall, tps / tps[-1])
    assert np.array_equal(t, thr)


def test_nothing_predicted_traversable_gives_f1_zero():
    y = np.array([0, 1, 0, 1])
    assert m.f1_traversable(y, np.zeros(4, bool)) == 0.0
    assert m.mean_iou(y, np.zeros(4, bool)) == pytest.approx(0.25)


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
