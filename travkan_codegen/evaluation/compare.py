"""The paper's metric table for several models on one test table, plus ROC and PR curves.

Each model becomes an ``Entry``: a row name, its scores on the test cells (> 0 predicts
traversable) and its own operating threshold; a model whose threshold is not 0 gets a second row
at it. Every entry sees the very same cells, so the rows are comparable. A model with a domain
(a TravKAN, a manifest: ir/monitor.py) also knows which cells lie outside it, and its metrics at
its threshold come again on the cells inside and outside, where both classes are there. A model
meets only a table at the intensity scale it was trained at, unless the comparison is ``cross_sensor``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..atomic import atomic_path, write_text_atomic
from ..data.shards import AnyTable, chunks
from ..data.table import check_feature_names
from ..errors import InputError, given, param
from ..ir.manifest import IR
from ..ir.monitor import Monitor
from ..model.deployment import check_table_scales, model_threshold
from ..model.metrics import (
    METRIC_KEYS,
    METRIC_LABELS,
    MetricError,
    as_percent,
    compute_metrics,
    precision_recall_curve,
    roc_curve,
)
from ..model.scores import table_scores
from ..verify.cffi_build import require_compiler
from .generated_code import c_model


@dataclass
class Entry:
    name: str
    scores: np.ndarray
    threshold: float = 0.0  # the model's operating threshold on the score
    outside: np.ndarray | None = None  # per cell: outside the model's domain (None: it has no domain)
    domain_shares: dict[str, float] | None = None  # per scan: share of its cells outside

    @property
    def threshold_name(self) -> str:
        return f"{self.name} @ {self.threshold:+.4g}"


def domain_of(model, label: str, table: AnyTable) -> tuple[np.ndarray | None, dict[str, float] | None]:
    """(per cell outside the model's domain, per scan the share outside), or (None, None)."""
    monitor = Monitor.of(model, label)
    if monitor is None:
        return None, None
    outside, shares = [], {}
    for part in chunks(table):
        outside.append(monitor.outside(part.X))
        shares.update(monitor.shares(part.X, part.frame_id))
    return np.concatenate(outside), shares


def unique_name(name: str, taken: set[str], hint: str) -> str:
    """Row names must be unique: a second model of one family gets its file stem appended."""
    return name if name not in taken else f"{name} ({hint})"


def score_models(table: AnyTable, models: list[tuple[str, object, str]], arg: str | None = None,
                 table_arg: str | None = None, cross_sensor: bool = False, device=None) -> list[Entry]:
    """Score (row name, model, file path) triples from ``model.files.load_model`` on ``table`` (a
    folder shard by shard; the torch families on ``device``, default the CPU)."""
    arg, table_arg = arg or param("models"), table_arg or param("test")
    entries, taken = [], set()
    for name, model, path in models:
        check_feature_names(model.feature_names, table.feature_names, f"{arg} {path}")
        check_table_scales(model, table.scales, table_arg, f"{arg} {path}", cross_sensor)
        row_name = unique_name(name, taken, Path(path).stem)
        entry = Entry(row_name, table_scores(model, table, device)[0], model_threshold(model),
                      *domain_of(model, row_name, table))
        taken.add(entry.name)
        entries.append(entry)
    return entries


def metric_rows(y: np.ndarray, entries: list[Entry], where: str | None = None) -> dict[str, dict[str, float]]:
    """{name: metrics in percent (one decimal)}, at logit 0 and, for an entry with a threshold, at it
    (row ``Entry.threshold_name``); a single-class test table is an InputError."""
    try:
        rows = {}
        for e in entries:
            rows[e.name] = as_percent(compute_metrics(y, e.scores))
            if e.threshold != 0.0:
                rows[e.threshold_name] = as_percent(compute_metrics(y, e.scores, e.threshold))
            rows.update(domain_rows(y, e))
        return rows
    except MetricError as exc:
        raise InputError(f"{where or param('test')}: {exc}") from None


def domain_rows(y: np.ndarray, e: Entry) -> dict[str, dict[str, float]]:
    """The entry's metrics at its threshold on the cells inside and outside its domain, each where
    both classes are there (rows 'NAME @ t, in domain (n cells)' and '..., out of domain (n cells)'),
    when the test cells fall on both sides."""
    rows = {}
    if e.outside is None or e.outside.all() or not e.outside.any():
        return rows
    for label, cells in (("in domain", ~e.outside), ("out of domain", e.outside)):
        if np.unique(y[cells]).size == 2:
            rows[f"{e.threshold_name}, {label} ({int(cells.sum())} cells)"] = as_percent(
                compute_metrics(y[cells], e.scores[cells], e.threshold))
    return rows


def results_json(rows: dict[str, dict[str, float]]) -> str:
    return json.dumps({"models": rows}, indent=1, sort_keys=False) + "\n"


def markdown_table(rows: dict[str, dict[str, float]], first: str = "Model") -> str:
    head = f"| {first} | " + " | ".join(METRIC_LABELS[k] for k in METRIC_KEYS) + " |"
    sep = "|---|" + "---:|" * len(METRIC_KEYS)
    body = [f"| {name} | " + " | ".join(f"{m[k]:.1f}" for k in METRIC_KEYS) + " |" for name, m in rows.items()]
    return "\n".join([head, sep, *body]) + "\n"


def plot_curves(y: np.ndarray, entries: list[Entry], out_dir: str | os.PathLike, title: str = "") -> list[Path]:
    """roc.png and pr.png in ``out_dir`` (matplotlib Agg, each written atomically)."""
    import matplotlib  # only ``plots`` needs it: importing it costs most of a second

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    written = []
    curves: dict[str, Callable] = {
        "roc": lambda e: roc_curve(y, e.scores)[:2],
        "pr": lambda e: precision_recall_curve(y, e.scores)[1::-1],
    }
    axes_labels = {"roc": ("false positive rate", "true positive rate"), "pr": ("recall (traversable)", "precision")}
    for kind, curve in curves.items():
        fig, ax = plt.subplots(figsize=(5, 4.5), dpi=110)
        for e in entries:
            xs, ys = curve(e)
            if kind == "pr":
                xs, ys = np.r_[0.0, xs], np.r_[ys[0], ys]
            ax.plot(xs, ys, label=e.name, lw=1.3, drawstyle="steps-post" if kind == "pr" else "default")
        if kind == "roc":
            ax.plot([0, 1], [0, 1], color="0.7", lw=0.8, ls="--")
        ax.set_xlabel(axes_labels[kind][0])
        ax.set_ylabel(axes_labels[kind][1])
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.01)
        ax.set_title(f"{kind.upper()} {title}".strip())
        ax.legend(loc="lower right" if kind == "roc" else "lower left", fontsize=8)
        fig.tight_layout()
        path = out / f"{kind}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", metadata={"Software": None})
        plt.close(fig)
        written.append(path)
    return written


def write_outputs(rows: dict[str, dict[str, float]], json_path: str | None, md_path: str | None) -> None:
    if json_path:
        write_text_atomic(json_path, results_json(rows))
    if md_path:
        write_text_atomic(md_path, markdown_table(rows))


def lite_c_entry(ir: IR, table: AnyTable, taken: set[str], hint: str = "") -> Entry:
    """Score an IR through its generated C, built on the spot (the verify package's cffi build)."""
    model = c_model(ir)
    logits = np.concatenate([np.asarray(model(part.X), dtype=np.float64) for part in chunks(table)])
    name = unique_name("TravKAN-Lite (C)" if ir.form == "lite" else "TravKAN spline (C)", taken, hint)
    return Entry(name, logits[:, 1] - logits[:, 0], ir.threshold, *domain_of(ir, name, table))


def lite_entry(path: str, table: AnyTable, taken: set[str], table_arg: str | None = None,
               cross_sensor: bool = False) -> Entry:
    """Score a Lite (or spline) IR manifest file through its generated C."""
    ir = IR.from_json(path, param("lite"))
    check_feature_names(ir.model.feature_names, table.feature_names, given("lite", path))
    check_table_scales(ir, table.scales, table_arg or param("test"), given("lite", path), cross_sensor)
    require_compiler()
    return lite_c_entry(ir, table, taken, Path(path).stem)
