"""Polar grid: binning rules (planar range, strict bounds, sector wrap) and the per-cell segments."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from travkan_codegen.data.grid import PolarGrid


def _brute_cell(grid: PolarGrid, p: np.ndarray) -> int:
    """The binning rule of grid.py written out point by point with the math module."""
    rho = math.sqrt(p[0] * p[0] + p[1] * p[1])
    if not (grid.r_min < rho < grid.r_max):
        return -1
    ring = min(int(math.floor((rho - grid.r_min) / grid.dr)), grid.rings - 1)
    phi = math.atan2(p[1], p[0])
    if phi < 0:
        phi += 2 * math.pi
    sector = int(math.floor(phi / grid.dtheta)) % grid.sectors
    return sector * grid.rings + ring


def test_grid_defaults_and_json_round_trip():
    g = PolarGrid()
    assert (g.rings, g.sectors, g.r_min, g.r_max, g.min_points) == (64, 128, 3.0, 40.0, 4)
    assert g.n_cells == 8192 and g.dr == pytest.approx(0.578125)
    assert PolarGrid.from_dict(json.loads(json.dumps(g.to_dict()))) == g


@pytest.mark.parametrize("kwargs", [dict(rings=0), dict(sectors=0), dict(r_min=5.0, r_max=5.0), dict(r_min=-1.0), dict(min_points=0)])
def test_grid_rejects_bad_geometry(kwargs):
    with pytest.raises(ValueError):
        PolarGrid(**kwargs)


def test_grid_hand_points():
    g = PolarGrid()
    pts = np.array([
        [3.0, 0.0, 0.0],          # rho == r_min: outside (strict)
        [40.0, 0.0, 0.0],         # rho == r_max: outside (strict)
        [3.0 + 1e-9, 0.0, 0.0],   # ring 0, sector 0
        [0.0, 10.0, -1.7],        # phi = pi/2 -> sector 32
        [-10.0, 0.0, 0.0],        # phi = pi -> sector 64
        [10.0, -1e-12, 0.0],      # phi just below 2 pi -> last sector
        [10.0, 0.0, 100.0],       # planar range 10 (3-D norm 100 would be outside)
        [2.0, 2.0, 0.0],          # rho 2.83 < r_min
        [39.999999999, 0.0, 0.0],  # last ring
        [10.0, -1e-300, 0.0],     # phi = -1e-301 + 2 pi rounds to 2 pi: wraps to sector 0
    ])  # fmt: skip
    ring10 = int((10.0 - 3.0) // g.dr)
    expected = [-1, -1, 0, 32 * 64 + ring10, 64 * 64 + ring10, 127 * 64 + ring10, ring10, -1, 63, ring10]
    assert g.cell_of(pts).tolist() == expected


def test_grid_matches_brute_force_rule():
    rng = np.random.default_rng(1)
    g = PolarGrid(rings=16, sectors=32, r_min=2.0, r_max=30.0)
    pts = rng.uniform(-35, 35, size=(3000, 3))
    # exact ring boundaries too (sqrt is correctly rounded everywhere; atan2 is not, so sector
    # boundaries are only tested away from the last few ulps, see docs/features.md)
    r = 2.0 + np.arange(1, g.rings) * g.dr
    centres = (np.arange(g.sectors) + 0.5) * g.dtheta
    pts = np.vstack([pts, np.c_[r, np.zeros_like(r), r], np.c_[10 * np.cos(centres), 10 * np.sin(centres), centres]])
    assert g.cell_of(pts).tolist() == [_brute_cell(g, p) for p in pts]


def test_grid_ring_area_covers_the_annulus():
    g = PolarGrid()
    area = g.ring_area(np.arange(g.rings)).sum() * g.sectors
    assert area == pytest.approx(math.pi * (g.r_max**2 - g.r_min**2), rel=1e-12)
    # the fixed reference bug: the area grows with the ring and starts at r_min
    a0 = g.ring_area(np.array([0]))[0]
    assert a0 == pytest.approx(0.5 * g.dtheta * ((3.0 + g.dr) ** 2 - 9.0))


@pytest.mark.parametrize("grid", [PolarGrid(rings=8, sectors=16, min_points=3), PolarGrid(rings=300, sectors=300, min_points=2)])
def test_grid_bin_segments(grid):
    """Segments list exactly the points of cells with >= min_points, in scan order within a cell."""
    rng = np.random.default_rng(2)
    pts = rng.uniform(-45, 45, size=(20000, 3))
    b = grid.bin(pts)
    cell = np.array([_brute_cell(grid, p) for p in pts])
    assert np.array_equal(b.point_cell, cell)
    ids, counts = np.unique(cell[cell >= 0], return_counts=True)
    assert np.array_equal(b.cell_ids, ids[counts >= grid.min_points])
    assert np.array_equal(b.counts, counts[counts >= grid.min_points])
    assert b.n_cells > 0 and (b.counts >= grid.min_points).all()
    assert b.starts[0] == 0 and np.array_equal(np.diff(b.starts), b.counts[:-1])
    seg = b.segment_of_points()
    assert np.array_equal(cell[b.order], b.cell_ids[seg])
    for k in (0, b.n_cells // 2, b.n_cells - 1):
        members = b.order[b.starts[k] : b.starts[k] + b.counts[k]]
        assert np.array_equal(members, np.flatnonzero(cell == b.cell_ids[k]))


def test_grid_bin_empty_and_underfilled():
    g = PolarGrid()
    assert g.bin(np.empty((0, 3))).n_cells == 0
    three = np.array([[10.0, 0.1, 0.0], [10.01, 0.1, 0.0], [10.02, 0.1, 0.0]])
    b = g.bin(three)
    assert b.n_cells == 0 and b.order.size == 0
