"""One scan's map files, ``<stem>.npz`` and ``<stem>.png``, written from its per-cell arrays.

This is the part of ``map`` the ``jobs`` workers run: the main process reads the scans and runs
the model (it holds torch, the IR reference and the compiled C once), a worker only draws and
saves. So this module imports no model code: a worker costs matplotlib and one figure, not a copy
of the model stack (docs/readers-and-maps.md, "Memory").
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.grid import PolarGrid
from . import render


@dataclass(frozen=True)
class ScanOutput:
    """What one scan's files hold: the .npz arrays and the picture's panels, per cell of the grid."""

    stem: str
    arrays: dict[str, np.ndarray]  # the .npz members
    title: str
    prob_label: str  # "generated C" or "Python": whose probabilities the first panel shows
    cell_prob: np.ndarray  # float64 [n_cells], NaN where unknown
    cell_truth: np.ndarray | None  # int8 [n_cells], -1 unknown; None without labels
    cell_decision: np.ndarray  # int8 [n_cells], -1 unknown
    wrong_title: str
    p_threshold: float


def write_scan(output: ScanOutput, grid: PolarGrid, out: Path) -> None:
    """``out/<stem>.npz`` and ``out/<stem>.png``: P(traversable), and with labels the ground truth and
    the wrong cells."""
    np.savez(out / f"{output.stem}.npz", grid=np.array(json.dumps(grid.to_dict())), **output.arrays)
    panels = [(f"P(traversable), {output.prob_label}", render.prob_colours(output.cell_prob))]
    if output.cell_truth is not None:
        panels += [("ground truth", render.truth_colours(output.cell_truth)),
                   (output.wrong_title, render.error_colours(output.cell_decision, output.cell_truth))]
    render.scan_figure(out / f"{output.stem}.png", grid, output.title, panels, output.p_threshold,
                       legend=output.cell_truth is not None)
