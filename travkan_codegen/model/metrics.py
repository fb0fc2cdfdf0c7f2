"""Binary traversability metrics in NumPy (traversable = class 1 = positive).

Every model here produces a *score* (a logit margin, an SVM decision value): the
predicted label is ``score > 0`` and the ranking metrics (ROC AUC, average
precision) use the score itself. Metrics are undefined when the ground truth
holds one class only; every function then raises ``MetricError`` instead of
returning a silent 0 or NaN.
"""

from __future__ import annotations

import numpy as np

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
    n_pos = int(y.sum())
    if n_pos == 0 or n_pos == y.size:
        raise MetricError(f"y_true holds a single class ({int(y[0])}); the metric is undefined")
    return y.astype(bool), o


def confusion(y_true: np.ndarray, y_pred: np.ndarray) -> tuple[int, int, int, int]:
    """(tp, fp, fn, tn) with traversable as the positive class."""
    y, p = _check(y_true, y_pred)
    p = p.astype(bool)
    tp = int(np.count_nonzero(y & p))
    fp = int(np.count_nonzero(~y & p))
    fn = int(np.count_nonzero(y & ~p))
    tn = int(np.count_nonzero(~y & ~p))
    return tp, fp, fn, tn


def balanced_accuracy(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Mean of the two per-class recalls."""
    tp, fp, fn, tn = confusion(y_true, y_pred)
    return 0.5 * (tp / (tp + fn) + tn / (tn + fp))


def mean_iou(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """Mean over {traversable, not traversable} of TP/(TP+FP+FN) of that class."""
    tp, fp, fn, tn = confusion(y_true, y_pred)
    iou_pos = tp / (tp + fp + fn)
    iou_neg = tn / (tn + fn + fp)
    return 0.5 * (iou_pos + iou_neg)


def f1_traversable(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """F1 of the traversable class; 0 when nothing is predicted traversable (as scikit-learn)."""
    tp, fp, fn, _ = confusion(y_true, y_pred)
    denom = 2 * tp + fp + fn
    return 2 * tp / denom if denom else 0.0


def _cumulative_counts(y_true: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cumulative true/false positives at each distinct threshold, highest score first.

    Tied scores share one threshold, so ties contribute one diagonal step to the
    ROC curve (the trapezoid rule), exactly as scikit-learn counts them.
    """
    y, s = _check(y_true, score)
    s = s.astype(np.float64)
    if not np.isfinite(s).all():
        raise MetricError("scores contain NaN or Inf")
    order = np.argsort(-s, kind="mergesort")
    s_sorted, y_sorted = s[order], y[order]
    last_of_run = np.r_[np.flatnonzero(np.diff(s_sorted)), y_sorted.size - 1]
    tps = np.cumsum(y_sorted)[last_of_run].astype(np.float64)
    fps = (last_of_run + 1) - tps
    return tps, fps, s_sorted[last_of_run]


def roc_curve(y_true: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fpr, tpr, thresholds), starting at (0, 0) with threshold +inf."""
    tps, fps, thr = _cumulative_counts(y_true, score)
    tpr = np.r_[0.0, tps / tps[-1]]
    fpr = np.r_[0.0, fps / fps[-1]]
    return fpr, tpr, np.r_[np.inf, thr]


def roc_auc(y_true: np.ndarray, score: np.ndarray) -> float:
    fpr, tpr, _ = roc_curve(y_true, score)
    return float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) * 0.5))


def precision_recall_curve(y_true: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(precision, recall, thresholds) per distinct threshold, highest score first."""
    tps, fps, thr = _cumulative_counts(y_true, score)
    precision = tps / (tps + fps)
    recall = tps / tps[-1]
    return precision, recall, thr


def average_precision(y_true: np.ndarray, score: np.ndarray) -> float:
    """PR AUC as average precision: sum over thresholds of (R_k - R_{k-1}) * P_k (no interpolation)."""
    precision, recall, _ = precision_recall_curve(y_true, score)
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))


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
