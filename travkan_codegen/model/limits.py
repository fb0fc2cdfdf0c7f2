"""Bounds a trained model must respect to become code, kept in the model stage so that the stages
above it (the IR reads them from here) and the model's own checks share one number each.

The float32 range every constant of the generated code must fit (a model's operating threshold
too), and how many edges an IR manifest may hold (training refuses a wider model before it starts).
"""

from __future__ import annotations

import numpy as np

F32_MAX = float(np.finfo(np.float32).max)
MAX_EDGES = 16384  # all layers together: a [36, 431, 2] model (18x the paper's hidden width); reads in well under a second
