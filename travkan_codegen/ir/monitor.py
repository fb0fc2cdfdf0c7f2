"""The domain monitor: which cells lie outside a model's training domain, and one warning line when
a scan holds too many of them.

A cell is out of the model's domain when some normalised input z = clamp((x - mean) / std, -clip,
clip) lies beyond the model's training range by more than its margin (``IR.domain``; for a TravKAN
checkpoint, its first-layer grid range: ``lowering.extrapolation``) -- the generated code's
NAME_OUT_OF_DOMAIN flag, computed the same way (``reference.out_of_domain``). ``features``,
``evaluate`` and ``map`` count such cells per scan and warn when a scan has more than
``WARN_SHARE`` of its cells outside: the model has not seen this sensor (or scene) and will
extrapolate there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..errors import param
from .manifest import Domain, Normalization
from .reference import normalize, out_of_domain

WARN_SHARE = 0.2


@dataclass(frozen=True)
class Monitor:
    """A model's normalisation and domain, and its name for messages."""

    normalization: Normalization
    domain: Domain
    label: str

    @classmethod
    def of(cls, model, label: str) -> "Monitor | None":
        """The monitor of an IR or a TravKAN checkpoint; None for a model without a domain (a manifest
        that states none, a baseline family)."""
        if hasattr(model, "normalization"):  # an IR
            return None if model.domain is None else cls(model.normalization, model.domain, label)
        if not hasattr(model, "layers"):
            return None
        from .lowering import extrapolation, model_normalization  # the torch side, only for a checkpoint

        return cls(model_normalization(model), extrapolation(model).domain, label)

    def outside(self, X: np.ndarray) -> np.ndarray:
        """Rows [n] of raw features X [n, d] outside the domain (bool)."""
        return out_of_domain(self.domain, normalize(self.normalization, X)[0])

    def shares(self, X: np.ndarray, frame_id: np.ndarray) -> dict[str, float]:
        """{frame id: share of its rows outside the domain}."""
        out = self.outside(X)
        frames, inverse = np.unique(np.asarray(frame_id).astype(str), return_inverse=True)
        counts = np.bincount(inverse, minlength=frames.size)
        return dict(zip(frames.tolist(), (np.bincount(inverse, weights=out, minlength=frames.size) / counts).tolist()))


def warning(shares: Mapping[str, float], label: str) -> str | None:
    """One line when some scan has more than WARN_SHARE of its cells outside the domain, or None."""
    over = {k: v for k, v in shares.items() if v > WARN_SHARE}
    if not over:
        return None
    worst = max(over, key=over.get)
    return (f"{len(over)} of {len(shares)} scans have more than {100 * WARN_SHARE:g} % of their cells outside the "
            f"domain of {label} (worst: {worst}, {100 * over[worst]:.1f} %): its decisions there are extrapolation; "
            f"declare the sensor's intensity scale (features {param('intensity_scale')}) or retrain on this sensor "
            f"(README, \"A new sensor\")")
