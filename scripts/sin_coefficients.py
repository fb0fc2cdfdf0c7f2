"""Constants of templates/runtime/sin.c: the Cody-Waite split of pi/2 for |x| <= R and the minimax
polynomials sin r ~ r + s3 r^3 + s5 r^5 + s7 r^7, cos r ~ 1 - r^2/2 + c4 r^4 + c6 r^6 + c8 r^8.

The split: k = round(x 2/pi) has |k| < 2^b (b = 10 for R = 1024), so pi/2 = P1 + P2 + P3 with P1 and
P2 of 24 - b significant bits (k*P1 and k*P2 are exact in float32) and P3 the float32 nearest the
rest; the script prints the split's residual and its largest effect, |k| * residual.  The
polynomials: discrete minimax of the relative error on 40,000 nodes of |r| <= pi/4 (1 + 2^-10)
(k is rounded in float32, so r may pass pi/4 by up to 2^-13 of it), as a linear programme
(scipy's HiGHS), rounded to float32; printed as the fragment spells them, with the largest
error of their float32 evaluation in ulp.  The fragment's whole bound (reduction included) is
measured on every float of [-R, R]: ``pytest -m slow tests/test_sin_f32.py``.
Run: ``python scripts/sin_coefficients.py``.
"""

from __future__ import annotations

import mpmath
import numpy as np
from scipy.optimize import linprog

R = 1024.0
R_MAX = np.pi / 4 * (1 + 2.0**-10)
mpmath.mp.prec = 256


def split(r: float = R) -> tuple[list[np.float32], int, float]:
    """(P1, P2, P3), the largest |k| and log2 of the residual pi/2 - (P1 + P2 + P3)."""
    k_max = int(np.ceil(r * 2 / np.pi))
    free = 24 - k_max.bit_length()
    rest, parts = mpmath.pi / 2, []
    for n in range(3):
        if n < 2:
            step = mpmath.mpf(2) ** (int(mpmath.floor(mpmath.log(abs(rest), 2))) - free + 1)
            part = np.float32(float(mpmath.nint(rest / step) * step))
        else:
            part = np.float32(float(rest))
        parts.append(part)
        rest -= mpmath.mpf(float(part))
    return parts, k_max, float(mpmath.log(abs(rest), 2))


def minimax(target: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """c minimising max |target - basis c|: least squares, then the LP on the scaled correction."""
    c0, *_ = np.linalg.lstsq(basis, target, rcond=None)
    e0 = target - basis @ c0
    scale = np.max(np.abs(e0))
    b = basis * (np.abs(c0) / scale)  # unknowns: changes of c relative to |c0|, so the LP is well scaled
    one = np.ones((len(target), 1))
    res = linprog(np.r_[np.zeros(len(c0)), 1.0], A_ub=np.block([[b, -one], [-b, -one]]),
                  b_ub=np.r_[e0, -e0] / scale, bounds=[(None, None)] * (len(c0) + 1), method="highs")
    return c0 + res.x[:-1] * np.abs(c0)


def fit(nodes: int = 40000) -> tuple[np.ndarray, np.ndarray]:
    r = R_MAX * np.sin(np.pi / 2 * np.arange(1, nodes + 1) / nodes)  # dense towards the end of the range
    w = 1 / np.sin(r)
    s = minimax((np.sin(r) - r) * w, np.stack([r**3, r**5, r**7], axis=1) * w[:, None])
    w = 1 / np.cos(r)
    c = minimax((np.cos(r) - 1 + r * r / 2) * w, np.stack([r**4, r**6, r**8], axis=1) * w[:, None])
    return s.astype(np.float32), c.astype(np.float32)


def f32_ulp(s: np.ndarray, c: np.ndarray, samples: int = 400001) -> tuple[float, float]:
    """Largest error of the fragment's float32 evaluation (its operations, in its order) on |r| <= R_MAX."""
    f = np.float32
    r = np.linspace(0, R_MAX, samples).astype(f)
    r2 = r * r
    sin = r + r * (r2 * (s[0] + r2 * (s[1] + r2 * s[2])))
    hz = f(0.5) * r2
    w = f(1) - hz
    cos = w + (((f(1) - w) - hz) + r2 * r2 * (c[0] + r2 * (c[1] + r2 * c[2])))
    out = []
    for got, exact in ((sin, np.sin(r.astype(np.float64))), (cos, np.cos(r.astype(np.float64)))):
        ulp = np.spacing(np.abs(exact).astype(f)).astype(np.float64)
        out.append(float(np.max(np.abs(got - exact) / ulp)))
    return out[0], out[1]


def spell(values) -> str:
    """float32 values as the fragment spells them (the shortest text that reads back to each)."""
    return ", ".join(str(np.float32(v)) + "f" for v in values)


if __name__ == "__main__":
    parts, k_max, residual = split()
    s, c = fit()
    print(f"R = {R:g}: |k| <= {k_max}; P1, P2, P3 = {spell(parts)}")
    print(f"residual 2^{residual:.1f}, times |k| 2^{residual + np.log2(k_max):.1f}")
    print(f"s3, s5, s7 = {spell(s)}")
    print(f"c4, c6, c8 = {spell(c)}")
    print("max error on |r| <= pi/4 (1 + 2^-10): sin {:.2f} ulp, cos {:.2f} ulp".format(*f32_ulp(s, c)))
