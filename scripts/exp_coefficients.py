"""Coefficients of templates/runtime/exp.c: e^r ~ 1 + r + c2 r^2 + ... + c6 r^6 on |r| <= ln2/2.

A relative-error least-squares fit on 2000 Chebyshev nodes (within 4e-9 of e^r, far below a
float32 ulp), rounded to float32; prints c2..c6 as the fragment spells them and the largest error
of their float32 Horner evaluation in ulp.  Run: ``python scripts/exp_coefficients.py``.
"""

from __future__ import annotations

import numpy as np

HALF_LN2 = np.log(2.0) / 2
DEGREE = 6


def fit(nodes: int = 2000) -> np.ndarray:
    r = HALF_LN2 * np.cos(np.pi * (np.arange(nodes) + 0.5) / nodes)
    basis = np.stack([r**j for j in range(2, DEGREE + 1)], axis=1)
    weight = np.exp(-r)  # relative error
    coef, *_ = np.linalg.lstsq(basis * weight[:, None], (np.exp(r) - 1 - r) * weight, rcond=None)
    return coef.astype(np.float32)


def horner_ulp(coef: np.ndarray, samples: int = 200001) -> float:
    r = np.linspace(-HALF_LN2, HALF_LN2, samples).astype(np.float32)
    c = [np.float32(1), np.float32(1), *coef]
    p = c[-1]
    for a in c[-2::-1]:
        p = (p * r + a).astype(np.float32)
    exact = np.exp(r.astype(np.float64))
    return float(np.max(np.abs(p - exact) / np.spacing(exact.astype(np.float32))))


if __name__ == "__main__":
    coef = fit()
    print(", ".join(f"{np.format_float_positional(c, unique=True)}f" for c in coef))
    print(f"max error on |r| <= ln2/2: {horner_ulp(coef):.2f} ulp")
