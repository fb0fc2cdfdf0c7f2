"""The paper's ablations: hidden width x initial grid size, and feature groups.

Each cell of an ablation trains one TravKAN with the given recipe and reports the test metrics
(percent) and the parameter count. Feature groups are column slices of one table, chosen by
the names in ``features.FEATURE_SETS``, so every group sees the very same cells.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..atomic import write_text_atomic
from ..data.features import FEATURE_SETS
from ..data.table import FeatureTable
from ..errors import InputError
from ..model.metrics import METRIC_KEYS, METRIC_LABELS, as_percent, compute_metrics
from ..model.scores import model_scores
from ..model.training import Stage, TrainConfig, build_travkan, fit
from .sizes import n_parameters

HIDDEN = (8, 16, 24, 30)
GRIDS = (8, 16, 24, 30)
GROUPS = ("geom", "geom+remission", "full")


def stages_from(cfg: TrainConfig, grid: int) -> tuple[Stage, ...]:
    """The recipe's stages with the first grid replaced by ``grid``; later refinements kept if finer."""
    first = Stage(grid, cfg.stages[0].epochs)
    return (first,) + tuple(s for s in cfg.stages[1:] if s.grid > grid)


def _train_eval(train: FeatureTable, val: FeatureTable, test: FeatureTable, cfg: TrainConfig, quiet: bool) -> dict:
    model = build_travkan(train.feature_names, cfg)
    fit(model, train, val, cfg, quiet=quiet)
    row = as_percent(compute_metrics(test.y, model_scores(model, test)))
    row["params"] = n_parameters(model)
    return row


def hidden_grid(train: FeatureTable, val: FeatureTable, test: FeatureTable, cfg: TrainConfig,
                hidden: Sequence[int] = HIDDEN, grids: Sequence[int] = GRIDS, quiet: bool = True,
                progress: Callable[[str], None] | None = None) -> list[dict]:
    rows = []
    for h in hidden:
        for g in grids:
            run_cfg = replace(cfg, hidden=int(h), stages=stages_from(cfg, int(g)))
            if progress:
                progress(f"hidden {h}, grid {g}")
            rows.append({"hidden": int(h), "grid": int(g), **_train_eval(train, val, test, run_cfg, quiet)})
    return rows


def select_features(table: FeatureTable, names: Sequence[str], where: str = "table") -> FeatureTable:
    """The columns ``names`` of ``table`` (same rows), in that order."""
    index = {n: i for i, n in enumerate(table.feature_names)}
    missing = [n for n in names if n not in index]
    if missing:
        raise InputError(f"{where}: lacks feature(s) {', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}")
    cols = np.array([index[n] for n in names], dtype=np.intp)
    return FeatureTable(np.ascontiguousarray(table.X[:, cols]), table.y, list(names), table.frame_id, table.cell_id)


def group_names(group: str, table: FeatureTable) -> list[str]:
    """The group's names under the table's eigenvalue convention (reference columns carry "_ref")."""
    have = set(table.feature_names)
    return [n + "_ref" if n not in have and n + "_ref" in have else n for n in FEATURE_SETS[group]]


def feature_groups(train: FeatureTable, val: FeatureTable, test: FeatureTable, cfg: TrainConfig,
                   groups: Sequence[str] = GROUPS, quiet: bool = True,
                   progress: Callable[[str], None] | None = None) -> list[dict]:
    """One TravKAN per group the table can provide; a group it lacks gets a row with a note."""
    rows = []
    for group in groups:
        names = group_names(group, train)
        if not set(names) <= set(train.feature_names):
            rows.append({"group": group, "d": len(names), "note": "not in this table (no such channel)"})
            continue
        if progress:
            progress(f"features {group}")
        sliced = [select_features(t, names) for t in (train, val, test)]
        rows.append({"group": group, "d": len(names), **_train_eval(*sliced, cfg, quiet)})
    return rows


def _metric_cells(row: dict) -> str:
    if "note" in row:
        return " | ".join(["—"] * (len(METRIC_KEYS) + 1))
    return " | ".join(f"{row[k]:.1f}" for k in METRIC_KEYS) + f" | {row['params']:,}"


def hidden_grid_markdown(rows: list[dict]) -> str:
    head = "| hidden | grid G | " + " | ".join(METRIC_LABELS[k] for k in METRIC_KEYS) + " | #Params |"
    lines = [head, "|---:|---:|" + "---:|" * (len(METRIC_KEYS) + 1)]
    lines += [f"| {r['hidden']} | {r['grid']} | {_metric_cells(r)} |" for r in rows]
    return "\n".join(lines) + "\n"


def feature_groups_markdown(rows: list[dict]) -> str:
    head = "| features | d | " + " | ".join(METRIC_LABELS[k] for k in METRIC_KEYS) + " | #Params | note |"
    lines = [head, "|---|---:|" + "---:|" * (len(METRIC_KEYS) + 1) + "---|"]
    lines += [f"| {r['group']} | {r['d']} | {_metric_cells(r)} | {r.get('note', '')} |" for r in rows]
    return "\n".join(lines) + "\n"


def write_rows(rows: list[dict], markdown: str, out: str | Path, json_path: str | Path | None) -> None:
    """The ablation scripts' outputs: the Markdown table (also printed) and optionally the rows as JSON."""
    write_text_atomic(out, markdown)
    if json_path:
        write_text_atomic(json_path, json.dumps(rows, indent=1) + "\n")
    print(markdown, end="")
