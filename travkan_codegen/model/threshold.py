"""The operating threshold of a model: the margin t above which a cell is called traversable,
chosen on the validation table (never on the test table).

By default t maximises balanced accuracy; with an operating point r it is the lowest t that keeps
at least r of the untraversable cells below it (the safe side for a robot: the most traversable
cells at that obstacle recall), and it must leave some cell traversable. Candidates are the
validation scores themselves, rounded to float32 (and one just below the smallest), so the same
t compares alike in the generated float32 C, in float64 and here: ``score > t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, given, param


@dataclass(frozen=True)
class Choice:
    threshold: float  # float32-representable
    bal_acc: float  # on the validation table, at ``threshold``
    traversable_recall: float
    untraversable_recall: float
    rule: str  # "balanced accuracy" or "untraversable recall >= r"

    def to_dict(self) -> dict:
        return {"threshold": self.threshold, "rule": self.rule, "val_bal_acc": self.bal_acc,
                "val_traversable_recall": self.traversable_recall,
                "val_untraversable_recall": self.untraversable_recall}


def check_operating_point(value: float | None, arg: str | None = None) -> float | None:
    """An untraversable recall in (0, 1], or None."""
    if value is None:
        return None
    if not (0.0 < value <= 1.0):
        raise InputError(f"{arg or param('operating_point')} {value!r}: must be a recall of untraversable cells in (0, 1], e.g. 0.99")
    return float(value)


def recalls(y: np.ndarray, scores: np.ndarray, thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(traversable recall, untraversable recall) at each threshold, predicting ``score > t``."""
    pos = np.sort(scores[y == 1])
    neg = np.sort(scores[y == 0])
    tpr = (pos.size - np.searchsorted(pos, thresholds, side="right")) / pos.size
    tnr = np.searchsorted(neg, thresholds, side="right") / neg.size
    return tpr, tnr


def candidates(scores: np.ndarray) -> np.ndarray:
    """Every distinct score rounded to float32, ascending, after one float32 just below the smallest."""
    values = np.unique(scores.astype(np.float32))
    below = np.nextafter(values[0], np.float32(-np.inf))
    return np.concatenate([[below], values]).astype(np.float64)


def check_two_classes(y: np.ndarray, where: str | None = None) -> np.ndarray:
    """``y`` flat if it holds both classes (a threshold needs both), else the InputError naming ``where``."""
    where = where or param("val")
    y = np.asarray(y).reshape(-1)
    n_pos = int(np.count_nonzero(y == 1))
    if n_pos in (0, y.size):
        raise InputError(f"{where}: the validation table holds a single class, so no operating threshold "
                         "can be chosen")
    return y


def choose_threshold(y: np.ndarray, scores: np.ndarray, operating_point: float | None = None,
                     where: str | None = None) -> Choice:
    """The operating threshold on validation labels ``y`` (0/1) and scores; InputError where the
    table holds one class or no threshold meets the operating point."""
    where = where or param("val")
    y = check_two_classes(y, where)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if not np.isfinite(s).all():
        raise InputError(f"{where}: a model score is NaN or Inf, so no operating threshold can be chosen")
    cand = candidates(s)
    tpr, tnr = recalls(y, s, cand)
    bal = 0.5 * (tpr + tnr)
    if operating_point is None:
        best = np.flatnonzero(bal == bal.max())
        i = int(best[np.argmin(np.abs(cand[best]))])  # ties: the one nearest the argmax, 0
        rule = "balanced accuracy"
    else:
        feasible = np.flatnonzero((tnr >= operating_point) & (tpr > 0))
        if feasible.size == 0:
            raise InputError(f"{given('operating_point', f'{operating_point:g}')}: no threshold on {where.split(' ', 1)[-1]} "
                             f"keeps {100 * operating_point:g} % of the untraversable cells while calling any "
                             f"cell traversable (best: {100 * float(tnr[tpr > 0].max()):.2f} %)")
        i = int(feasible[0])
        rule = f"untraversable recall >= {operating_point:g}"
    return Choice(float(cand[i]), float(bal[i]), float(tpr[i]), float(tnr[i]), rule)
