"""Cell labels: the reference count rule for SemanticKITTI and nuScenes, and the terrain policy."""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.data.grid import Binning, PolarGrid
from travkan_codegen.data.labels import RULES, cell_labels, traversable_set
from travkan_codegen.errors import InputError


def binning_of(cells: list[list[int]]) -> tuple[np.ndarray, Binning]:
    """A Binning whose cell k holds the points labelled cells[k] (in order), and the labels."""
    labels = np.concatenate([np.asarray(c, dtype=np.uint32) for c in cells])
    counts = np.array([len(c) for c in cells])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ids = np.arange(len(cells)) * 3
    b = Binning(np.repeat(ids, counts), np.arange(labels.size), ids, counts, starts)
    return labels, b


def brute_rule(ids: list[int], scheme: str, terrain: str) -> int | None:
    """The rule of docs/features.md §3 for one cell: 1, 0, or None (dropped)."""
    T = traversable_set(scheme, terrain)
    rule = RULES[scheme]
    t = sum(i in T for i in ids)
    u = sum(i >= rule.min_labelled and i not in T for i in ids)
    if rule.road in ids and rule.sidewalk in ids:
        return 0
    if u > 3:
        return 0
    if t > 1:
        return 1
    return None if rule.else_drops else 0


KITTI_CASES = [
    ([40] * 5, 1),                          # road
    ([40, 40, 48, 48], 0),                  # road + sidewalk: a curb cell
    ([40] * 10 + [70] * 4, 0),              # u = 4 > 3
    ([40] * 10 + [70] * 3, 1),              # u = 3: still traversable
    ([40, 0, 0, 0], 0),                     # t = 1: not enough
    ([0, 1, 0, 1, 0], 0),                   # unlabelled and outliers only
    ([72] * 5, 0),                          # terrain is an obstacle in the reference
    ([44, 44, 48, 48], 1),                  # parking + sidewalk: rule 1 only looks at road and sidewalk
    ([40, 60, 60, 0], 1),                   # lane marking is traversable
    ([252] * 4 + [40] * 6, 0),              # moving car
    ([49, 49, 1, 1, 1, 1, 1], 1),           # outliers are not counted as obstacles
]  # fmt: skip


def test_semantickitti_rule_cases():
    labels, b = binning_of([c for c, _ in KITTI_CASES])
    y, keep = cell_labels(labels, b, "semantickitti")
    assert keep.all() and y.dtype == np.int8
    assert y.tolist() == [want for _, want in KITTI_CASES]


def test_terrain_policy():
    cells = [[72] * 5, [72, 72, 40, 0], [40, 40, 48, 72]]
    labels, b = binning_of(cells)
    assert cell_labels(labels, b, "semantickitti", "reference")[0].tolist() == [0, 0, 0]
    assert cell_labels(labels, b, "semantickitti", "non-traversable")[0].tolist() == [0, 0, 0]
    assert cell_labels(labels, b, "semantickitti", "traversable")[0].tolist() == [1, 1, 0]
    assert 72 in traversable_set("semantickitti", "traversable") and 27 not in traversable_set("nuscenes", "non-traversable")


def test_nuscenes_rule_drops_unmatched_cells():
    cells = [[24] * 4, [24, 24, 26, 26], [0] * 5, [27, 27, 0, 0, 0], [24, 0, 0, 0], [9] * 4 + [24] * 3]
    labels, b = binning_of(cells)
    y, keep = cell_labels(labels, b, "nuscenes")
    assert keep.tolist() == [True, True, False, True, False, True]
    assert y[keep].tolist() == [1, 0, 1, 0]
    # terrain out of T: the terrain-only cell has t = 0 and u = 2, so it matches no rule
    y, keep = cell_labels(labels, b, "nuscenes", "non-traversable")
    assert keep[3] == False  # noqa: E712


@pytest.mark.parametrize("scheme", ["semantickitti", "nuscenes"])
@pytest.mark.parametrize("terrain", ["reference", "traversable"])
def test_random_cells_match_brute_force(scheme, terrain):
    rng = np.random.default_rng(11)
    vocab = [0, 1, 9, 24, 25, 26, 27, 30, 40, 44, 48, 49, 50, 60, 70, 72, 252]
    cells = [rng.choice(vocab, size=rng.integers(4, 15), p=None).tolist() for _ in range(400)]
    labels, b = binning_of(cells)
    y, keep = cell_labels(labels, b, scheme, terrain)
    want = [brute_rule(c, scheme, terrain) for c in cells]
    assert keep.tolist() == [w is not None for w in want]
    assert y[keep].tolist() == [w for w in want if w is not None]


def test_unknown_scheme_or_policy():
    labels, b = binning_of([[40] * 4])
    with pytest.raises(InputError, match="scheme"):
        cell_labels(labels, b, "pandaset")
    with pytest.raises(InputError, match="^terrain: unknown policy"):
        cell_labels(labels, b, "semantickitti", "maybe")


def test_kitti_frame0_labels(kitti_root):
    seq = kitti_root / "sequences" / "00"
    labels = np.fromfile(seq / "labels" / "000000.label", dtype=np.uint32) & 0xFFFF
    xyz = np.fromfile(seq / "velodyne" / "000000.bin", dtype=np.float32).reshape(-1, 4)[:, :3].astype(np.float64)
    b = PolarGrid().bin(xyz)
    y, keep = cell_labels(labels, b)
    assert keep.all() and 0.3 < y.mean() < 0.8  # both classes, road and sidewalk dominate frame 0
    y_terrain, _ = cell_labels(labels, b, terrain="traversable")
    assert (y_terrain >= y).all() and y_terrain.sum() > y.sum()
