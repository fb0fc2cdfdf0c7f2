"""Binary traversability metrics (traversable = class 1 = positive), computed by ``sklearn.metrics``.

Every model here produces a *score* (a logit margin, an SVM decision value): the
predicted label is ``score > 0`` and the ranking metrics (ROC AUC, average
precision) use the score itself. Metrics are undefined when the ground truth
holds one class only; every function then raises ``MetricError`` instead of
returning a silent 0 or NaN (scikit-learn would warn and return NaN), and checks
shapes and finite scores before scikit-learn sees them.
"""

from __future__ import annotations

import numpy as np
from sklearn import metrics as skm

METRIC_KEYS = ("bal_acc", "miou", "f1", "roc_auc", "pr_auc")
METRIC_LABELS = {"bal_acc": "Bal. Acc.", "miou": "mIoU", "f1": "F1", "roc_auc": "ROC AUC", "pr_auc": "PR AUC"}


class MetricError(ValueError):
    """The metric is undefined for this input (for example a single-class ground truth)."""


def _check(y_true: np.ndarray, other: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(y_true).reshape(-1)
    o = np.asarray(other).reshape(-1)
    if y.shape != o.shape:
        raise MetricError(f"y_true has {y.size} entries but the prediction has {o.size}")
    if y.size == 0:
        raise MetricError("no samples")
    if not np.isin(y, (0, 1)).all():
        raise MetricError("y_true must hold 0/1 labels")
    n_pos = int(np.count_nonzero(y))
    if n_pos == 0 or n_pos == y.size:
        raise MetricError(f"y_true holds a single class ({int(y[0])}); the metric is undefined")
    return y.astype(np.int8), o


def _labels(y_true: np.ndarray, y_pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y, p = _check(y_true, y_pred)
    return y, p.astype(bool).astype(np.int8)


def _scores(y_true: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y, s = _check(y_true, score)
    s = s.astype(np.float64)
    if not np.isfinite(s).all():
        raise MetricError("scores contain NaN or Inf")
    return y, s


def confusion(y_true: np.ndarray, y_pred: np.ndarray) -> tuple[int, int, int, int]:
    """(tp, fp, fn, tn) with traversable as the positive class."""
    tn, fp, fn, tp = skm.confusion_matrix(*_labels(y_true, y_pred), labels=[0, 1]).ravel()
    return int(tp), int(fp), int(fn), int(tn)


def balanced_accuracy(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Mean of the two per-class recalls."""
    return float(skm.balanced_accuracy_score(*_labels(y_true, y_pred)))


def mean_iou(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Mean over {traversable, not traversable} of TP/(TP+FP+FN) of that class."""
    return float(skm.jaccard_score(*_labels(y_true, y_pred), average="macro", labels=[0, 1], zero_division=0.0))


def f1_traversable(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """F1 of the traversable class; 0 when nothing is predicted traversable."""
    return float(skm.f1_score(*_labels(y_true, y_pred), zero_division=0.0))


def roc_curve(y_true: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fpr, tpr, thresholds) at every distinct score (tied scores share one step), starting at (0, 0)
    with threshold +inf."""
    return skm.roc_curve(*_scores(y_true, score), drop_intermediate=False)


def roc_auc(y_true: np.ndarray, score: np.ndarray) -> float:
    return float(skm.roc_auc_score(*_scores(y_true, score)))


def precision_recall_curve(y_true: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(precision, recall, thresholds) per distinct threshold, highest score first (scikit-learn's
    curve without the (recall 0, precision 1) point it appends)."""
    precision, recall, thresholds = skm.precision_recall_curve(*_scores(y_true, score))
    return precision[-2::-1], recall[-2::-1], thresholds[::-1]


def average_precision(y_true: np.ndarray, score: np.ndarray) -> float:
    """PR AUC as average precision: sum over thresholds of (R_k - R_{k-1}) * P_k (no interpolation)."""
    return float(skm.average_precision_score(*_scores(y_true, score)))


def compute_metrics(y_true: np.ndarray, score: np.ndarray, threshold: float = 0.0) -> dict[str, float]:
    """All five table metrics as fractions in [0, 1]; the label is ``score > threshold`` (the ranking
    metrics do not depend on it)."""
    s = np.asarray(score, dtype=np.float64).reshape(-1)
    pred = s > threshold
    return {
        "bal_acc": balanced_accuracy(y_true, pred),
        "miou": mean_iou(y_true, pred),
        "f1": f1_traversable(y_true, pred),
        "roc_auc": roc_auc(y_true, s),
        "pr_auc": average_precision(y_true, s),
    }


def as_percent(metrics: dict[str, float]) -> dict[str, float]:
    """Percentages rounded to one decimal, the form the tables and the JSON report use."""
    return {k: round(100.0 * float(metrics[k]), 1) for k in METRIC_KEYS}
