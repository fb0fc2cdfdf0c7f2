"""Ground-truth cell labels from per-point semantic labels (docs/features.md §3, the reference rule).

For a valid cell with t = #traversable points, u = #labelled non-traversable points,
road = #road points, side = #sidewalk points, the rules apply in order:
  1. road > 0 and side > 0  -> not traversable (a curb / boundary cell)
  2. u > 3                  -> not traversable
  3. t > 1                  -> traversable
  4. otherwise              -> not traversable (SemanticKITTI) / dropped (nuScenes)

SemanticKITTI (``& 0xFFFF`` ids): T = {40 road, 44 parking, 48 sidewalk, 49 other-ground,
60 lane-marking}, labelled = id > 1 (0 unlabeled and 1 outlier are not counted), so every
valid cell gets a label.  nuScenes lidarseg: T = {24 driveable_surface, 25 flat.other,
26 sidewalk, 27 terrain}, labelled = id > 0; the reference comments the final else out, so a
cell matching no rule is dropped.

Terrain policy (the design note's open decision): "reference" (default) keeps each reference
as it is -- SemanticKITTI 72 terrain is an obstacle, nuScenes 27 terrain is traversable;
"traversable" / "non-traversable" force terrain into / out of T for both schemes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, param
from .grid import Binning

TERRAIN_POLICIES = ("reference", "traversable", "non-traversable")


@dataclass(frozen=True)
class LabelRule:
    """One dataset's label vocabulary for the cell rule."""

    traversable: frozenset[int]
    road: int
    sidewalk: int
    terrain: int
    min_labelled: int  # ids >= this count as labelled
    else_drops: bool  # rule 4: drop the cell (True) or call it non-traversable (False)


RULES = {
    "semantickitti": LabelRule(frozenset({40, 44, 48, 49, 60}), road=40, sidewalk=48, terrain=72, min_labelled=2, else_drops=False),
    "nuscenes": LabelRule(frozenset({24, 25, 26, 27}), road=24, sidewalk=26, terrain=27, min_labelled=1, else_drops=True),
}


def traversable_set(scheme: str, terrain: str = "reference") -> frozenset[int]:
    """The traversable ids of a label scheme under a terrain policy."""
    if scheme not in RULES:
        raise InputError(f"label scheme {scheme!r} is unknown (choose {', '.join(RULES)})")
    if terrain not in TERRAIN_POLICIES:
        raise InputError(f"{param('terrain')}: unknown policy {terrain!r} (choose {', '.join(TERRAIN_POLICIES)})")
    rule = RULES[scheme]
    if terrain == "traversable":
        return rule.traversable | {rule.terrain}
    if terrain == "non-traversable":
        return rule.traversable - {rule.terrain}
    return rule.traversable


def cell_labels(point_labels: np.ndarray, binning: Binning, scheme: str = "semantickitti", terrain: str = "reference") -> tuple[np.ndarray, np.ndarray]:
    """Labels of the binning's valid cells: (y int8 [m], 1 traversable / 0 not; keep bool [m]).

    ``point_labels`` are the scan's semantic ids [n] (already ``& 0xFFFF``); ``keep`` is False for
    cells the scheme drops (nuScenes cells matching no rule).  Counts come from one bincount per
    class group over the cell-sorted points; no loop over cells.
    """
    t_ids = traversable_set(scheme, terrain)  # validates scheme and policy
    rule = RULES[scheme]
    ids = np.asarray(point_labels)[binning.order].astype(np.int64)
    seg = binning.segment_of_points()
    m = binning.n_cells

    def count(mask: np.ndarray) -> np.ndarray:
        return np.bincount(seg[mask], minlength=m)

    is_t = np.isin(ids, np.fromiter(t_ids, dtype=np.int64))
    t = count(is_t)
    u = count((ids >= rule.min_labelled) & ~is_t)
    boundary = (count(ids == rule.road) > 0) & (count(ids == rule.sidewalk) > 0)
    obstacle = boundary | (u > 3)
    traversable = ~obstacle & (t > 1)
    keep = obstacle | traversable if rule.else_drops else np.ones(m, dtype=bool)
    return traversable.astype(np.int8), keep
