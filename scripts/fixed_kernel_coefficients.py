"""Integer core polynomials of travkan_codegen/quant/kernels.py (EXP2_CORE, SIN_CORE).

Each is a least-squares fit on 4,000 Chebyshev nodes, scaled to its Q format and rounded to
integers; then the integer Horner evaluation that the generated code performs (ops.Affine / ops.Mul:
64-bit products, round half up) runs on every one of its 2^24 inputs and is compared with the
exact function (float64), so the printed error is the core's exact worst case, in units of its
last bit (Q30). The smallest degree whose error stays within 4,096 units (2^-18 of the kernel's range: below the other
roundings an edge sees, see docs/fixed-point.md) is kept.
Run: ``python scripts/fixed_kernel_coefficients.py`` (prints the two tuples as kernels.py spells them).
"""

from __future__ import annotations

import numpy as np


def fit(fn, lo: float, hi: float, degree: int, nodes: int = 4000) -> np.ndarray:
    """Least-squares coefficients (lowest power first) of fn on Chebyshev nodes of [lo, hi]."""
    t = (lo + hi) / 2 + (hi - lo) / 2 * np.cos(np.pi * (np.arange(nodes) + 0.5) / nodes)
    basis = np.stack([t**j for j in range(degree + 1)], axis=1)
    coef, *_ = np.linalg.lstsq(basis, fn(t), rcond=None)
    return coef


def horner(t: np.ndarray, t_frac: int, coef: tuple[int, ...]) -> np.ndarray:
    """The integer Horner of kernels.Builder.horner on int64 codes t (coefficients in the result's Q)."""
    s = t_frac
    half = 1 << (s - 1)
    acc = (t * coef[-1] + coef[-2] * 2**s + half) >> s
    for c in coef[-3::-1]:
        acc = (acc * t + half + c * 2**s) >> s
    return acc


BITS = 24  # kernels.TURN_BITS: the reduced argument's fraction bits
CHUNK = 2**20


def mul_hi(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """ops.MulHi: (a * b + 2^31) >> 32, the Armv7E-M SMMULR."""
    return (a * b + 2**31) >> 32


def exp2_core(degree: int) -> tuple[tuple[int, ...], float]:
    """2^30 * 2^-t on t = f / 2^24, f in 0 .. 2^24 - 1: coefficient i in Q(30 + i), Horner by MulHi on
    t in Q31 (kernels.exp), so every partial sum keeps its own format."""
    coef = tuple(int(round(c * 2.0 ** (30 + i))) for i, c in enumerate(fit(lambda t: 2.0 ** -t, 0.0, 1.0, degree)))
    worst = 0.0
    for start in range(0, 2**BITS, CHUNK):
        t = np.arange(start, start + CHUNK, dtype=np.int64) * 2 ** (31 - BITS)
        acc = np.full(t.shape, coef[-1], dtype=np.int64)
        for c in coef[-2::-1]:
            acc = mul_hi(acc, t) + c
        worst = max(worst, float(np.max(np.abs(acc - 2.0**30 * 2.0 ** -(t / 2.0**31)))))
    return coef, worst


def sin_core(degree: int) -> tuple[tuple[int, ...], float]:
    """-sin(pi z) / z = P(z^2) in Q28, z = s / 2^23 for s in -2^23 .. 2^23 - 1, z^2 in Q30; the error of
    z * P(z^2) in Q30 (kernels.sin: Builder.mul rounds to nearest)."""
    def p(q):
        z = np.sqrt(q)
        return np.where(z > 0, -np.sin(np.pi * z) / np.where(z > 0, z, 1.0), -np.pi)

    coef = tuple(int(round(c * 2.0**28)) for c in fit(p, 0.0, 1.0, degree))
    worst, shift = 0.0, 2 * (BITS - 1) - 30
    for start in range(-(2 ** (BITS - 1)), 2 ** (BITS - 1), CHUNK):
        s = np.arange(start, start + CHUNK, dtype=np.int64)
        acc = horner((s * s + (1 << (shift - 1))) >> shift, 30, coef)
        out = (acc * s + (1 << (28 + BITS - 1 - 30 - 1))) >> (28 + BITS - 1 - 30)
        worst = max(worst, float(np.max(np.abs(out - 2.0**30 * -np.sin(np.pi * s / 2.0 ** (BITS - 1))))))
    return coef, worst


def smallest(core, degrees) -> tuple[int, tuple[int, ...], float]:
    for d in degrees:
        coef, err = core(d)
        if err <= 4096.0:
            return d, coef, err
    raise SystemExit(f"{core.__name__}: no degree in {list(degrees)} within 4096 units")


if __name__ == "__main__":
    for label, core, degrees in (("EXP2_CORE", exp2_core, range(4, 10)), ("SIN_CORE", sin_core, range(5, 12))):
        d, coef, err = smallest(core, degrees)
        print(f"{label} = {coef}  # degree {d}, max error {err:.2f} units of Q30 over all 2^24 inputs")
