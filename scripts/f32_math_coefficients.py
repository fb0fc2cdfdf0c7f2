"""Coefficients of the feature extractor's single-precision functions (templates/features/f32/):

* log.c:   ln m = s (2 + z P(z)), s = (m - 1) / (m + 1), z = s^2, |s| <= 3 - 2 sqrt(2); P of degree 2.
* angle.c: atan t = t Q(t^2) on [0, 1]; Q of degree 7.

Relative-error least squares on Chebyshev nodes, rounded to float32; prints each set as the
fragments spell them and the largest error of the fragment's float32 evaluation (all mantissas of
[1/2, 2) for ln; 2e6 points of [0, 1] for atan).  Run: ``python scripts/f32_math_coefficients.py``.
"""

from __future__ import annotations

import numpy as np

F32 = np.float32
S_MAX = 3.0 - 2.0 * np.sqrt(2.0)


def _nodes(lo: float, hi: float, n: int = 4000) -> np.ndarray:
    return lo + (hi - lo) * (np.cos(np.pi * (np.arange(n) + 0.5) / n) * 0.5 + 0.5)


def fit_log() -> np.ndarray:
    s = _nodes(-S_MAX, S_MAX)
    s = s[np.abs(s) > 1e-6]
    z = s * s
    target = (np.log((1 + s) / (1 - s)) / s - 2.0) / z
    coef, *_ = np.linalg.lstsq(np.stack([z**j for j in range(3)], axis=1), target, rcond=None)
    return coef.astype(F32)


def fit_atan() -> np.ndarray:
    t = _nodes(1e-4, 1.0)
    basis = np.stack([t * (t * t) ** k for k in range(8)], axis=1) / np.arctan(t)[:, None]
    coef, *_ = np.linalg.lstsq(basis, np.ones_like(t), rcond=None)
    return coef.astype(F32)


def log_ulp(c: np.ndarray) -> float:
    """Worst error (ulp) of templates/features/f32/log.c's float32 steps on every float of [1/2, 2)."""
    v = np.arange(0x3F000000, 0x40000000, dtype=np.uint32).view(F32)
    u = v.view(np.uint32)
    mant = u & 0x7FFFFF
    up = (mant >= 0x3504F3).astype(np.int64)
    m = ((mant | 0x3F800000).astype(np.int64) - (up << 23)).astype(np.uint32).view(F32)
    e = ((u >> 23).astype(np.int64) - 127 + up).astype(F32)
    f = m - F32(1)
    s = f / (f + F32(2))
    z = s * s
    p = (c[2] * z + c[1]) * z + c[0]
    r = (e * F32(0.693145752) + (F32(2) * s + s * (z * p))) + e * F32(1.42860677e-6)
    exact = np.log(v.astype(np.float64))
    return float(np.max(np.abs(r - exact) / np.spacing(np.abs(exact).astype(F32)).astype(np.float64)))


def atan_rel(c: np.ndarray) -> float:
    t = np.linspace(0.0, 1.0, 2_000_001).astype(F32)[1:]
    s = t * t
    p = c[-1]
    for a in c[-2::-1]:
        p = p * s + a
    exact = np.arctan(t.astype(np.float64))
    return float(np.max(np.abs(t * p - exact) / exact))


def spell(c: np.ndarray) -> str:
    return ", ".join(f"{np.format_float_positional(v, unique=True)}f" for v in c)


if __name__ == "__main__":
    c = fit_log()
    print(f"log.c   P = {spell(c)} (c0 + c1 z + c2 z^2): {log_ulp(c):.2f} ulp on [1/2, 2)")
    c = fit_atan()
    print(f"angle.c Q = {spell(c)} (c0 + c1 s + ...): {atan_rel(c):.2e} relative on [0, 1]")
