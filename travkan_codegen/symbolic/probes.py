"""Probe cells outside the training domain, for the symbolic stage's safety check.

The Lite replaces its parent in firmware, so it must not say "traversable" where its parent says
"not" on cells unlike the training ones. Probes are such cells, each with its parent's margin:
every validation row copied with one input pushed past the model's domain (the inputs in turn,
alternating sides, uniformly up to ``PUSH`` normalised units beyond the domain's end, clipped at
the normalisation's clip), and the rows of the shifted tables the user gives (``shift_val``:
another sensor's or another scene's cells, labelled or not). The share that counts is the probe
cells where the Lite as exported by default (its own threshold, the default out-of-domain policy)
says go and the parent, at its threshold, says stop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..ir.manifest import DEFAULT_OOD, Domain
from ..ir.reference import FLAG_OUT_OF_DOMAIN, out_of_domain, traversable

PUSH = 1.0  # normalised units past the domain's end: four times the default margin, so most probes are out of it
SEED = 3


@dataclass(frozen=True)
class Probes:
    """Normalised probe rows z [n, d] with the parent's margin on each, the source of each row
    (index into ``names``: the pushed validation rows first, then each shifted table) and the
    out-of-domain flag of each (``reference.out_of_domain``)."""

    z: np.ndarray
    parent_margin: np.ndarray
    source: np.ndarray
    names: tuple[str, ...]
    flags: np.ndarray

    @classmethod
    def build(cls, parts: list[tuple[str, np.ndarray]], parent_margin, domain: Domain) -> "Probes":
        """From (name, normalised rows) parts; ``parent_margin(z)`` gives the parent's margin."""
        z = np.concatenate([p for _, p in parts])
        source = np.concatenate([np.full(len(p), k) for k, (_, p) in enumerate(parts)])
        flags = np.where(out_of_domain(domain, z), FLAG_OUT_OF_DOMAIN, 0)
        return cls(z, parent_margin(z), source, tuple(name for name, _ in parts), flags)

    def unsafe(self, lite_margin: np.ndarray, lite_threshold: float, parent_threshold: float,
               ood: str = DEFAULT_OOD) -> np.ndarray:
        """Per probe row: the Lite says go (at its threshold, under ``ood``) where the parent says stop."""
        return traversable(lite_margin, self.flags, lite_threshold, ood) & ~(self.parent_margin > parent_threshold)

    def shares(self, unsafe: np.ndarray) -> dict[str, dict]:
        """Rows and unsafe share (percent) per source, for the report."""
        return {name: {"rows": int(np.sum(self.source == k)),
                       "unsafe_percent": float(100.0 * unsafe[self.source == k].mean()) if np.any(self.source == k) else 0.0}
                for k, name in enumerate(self.names)}


def pushed(z: np.ndarray, domain: Domain, clip: float, dist: float | None = None) -> np.ndarray:
    """Each row of z [n, d] with input (row mod d) pushed past the domain's end, above it for
    even passes over the inputs and below it for odd ones, by U(0, PUSH] (or ``dist``), clipped at
    +-clip."""
    n, d = z.shape
    rows = np.arange(n)
    cols = rows % d
    above = (rows // d) % 2 == 0
    dist = np.random.default_rng(SEED).uniform(0.0, PUSH, n) if dist is None else np.full(n, dist)
    lo, hi = np.asarray(domain.lo)[cols], np.asarray(domain.hi)[cols]
    out = z.copy()
    out[rows, cols] = np.clip(np.where(above, hi + dist, lo - dist), -clip, clip)
    return out
