"""The IR between the symbolic stage and emission: ``manifest`` (dataclasses, JSON, validation),
``tree`` (a symbolic edge's expression tree and its visitors) with ``expr`` (its bounded grammar),
``lowering`` (a trained TravKAN -> the spline form), ``bspline`` (the spline edge's B-splines in
NumPy) and ``reference`` (the one float64 evaluator of a manifest)."""
