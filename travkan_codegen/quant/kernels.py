"""Integer kernels -- e^u, 1/v, tanh, sin/cos, silu -- built from the ops of quant/ops.py while they run.

A ``Builder`` appends ops to a program and runs each one at once on every input code the program
can see (all of them: an edge's input is one int16 code, so there are at most 65,536), so each
format below is chosen from the exact range of the values it holds, and no choice can overflow.
A product too wide for 32 bits (and every scaling by a constant that is not a power of two) is the
floored high word of a 32 x 32-bit product, its operands first shifted left as far as int32 allows:
one SMULL (Armv7-M) and no 64-bit shift, at most ~1.25 units of the result's last bit off. The
kernels are range reductions to a fixed core polynomial, evaluated by Horner in such products:

* e^u = 2^-v, v = -u log2(e) in Q24, k = floor(v), t = v - k = v & (2^24 - 1): EXP2_CORE
  approximates 2^-t on t in [0, 1) (its coefficient i in Q(30 + i), so Horner by the floored high
  word of a 32 x 32-bit product keeps every partial sum in its own format: one SMULL, or SMMUL);
  the result is the core shifted right by k + 30 - frac (rounded, at least 1, at most 31).
* sin: w = u / (2 pi) turns in Q24, z = 2 (its fraction - 1/2) in [-1, 1) (the same integer, in
  Q23): sin(2 pi w) = -sin(pi z) = z * P(z^2) with SIN_CORE (Q28); cos is sin a quarter turn on.
* 1/v for v of one sign: the divisor narrowed to 16 bits, one 32-bit division of 2^30.
* tanh(u) = sign(u) (1 - e) / (1 + e), e = e^(-2|u|) in Q28, one 32-bit division.
* silu(x) = x / (1 + e^(-x)): sigma(|x|) = 2^30 / (1 + e^(-|x|)) by one division, 1 - sigma for x < 0.

The cores' integer coefficients come from scripts/fixed_kernel_coefficients.py (fitted once, kept
here as integers so the generated code never depends on a machine's floating point); the error of
every kernel is not modelled but measured: the error bound (quant/bound.py) evaluates each edge
exhaustively, kernel included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import ops
from .ops import INT32, OverflowRefused, Program, magnitude

LOG2E = 1.0 / math.log(2.0)
TURN_BITS = 24  # the reduced argument (powers of two for e^u, turns for sin) in Q24
# 2^-t ~ sum_i EXP2_CORE[i] * t^i / 2^(30 + i) on t in [0, 1) (t in Q31 at run time): coefficient i in Q(30 + i)
EXP2_CORE = (1073739778, -1488314975, 1028383590, -457215018, 117544518)
# -sin(pi z) ~ z * sum_i SIN_CORE[i] * (z^2)^i / 2^28 on z in [-1, 1) (z in Q23, z^2 in Q30)
SIN_CORE = (-843314804, 1387193545, -684509937, 160672194, -21675577, 1634631)


class Refused(ValueError):
    """A formula the fixed-point target cannot represent (the message says why; the caller names the edge)."""


@dataclass(frozen=True)
class QV:
    """A runtime value: its name in the program and its fractional bits (it stands for code / 2^frac)."""

    name: str
    frac: int


def frac_for(maxabs: float, limit: int = 2**31) -> int:
    """The most fractional bits with maxabs * 2^frac below limit, with 1/64 headroom for rounding."""
    if not maxabs > 0.0:
        return 30
    if not math.isfinite(maxabs):
        raise Refused("a value is not finite on the edge's domain")
    ratio = limit * (1 - 2**-6) / maxabs  # inf for a subnormal maxabs: the finest format, 62 bits
    frac = 62 if math.isinf(ratio) else int(np.clip(math.floor(math.log2(ratio)), -60, 62))
    if math.ldexp(maxabs, frac) >= limit:  # beyond the coarsest format (|v| above ~2^90 for int32)
        raise Refused(f"a value of magnitude {maxabs:.3g} fits no format")
    return frac


class Builder:
    """A program under construction, run as it grows on every input code (``x``, in Q``frac``)."""

    def __init__(self, prefix: str, x: np.ndarray, frac: int) -> None:
        self.prefix = prefix
        self.program = Program(input=f"{prefix}x")
        self.env = {self.program.input: np.asarray(x, dtype=np.int64)}
        self.x = QV(self.program.input, frac)

    def codes(self, v: QV) -> np.ndarray:
        return self.env[v.name]

    def real(self, v: QV) -> np.ndarray:
        return self.codes(v) / 2.0**v.frac

    def maxabs(self, v: QV) -> float:
        c = self.codes(v)
        return float(np.max(np.abs(c))) / 2.0**v.frac if c.size else 0.0

    def emit(self, op: ops.Op, frac: int) -> QV:
        out = op.apply(self.env)
        if out.size and not (INT32[0] <= out.min() and out.max() <= INT32[1]):
            raise OverflowRefused(f"{op.out}: a value leaves int32")
        self.program.ops.append(op.widen(self.env))
        self.env[op.out] = out
        return QV(op.out, frac)

    def name(self) -> str:
        return f"{self.prefix}{len(self.program.ops)}"

    # -- arithmetic on values -----------------------------------------------------------------
    def headroom(self, v: QV) -> int:
        """The most bits v's codes can be shifted left by and stay inside int32."""
        return max(0, 31 - magnitude(self.codes(v)).bit_length())

    def shifted_left(self, v: QV, bits: int) -> QV:
        """v's codes times 2^bits (exact, within headroom), still standing for v's values."""
        if bits <= 0:
            return v
        return self.emit(ops.Affine(self.name(), v.name, 2**bits, 0, 0), v.frac + bits)

    def scale(self, v: QV, c: float, frac: int, add: float = 0.0) -> QV:
        """c * v + add in Q``frac``: exact where c * 2^(frac - v.frac) is a power of two, else the high
        word of v (shifted left as far as int32 allows) times a 31-bit constant, in Q``frac`` or, where
        the result needs more bits than such a product holds (its high word is below 2^30), in a bit or two fewer."""
        t = c * 2.0 ** (frac - v.frac)
        if t == 0.0 or not math.isfinite(t):
            raise Refused(f"constant {c!r} cannot scale a value")
        k = math.log2(abs(t))
        if k == int(k):
            mul, shift = (int(math.copysign(2**int(k), t)), 0) if k >= 0 else (int(math.copysign(1, t)), int(-k))
            return self.emit(ops.Affine(self.name(), v.name, mul, round(add * 2.0 ** (frac + shift)), shift), frac)
        # the product v * 2^e * mul >> (32 + s), mul = t * 2^T (T = 32 + s - e) as large as int32 allows,
        # e within v's headroom
        least = 32 - self.headroom(v)
        T = min(30 - math.floor(k), 62)
        if T < least:
            frac, t, T = frac - (least - T), t * 2.0 ** (T - least), least
        while abs(round(t * 2.0**T)) > INT32[1]:
            frac, t, T = (frac, t, T - 1) if T > least else (frac - 1, t / 2.0, T)
        u = self.shifted_left(v, 32 - T)
        return self.emit(ops.MulHi(self.name(), u.name, round(t * 2.0**T), round(add * 2.0**frac), max(0, T - 32)), frac)

    def to_frac(self, v: QV, frac: int) -> QV:
        return v if frac == v.frac else self.scale(v, 1.0, frac)

    def mul(self, u: QV, v: QV, frac: int, add: float = 0.0) -> QV:
        """u * v + add in Q``frac``: a 32-bit product where it fits, else the high word of a 32 x 32-bit
        one, each operand shifted left as far as int32 allows (Q``frac`` or, at the most, a bit or two fewer)."""
        shift = u.frac + v.frac - frac
        if shift >= 0:
            op = ops.Mul(self.name(), u.name, v.name, shift, round(add * 2.0**frac))
            if not op.widen(self.env).wide:
                return self.emit(op, frac)
        p, q = self.headroom(u), self.headroom(v)
        excess = u.frac + p + v.frac + q - 32 - frac  # bits the widest product holds beyond Q``frac``
        if u.name == v.name:
            p = q = p - min(p, max(excess, 0) // 2)
        else:
            q -= min(q, max(excess, 0))
            p -= min(p, max(excess - (self.headroom(v) - q), 0))
        out = u.frac + p + v.frac + q - 32
        s = max(out - frac, 0)
        a = self.shifted_left(u, p)
        b = a if u.name == v.name else self.shifted_left(v, q)
        frac = out - s
        return self.emit(ops.MulHi(self.name(), a.name, b.name, round(add * 2.0**frac), s), frac)

    def add(self, u: QV, v: QV, frac: int, subtract: bool = False) -> QV:
        """u + v (or u - v) in Q``frac``, or fewer bits where an operand is larger than the result."""
        frac = min(frac, frac_for(max(self.maxabs(u), self.maxabs(v))))
        a, b = self.to_frac(u, frac), self.to_frac(v, frac)
        return self.emit(ops.Add(self.name(), a.name, b.name, subtract), frac)

    def abs(self, v: QV) -> QV:
        return self.emit(ops.Abs(self.name(), v.name), v.frac)

    def select(self, s: QV, a: QV, b: QV, negate: bool = False) -> QV:
        return self.emit(ops.Select(self.name(), s.name, a.name, b.name, negate), a.frac)

    def clamp(self, v: QV, lo: int, hi: int) -> QV:
        """v limited to [lo, hi]; no op where every code already lies there."""
        c = self.codes(v)
        low = lo if c.size and int(c.min()) < lo else None
        high = hi if c.size and int(c.max()) > hi else None
        if low is None and high is None:
            return v
        return self.emit(ops.Clamp(self.name(), v.name, low, high), v.frac)


# -- kernels -----------------------------------------------------------------------------------
EXP2_SATURATION = 62  # 2^-v for v beyond this is taken as 2^-62: below any output format's last bit


def exp(b: Builder, u: QV, frac: int | None = None, times: float = 1.0, add: float = 0.0) -> QV:
    """e^(times * u + add) in Q``frac`` (default: the most bits its range allows)."""
    top = float(np.max(np.abs(b.real(u) * times * LOG2E + add * LOG2E), initial=0.0))
    return exp2_neg(b, b.scale(u, -times * LOG2E, min(TURN_BITS, frac_for(top)), add=-add * LOG2E), frac)


def _core(name: str, body) -> None:
    """Register a kernel's fixed core: ``body(x)`` builds its ops on the value x (names c0, c1, ...)."""
    p = Program(input="x")
    p.output = body(p, "x")
    ops.CORES[name] = p


def _exp2_core(p: Program, x: str) -> str:
    """2^30 * 2^-t, t the Q24 fraction of x (in Q31): EXP2_CORE's coefficient i in Q(30 + i), Horner
    by floored high words of 32 x 32-bit products."""
    p.ops += [ops.Mask("c0", x, TURN_BITS), ops.Affine("c1", "c0", 2 ** (31 - TURN_BITS), 0, 0)]
    c = EXP2_CORE
    p.ops.append(ops.MulHi("c2", "c1", c[-1], c[-2]))
    for i in range(len(c) - 3, -1, -1):
        p.ops.append(ops.MulHi(f"c{len(p.ops)}", p.ops[-1].out, "c1", c[i]))
    return p.ops[-1].out


def _sin_core(p: Program, x: str) -> str:
    """-sin(pi z) * 2^30, z = 2 (fraction of x in Q24 turns) - 1 in Q23: z * P(z^2) with SIN_CORE (Q28)."""
    p.ops += [ops.Mask("c0", x, TURN_BITS), ops.Affine("c1", "c0", 1, -(2 ** (TURN_BITS - 1)), 0),
              ops.Mul("c2", "c1", "c1", 2 * (TURN_BITS - 1) - 30, wide=True)]
    c = SIN_CORE
    p.ops.append(ops.Affine("c3", "c2", c[-1], c[-2] * 2**30, 30, wide=True))
    for i in range(len(c) - 3, -1, -1):
        p.ops.append(ops.Mul(f"c{len(p.ops)}", p.ops[-1].out, "c2", 30, c[i], wide=True))
    p.ops.append(ops.Mul(f"c{len(p.ops)}", p.ops[-1].out, "c1", 28 + TURN_BITS - 1 - 30, wide=True))
    return p.ops[-1].out


_core("exp2", _exp2_core)
_core("sin", _sin_core)


def exp2_neg(b: Builder, v: QV, frac: int | None = None) -> QV:
    """2^-v (e^u is 2^-v with v = -u log2(e)): v saturated at EXP2_SATURATION where its range needs
    fewer than 24 fractional bits, then in Q24: k = floor(v), 2^-(v - k) by the exp2 core in Q30,
    >> (k + 30 - frac): one op (ops.Exp2Neg), one function in the generated file."""
    if v.frac < TURN_BITS:
        v = b.to_frac(b.clamp(v, -(2**31), EXP2_SATURATION * 2**v.frac), TURN_BITS)
    codes = b.codes(v)
    k_min = int(codes.min()) >> TURN_BITS if codes.size else 0
    best = min(frac_for(2.0 ** -float(b.real(v).min())) if codes.size else 30, 29 + k_min)
    frac = best if frac is None else min(frac, best)
    return b.emit(ops.Exp2Neg(b.name(), v.name, 30 - frac), frac)


def sin(b: Builder, u: QV, times: float = 1.0, add: float = 0.0) -> QV:
    """sin(times * u + add) in Q30."""
    w = b.to_frac(b.scale(u, times / (2.0 * math.pi), TURN_BITS, add=add / (2.0 * math.pi)), TURN_BITS)
    return b.emit(ops.Call(b.name(), "sin", w.name), 30)


def reciprocal(b: Builder, v: QV) -> QV:
    """1/v for a v of one sign on every code (else Refused)."""
    codes = b.codes(v)
    negative = bool(codes.size) and int(codes.max()) < 0
    if not (negative or int(codes.min(initial=1)) > 0):
        raise Refused("a divisor reaches 0 on the edge's domain")
    a = b.scale(v, -1.0, v.frac) if negative else v
    d = b.to_frac(a, frac_for(b.maxabs(a), 2**16))
    if int(b.codes(d).min(initial=1)) < 1:
        raise Refused("a divisor's range is too wide for a 16-bit reciprocal (it spans more than 2^15)")
    r = b.emit(ops.Div(b.name(), 2**30, d.name, 0), 30 - d.frac)
    return b.scale(r, -1.0, r.frac) if negative else r


def tanh(b: Builder, u: QV, times: float = 1.0, add: float = 0.0) -> QV:
    """tanh(times * u + add) in Q15."""
    if times != 1.0 or add != 0.0:
        u = b.scale(u, times, frac_for(float(np.max(np.abs(b.real(u) * times + add)))), add=add)
    a = b.abs(u)
    e = b.clamp(exp(b, a, 28, times=-2.0), 0, 2**28)
    num = b.emit(ops.Affine(b.name(), e.name, -1, 2**28, 0), 28)
    den = b.emit(ops.Affine(b.name(), e.name, 1, 2**28, 13), 15)
    q = b.emit(ops.Div(b.name(), num.name, den.name, 2), 15)
    return b.select(u, q, q, negate=True)


def silu(b: Builder, x: QV, frac: int) -> QV:
    """x * sigmoid(x) in Q``frac``."""
    a = b.abs(x)
    e = b.clamp(exp(b, a, 28, times=-1.0), 0, 2**28)
    den = b.emit(ops.Affine(b.name(), e.name, 1, 2**28, 13), 15)
    sigma = b.emit(ops.Div(b.name(), 2**30, den.name, 0), 15)
    rest = b.emit(ops.Affine(b.name(), sigma.name, -1, 2**15, 0), 15)
    return b.mul(x, b.select(x, sigma, rest), frac)


def cos(b: Builder, u: QV, times: float = 1.0, add: float = 0.0) -> QV:
    """cos(times * u + add) in Q30: sin a quarter turn on."""
    return sin(b, u, times, add + math.pi / 2)


# the calls of the grammar with a kernel: fn(builder, u, times=t, add=a) is fn(t * u + a)
CALLS = {"exp": exp, "tanh": tanh, "sin": sin, "cos": cos}
