"""The polar grid: which cell each LiDAR point falls in, and the points grouped per cell.

Binning (docs/features.md §1; every choice here is what the C port reproduces):

* planar range  rho = sqrt(x*x + y*y)  (float64).  Deviation from the reference, which bins on
  the 3-D norm: TravKAN projects the cloud on the ground plane.
* a point is in the grid only if  r_min < rho < r_max  (both strict, as in the reference).
* ring    k = floor((rho - r_min) / dr),  dr = (r_max - r_min) / rings; k is clamped to
  rings - 1 (a rho a hair below r_max can round up to k = rings).
* azimuth phi = atan2(y, x), counter-clockwise from +x (forward on KITTI), plus 2*pi where
  negative, so phi is in [0, 2*pi]; sector j = floor(phi / dtheta), dtheta = 2*pi / sectors, and
  j = sectors (phi rounded to 2*pi) wraps to 0.  (The reference measures from +y; the numbering
  does not change any feature.)
* flat cell id = j * rings + k (sector-major, as the table format says).
* a cell is *valid* when it holds at least ``min_points`` points; only valid cells get features
  and labels.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


MAX_CELLS = 2**20  # 128x the default grid; per-cell arrays of a scan stay a few MB
# A point the features use has |x|, |y|, |z| < 2^BOUND_EXP m (and each intensity it is read for below
# 2^BOUND_EXP full scales, features.channel_bound): bounds that keep every feature finite in float32,
# powers of two so that the C tests them on the bits (docs/features.md 2.4); the grid lies within.
BOUND_EXP = 20
COORD_BOUND = 2.0**BOUND_EXP
MIN_RING_WIDTH = 1e-3  # m: keeps the smallest cell's area, and so surface_density, finite in float32


class GridError(ValueError):
    """A grid setting out of range; ``setting`` names the PolarGrid field."""

    def __init__(self, setting: str, message: str):
        super().__init__(message)
        self.setting = setting


@dataclass(frozen=True)
class PolarGrid:
    """rings x sectors cells over the planar-range annulus (r_min, r_max)."""

    rings: int = 64
    sectors: int = 128
    r_min: float = 3.0
    r_max: float = 40.0
    min_points: int = 4

    def __post_init__(self) -> None:
        for setting in ("rings", "sectors"):
            if getattr(self, setting) < 1:
                raise GridError(setting, f"grid needs rings >= 1 and sectors >= 1, got {self.rings} x {self.sectors}")
        if self.n_cells > MAX_CELLS:
            raise GridError("sectors", f"grid of {self.rings} x {self.sectors} cells exceeds {MAX_CELLS} cells")
        if not 0.0 <= self.r_min < COORD_BOUND:
            raise GridError("r_min", f"grid needs 0 <= r_min < r_max <= {COORD_BOUND:.0f} m, got r_min {self.r_min}")
        if not self.r_min < self.r_max <= COORD_BOUND:
            raise GridError("r_max", f"grid needs r_min < r_max <= {COORD_BOUND:.0f} m (2^{BOUND_EXP}, the coordinate "
                            f"bound of the features), got {self.r_min}..{self.r_max}")
        if not self.dr >= MIN_RING_WIDTH:
            raise GridError("rings", f"rings of (r_max - r_min) / rings = {self.dr:g} m are narrower than "
                            f"{MIN_RING_WIDTH:g} m")
        if self.min_points < 1:
            raise GridError("min_points", f"grid needs min_points >= 1, got {self.min_points}")

    @property
    def n_cells(self) -> int:
        return self.rings * self.sectors

    @property
    def dr(self) -> float:
        return (self.r_max - self.r_min) / self.rings

    @property
    def dtheta(self) -> float:
        return 2.0 * math.pi / self.sectors

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PolarGrid":
        return cls(int(d["rings"]), int(d["sectors"]), float(d["r_min"]), float(d["r_max"]), int(d["min_points"]))

    def ring_area(self, ring: np.ndarray) -> np.ndarray:
        """Ground area (m^2) of one cell of ring k: (dtheta/2) * (r_out^2 - r_in^2).

        r_in = r_min + k*dr, r_out = r_min + (k+1)*dr: the fixed form of the reference's area bug
        (which used k*dr without r_min, indexed by the wrong ring).
        """
        k = np.asarray(ring, dtype=np.float64)
        r_in = self.r_min + k * self.dr
        r_out = self.r_min + (k + 1.0) * self.dr
        return 0.5 * self.dtheta * (r_out * r_out - r_in * r_in)

    def cell_of(self, xyz: np.ndarray) -> np.ndarray:
        """Flat cell id per point (int64 [n]); -1 for points outside r_min < rho < r_max."""
        x = xyz[:, 0]
        y = xyz[:, 1]
        rho = x * x
        rho += y * y
        np.sqrt(rho, out=rho)
        ring = rho - self.r_min
        ring /= self.dr
        np.floor(ring, out=ring)
        np.minimum(ring, self.rings - 1, out=ring)
        cell = np.arctan2(y, x)  # becomes phi, then the sector, then the flat id (exact small integers)
        cell[cell < 0.0] += 2.0 * math.pi
        cell /= self.dtheta
        np.floor(cell, out=cell)
        cell[cell >= self.sectors] -= self.sectors
        cell *= self.rings
        cell += ring
        cell[(rho <= self.r_min) | (rho >= self.r_max)] = -1.0
        return cell.astype(np.int64)

    def bin(self, xyz: np.ndarray) -> "Binning":
        """Group the points of the valid cells, sorted by cell id, for per-cell reductions."""
        cell = self.cell_of(xyz)
        counts_all = np.bincount(cell + 1, minlength=self.n_cells + 1)[1:]
        valid = counts_all >= self.min_points
        kept = np.flatnonzero(np.concatenate(([False], valid))[cell + 1])
        # A stable sort on a 16-bit key is numpy's radix sort: O(n), and it keeps scan order inside a cell.
        key_type = np.uint16 if self.n_cells <= np.iinfo(np.uint16).max else np.int64
        order = kept[np.argsort(cell[kept].astype(key_type), kind="stable")]
        cell_ids = np.flatnonzero(valid)
        counts = counts_all[cell_ids]
        starts = np.zeros(cell_ids.shape[0], dtype=np.int64)
        np.cumsum(counts[:-1], out=starts[1:])
        return Binning(cell, order, cell_ids, counts, starts)


@dataclass(frozen=True)
class Binning:
    """Points of the valid cells grouped by cell.

    point_cell: int64 [n] flat cell id of every scan point (-1 outside the grid);
    order: int64 [P] scan indices of the points of valid cells, sorted by cell id (stable);
    cell_ids: int64 [m] the valid cells, ascending; counts / starts: int64 [m] each cell's
    number of points and first position in ``order`` (segments for ``np.add.reduceat``).
    """

    point_cell: np.ndarray
    order: np.ndarray
    cell_ids: np.ndarray
    counts: np.ndarray
    starts: np.ndarray

    @property
    def n_cells(self) -> int:
        return int(self.cell_ids.shape[0])

    def segment_of_points(self) -> np.ndarray:
        """For each position in ``order``, the index (0..m-1) of its cell."""
        return np.repeat(np.arange(self.n_cells), self.counts)
