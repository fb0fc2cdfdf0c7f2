"""Coarse piecewise cubics: what an edge becomes when no primitive is worth its error.

A least-squares C2 cubic spline on a few breakpoints of the edge's own (weighted quantiles of its
input, or the trained grid's knots inside the data domain for the near-exact rung), emitted as one
cubic per piece in u = x - breakpoint (``ir.manifest.PPolyEdge``). The spline's B-spline
coefficients stay the free parameters (the joint refit keeps the pieces C2-continuous); the piece
polynomials are a fixed linear map of them (``conversion``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import BSpline, PPoly

from ..ir.reference import ppoly_values

DEGREE = 3
RIDGE = 1e-10
WEIGHT_FLOOR = 1e-3  # share of the sampling weight every point keeps (no zero-weight gaps in the fit)
MIN_GAP = 1e-6  # breakpoints closer than this share of the domain are merged


@dataclass(frozen=True)
class PPolyFit:
    breaks: np.ndarray   # [P + 1], strictly increasing, the data domain's ends first and last
    spline: np.ndarray   # [P + 3] B-spline coefficients on the clamped knots of ``breaks``
    pieces: np.ndarray   # [P, 4] per-piece cubic, lowest power first

    @property
    def n_pieces(self) -> int:
        return self.pieces.shape[0]

    @property
    def n_params(self) -> int:
        """Numbers the emitted edge stores: every breakpoint and four coefficients a piece."""
        return self.breaks.size + self.pieces.size

    @property
    def ops(self) -> int:
        return ops(self.n_pieces)

    @property
    def cost(self) -> float:
        return cost(self.n_pieces)

    def with_spline(self, spline: np.ndarray) -> "PPolyFit":
        return PPolyFit(self.breaks, spline, pieces_of(self.breaks, spline))


def ops(pieces: int) -> int:
    """C operations of one edge: clamp (2), piece search (pieces - 1), u, Horner (6), add into the node."""
    return pieces + 9


def cost(pieces: int) -> float:
    """Weighted C cost (families.CALL_COST units): the operations plus the table reads."""
    return float(ops(pieces) + 4)


def clean_breaks(points: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """[lo, points strictly inside, hi], sorted, without near-duplicates."""
    inner = np.sort(np.asarray(points, dtype=np.float64))
    gap = MIN_GAP * (hi - lo)
    inner = inner[(inner > lo + gap) & (inner < hi - gap)]
    kept = [lo]
    for t in inner:
        if t - kept[-1] > gap:
            kept.append(float(t))
    if hi - kept[-1] <= gap:
        kept.pop()
    return np.array(kept + [hi])


def quantile_breaks(x: np.ndarray, w: np.ndarray, pieces: int, lo: float, hi: float) -> np.ndarray:
    """Breakpoints at equal shares of the sampling weight (data-following, tails included)."""
    order = np.argsort(x, kind="stable")
    cdf = np.cumsum(w[order]) / np.sum(w)
    inner = np.interp(np.arange(1, pieces) / pieces, cdf, x[order])
    return clean_breaks(inner, lo, hi)


def knots(breaks: np.ndarray) -> np.ndarray:
    return np.concatenate([np.repeat(breaks[0], DEGREE + 1), breaks[1:-1], np.repeat(breaks[-1], DEGREE + 1)])


def design(x: np.ndarray, breaks: np.ndarray) -> np.ndarray:
    """B-spline basis [N, P + 3] at x clamped into the domain (the emitted edge clamps too)."""
    xc = np.clip(x, breaks[0], breaks[-1])
    return BSpline.design_matrix(xc, knots(breaks), DEGREE).toarray()


def conversion(breaks: np.ndarray) -> np.ndarray:
    """Per-piece cubics of every unit B-spline coefficient: [P, 4, P + 3], lowest power first."""
    return _conversion(tuple(float(b) for b in breaks))


@lru_cache(maxsize=4096)
def _conversion(breaks: tuple[float, ...]) -> np.ndarray:
    t = knots(np.asarray(breaks))
    n = t.size - DEGREE - 1
    out = np.empty((len(breaks) - 1, DEGREE + 1, n))
    for m in range(n):
        c = PPoly.from_spline(BSpline(t, np.eye(n)[m], DEGREE)).c  # [4, intervals of t], highest power first
        out[:, :, m] = c[::-1, DEGREE:DEGREE + len(breaks) - 1].T
    out.flags.writeable = False
    return out


def pieces_of(breaks: np.ndarray, spline: np.ndarray) -> np.ndarray:
    return conversion(breaks) @ spline


def fit(x: np.ndarray, y: np.ndarray, w: np.ndarray, omega: np.ndarray, breaks: np.ndarray) -> PPolyFit:
    """Weighted least squares (weights omega, floored by a share of w) on the given breakpoints."""
    a = design(x, breaks)
    scale = np.sum(omega) / max(np.sum(w), 1e-300)
    r = np.sqrt(omega + WEIGHT_FLOOR * scale * w)
    aw = a * r[:, None]
    gram = aw.T @ aw
    coef = np.linalg.solve(gram + RIDGE * np.trace(gram) / gram.shape[0] * np.eye(gram.shape[0]), aw.T @ (y * r))
    return PPolyFit(breaks, coef, pieces_of(breaks, coef))


def evaluate(breaks: np.ndarray, pieces: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The emitted semantics (clamp, piece, Horner)."""
    return ppoly_values(breaks, pieces, x)
