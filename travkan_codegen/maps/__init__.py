"""Traversability maps a person can look at: ``predict`` (P(traversable) per cell by the Python
path or the generated C), ``render`` (bird's-eye PNGs of the polar grid), ``run`` (a recording
-> per-scan PNG + .npz, an overview, a summary; the ``map`` verb)."""
