"""The integer operations of the fixed-point model, and each one's meaning on int64 NumPy arrays.

A program is a list of ops in SSA form over named integer values (every value an int32 in C).
Each op states its arithmetic exactly -- round half up by adding half before an arithmetic
(flooring) right shift, division only of a non-negative numerator by a positive divisor -- so C
(two's complement, arithmetic ``>>``: the generated file checks both at compile time), NumPy
(int64) and ``apply`` agree bit for bit. ``apply`` is the meaning (the C and NumPy printers are
emit/integer.py's); the builder (quant/kernels.py) runs it on every input code a program can see,
so each op's ``wide`` flag (its intermediate needs 64 bits in C) and every value's range are
measured, never guessed, and an op whose intermediate could leave int64 is refused before it exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

INT32 = (-(2**31), 2**31 - 1)
INT16 = (-(2**15), 2**15 - 1)
WIDE_LIMIT = 2**62  # |intermediate| below this: exact in int64, and in C's int64_t


class OverflowRefused(ValueError):
    """An intermediate would not fit the integer types (a format choice the builder must revise)."""


def _half(shift: int) -> int:
    return 1 << (shift - 1) if shift > 0 else 0


def magnitude(v: np.ndarray) -> int:
    """The largest |v| (0 for none)."""
    return max(-int(v.min()), int(v.max())) if np.size(v) else 0


def split_constant(k: int, shift: int) -> tuple[int, int]:
    """k = q * 2^shift + r with 0 <= r < 2^shift: (p + k) >> shift == ((p + r) >> shift) + q."""
    return k >> shift, k & ((1 << shift) - 1)


def _splits(prod: np.ndarray, k: int, shift: int) -> bool:
    """Whether ((prod + r) >> shift) and q both fit int32, so C may compute the op in that order."""
    q, r = split_constant(k, shift)
    return shift > 0 and q != 0 and INT32[0] < q <= INT32[1] and INT32[0] <= _lo_hi(prod + r, shift)


def _lo_hi(v: np.ndarray, shift: int) -> int:
    """The smallest of (v >> shift) if its range fits int32, else INT32_MIN - 1."""
    w = v >> shift
    return int(w.min()) if np.size(w) and int(w.max()) <= INT32[1] else INT32[0] - 1


def _check_wide(bound: int, what: str, *constants: int) -> None:
    if bound >= WIDE_LIMIT or any(abs(c) >= WIDE_LIMIT for c in constants):
        top = max(bound, *map(abs, constants))
        raise OverflowRefused(f"{what}: an intermediate or a constant (up to 2^{top.bit_length()}) exceeds int64")


@dataclass(frozen=True)
class Op:
    out: str

    def inputs(self) -> tuple[str, ...]:
        return ()

    def apply(self, env: Mapping[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError

    def widen(self, env: Mapping[str, np.ndarray]) -> "Op":
        """This op with ``wide`` set from its inputs' actual values (C needs int64 for it)."""
        return self


@dataclass(frozen=True)
class Affine(Op):
    """out = (a * mul + add + half) >> shift; ``rounded`` False: no half (floor)."""

    a: str
    mul: int
    add: int
    shift: int
    rounded: bool = True
    wide: bool = False
    split: bool = False  # C may add the whole multiples of 2^shift of k after the shift (fewer instructions)

    def inputs(self):
        return (self.a,)

    @property
    def k(self) -> int:
        return self.add + (_half(self.shift) if self.rounded else 0)

    def apply(self, env):
        a = env[self.a]
        _check_wide(magnitude(a) * abs(self.mul) + abs(self.k), f"{self.out} = {self.a} * {self.mul}", self.mul, self.k)
        return (a * self.mul + self.k) >> self.shift

    def widen(self, env):
        top = magnitude(env[self.a]) * abs(self.mul) + abs(self.k)
        return replace(self, wide=top > INT32[1] or not INT32[0] < self.mul <= INT32[1],
                       split=_splits(env[self.a] * self.mul, self.k, self.shift))


@dataclass(frozen=True)
class Mul(Op):
    """out = ((a * b + half) >> shift) + add, computed as (a * b + half + add * 2^shift) >> shift."""

    a: str
    b: str
    shift: int
    add: int = 0
    wide: bool = False
    split: bool = False

    def inputs(self):
        return (self.a, self.b)

    @property
    def k(self) -> int:
        return _half(self.shift) + self.add * 2**self.shift

    def apply(self, env):
        a, b = env[self.a], env[self.b]
        _check_wide(magnitude(a) * magnitude(b) + abs(self.k), f"{self.out} = {self.a} * {self.b}", self.k)
        return (a * b + self.k) >> self.shift

    def widen(self, env):
        prod = env[self.a] * env[self.b]
        return replace(self, wide=magnitude(prod) + abs(self.k) > INT32[1], split=_splits(prod, self.k, self.shift))


@dataclass(frozen=True)
class MulHi(Op):
    """out = ((a * b) >> (32 + shift)) + add, b a value or a constant: the floored high word of a 32 x 32-bit
    product (one SMULL on Armv7-M, SMMUL on Armv7E-M; no rounding half, which would cost two more)."""

    a: str
    b: str | int
    add: int = 0
    shift: int = 0

    def inputs(self):
        return (self.a,) if isinstance(self.b, int) else (self.a, self.b)

    def apply(self, env):
        if isinstance(self.b, int) and not INT32[0] <= self.b <= INT32[1]:
            raise OverflowRefused(f"{self.out} = {self.a} * {self.b}: the constant leaves int32")
        b = np.int64(self.b) if isinstance(self.b, int) else env[self.b]
        return ((env[self.a] * b) >> (32 + self.shift)) + self.add


@dataclass(frozen=True)
class Add(Op):
    """out = a + b, or a - b."""

    a: str
    b: str
    subtract: bool = False

    def inputs(self):
        return (self.a, self.b)

    def apply(self, env):
        return env[self.a] - env[self.b] if self.subtract else env[self.a] + env[self.b]


@dataclass(frozen=True)
class Clamp(Op):
    """out = a limited to [lo, hi]; None: no limit on that side."""

    a: str
    lo: int | None
    hi: int | None

    def inputs(self):
        return (self.a,)

    def apply(self, env):
        return np.clip(env[self.a], self.lo, self.hi)


@dataclass(frozen=True)
class Div(Op):
    """out = (n * 2^shift + d >> 1) // d for n >= 0 and d >= 1 (rounded); ``n`` a value or a constant."""

    n: str | int
    d: str
    shift: int
    wide: bool = False

    def inputs(self):
        return (self.d,) if isinstance(self.n, int) else (self.n, self.d)

    def _num(self, env):
        return np.int64(self.n) if isinstance(self.n, int) else env[self.n]

    def apply(self, env):
        n, d = self._num(env), env[self.d]
        if np.any(n < 0) or np.any(d < 1):
            raise OverflowRefused(f"{self.out}: division of a negative numerator or by a divisor below 1")
        _check_wide(magnitude(np.asarray(n)) * 2**self.shift + magnitude(d), f"{self.out} = {self.n} / {self.d}")
        return (n * 2**self.shift + (d >> 1)) // d

    def widen(self, env):
        return replace(self, wide=magnitude(np.asarray(self._num(env))) * 2**self.shift + magnitude(env[self.d]) > INT32[1])


@dataclass(frozen=True)
class Mask(Op):
    """out = a & (2^bits - 1), the fraction a - floor(a / 2^bits) * 2^bits of a two's-complement a."""

    a: str
    bits: int

    def inputs(self):
        return (self.a,)

    def apply(self, env):
        return env[self.a] & (2**self.bits - 1)


@dataclass(frozen=True)
class Piece(Op):
    """out = how many of the sorted ``bounds`` are <= a: the piece of a piecewise function."""

    a: str
    bounds: tuple[int, ...]

    def inputs(self):
        return (self.a,)

    def apply(self, env):
        return np.searchsorted(np.asarray(self.bounds, dtype=np.int64), env[self.a], side="right").astype(np.int64)

    @property
    def table(self) -> tuple[int, ...]:
        return self.bounds


@dataclass(frozen=True)
class Lookup(Op):
    """out = values[m]."""

    m: str
    values: tuple[int, ...]

    def inputs(self):
        return (self.m,)

    def apply(self, env):
        return np.asarray(self.values, dtype=np.int64)[env[self.m]]

    @property
    def table(self) -> tuple[int, ...]:
        return self.values


CORES: dict[str, "Program"] = {}  # name -> a fixed function of one value (quant/kernels.py fills it)


@dataclass(frozen=True)
class Call(Op):
    """out = CORES[fn](a): a kernel's fixed core, one function in the generated file whatever its uses."""

    fn: str
    a: str

    def inputs(self):
        return (self.a,)

    def apply(self, env):
        core = CORES[self.fn]
        return core.run(env[self.a])[core.output]


@dataclass(frozen=True)
class Exp2Neg(Op):
    """out = 2^-v in Q(30 - c) for v in Q24: the exp2 core of v's fraction shifted right (rounded) by
    floor(v / 2^24) + c, the count limited to 1..31 (one function in the generated file)."""

    v: str
    c: int

    def inputs(self):
        return (self.v,)

    def apply(self, env):
        v = env[self.v]
        core = CORES["exp2"]
        count = np.clip((v >> 24) + self.c, 1, 31)
        return ((core.run(v)[core.output] >> (count - 1)) + 1) >> 1


@dataclass(frozen=True)
class Abs(Op):
    a: str

    def inputs(self):
        return (self.a,)

    def apply(self, env):
        return np.abs(env[self.a])


@dataclass(frozen=True)
class Select(Op):
    """out = a where s >= 0, else b; ``negate``: out = v where s >= 0, else -v (a = b = v)."""

    s: str
    a: str
    b: str
    negate: bool = False

    def inputs(self):
        return (self.s, self.a, self.b)

    def apply(self, env):
        b = -env[self.b] if self.negate else env[self.b]
        return np.where(env[self.s] >= 0, env[self.a], b)


@dataclass
class Program:
    """Straight-line ops from one input value to one output value (an edge's feature, a kernel)."""

    input: str
    output: str = ""
    ops: list[Op] = field(default_factory=list)

    def live(self, outputs) -> list[Op]:
        """The ops that ``outputs`` (value names) need, in order."""
        need = set(outputs)
        keep = []
        for op in reversed(self.ops):
            if op.out in need:
                keep.append(op)
                need.update(op.inputs())
        return keep[::-1]

    def run(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Every value on the inputs x (int64 codes within those the program was built on)."""
        env = {self.input: np.asarray(x, dtype=np.int64)}
        for op in self.ops:
            env[op.out] = op.apply(env)
        return env
