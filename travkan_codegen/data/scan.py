"""The one record every reader returns and every feature extractor consumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Scan:
    """One LiDAR sweep in the sensor frame.

    xyz: float64 [n, 3]; remission: float64 [n] as stored (SemanticKITTI 0..1, nuScenes 0..255,
    Ouster SIGNAL/NEAR_IR); reflectivity: optional float64 [n] (calibrated,
    range-independent); labels: optional semantic ids [n] (uint32, already ``& 0xFFFF``
    for SemanticKITTI, lidarseg ids for nuScenes); label_scheme names which rule maps them
    to cell labels ("semantickitti" or "nuscenes"). ``source`` names the file for messages.
    remission_scale / reflectivity_scale: each channel's full-scale value as stored (the reader's
    declaration, or the user's ``intensity_scale`` / ``reflectivity_scale``); the features divide by it
    (data/intensity.py). dropped_nonfinite: the points dropped as NaN/Inf by the reader, and those
    ``features.usable_points`` drops beyond the bounds the features accept.
    """

    xyz: np.ndarray
    remission: np.ndarray
    reflectivity: np.ndarray | None = None
    labels: np.ndarray | None = None
    label_scheme: str = "semantickitti"
    source: str = ""
    frame_id: str = ""
    dropped_nonfinite: int = 0
    meta: dict = field(default_factory=dict)
    remission_scale: float = 1.0
    reflectivity_scale: float = 1.0

    def __post_init__(self) -> None:
        n = self.xyz.shape[0]
        if self.xyz.ndim != 2 or self.xyz.shape[1] != 3:
            raise ValueError(f"{self.source}: xyz must be [n, 3], got {self.xyz.shape}")
        for name in ("remission", "reflectivity", "labels"):
            arr = getattr(self, name)
            if arr is not None and arr.shape != (n,):
                raise ValueError(f"{self.source}: {name} has shape {arr.shape}, expected ({n},)")

    @property
    def n_points(self) -> int:
        return int(self.xyz.shape[0])
