"""An edge's expression tree -> integer features: the polynomial part as shared powers of the input, the
rest as integer programs (kernels.Builder), one handler per node kind.

``decompose`` splits a formula into a constant (folded into the node's bias), the coefficients of its
polynomial part of degree <= 3 (read by the node sums from the input's powers x, x^2, x^3, which every
edge of the input shares) and the other additive terms, each a coefficient times a tree. ``Lowering``
turns such a tree into ops: every subtree that is affine in one non-constant subtree (c * t + d)
becomes one scaling of t, a call's affine argument is folded into the kernel's own range
reduction, and each value's format is chosen from its exact range on the input's codes (the
formula evaluated there by ``ir.tree.evaluate``, the one interpreter).
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from ..ir.tree import Binary, Call, Const, Input, Neg, Node, Param, Pow, Values, Visitor, evaluate, walk
from . import kernels
from .kernels import QV, Builder, Refused, frac_for

MAX_POWER = 3  # polynomial parts up to x^3 read the shared powers; higher ones are lowered as products


def is_constant(node: Node) -> bool:
    return not any(isinstance(n, Input) for n in walk(node))


def constant(node: Node, params: Mapping[str, float]) -> float:
    return float(Values(0.0, params)(node))


def additive_terms(node: Node, params: Mapping[str, float], sign: float = 1.0) -> list[tuple[float, Node]]:
    """node = sum of c * t over the result, constant factors pulled out of sums, negations and products."""
    if isinstance(node, Binary) and node.op in "+-":
        return (additive_terms(node.left, params, sign)
                + additive_terms(node.right, params, sign if node.op == "+" else -sign))
    if isinstance(node, Neg):
        return additive_terms(node.arg, params, -sign)
    if isinstance(node, Binary) and node.op == "*" and (is_constant(node.left) or is_constant(node.right)):
        c, t = (node.left, node.right) if is_constant(node.left) else (node.right, node.left)
        return additive_terms(t, params, sign * constant(c, params))
    if isinstance(node, Binary) and node.op == "/" and is_constant(node.right) and not is_constant(node.left):
        return additive_terms(node.left, params, sign / constant(node.right, params))
    return [(sign, node)]


class _Polynomial(Visitor):
    """Coefficients (lowest power first) of a tree that is a polynomial in x, else None."""

    def __init__(self, params: Mapping[str, float]) -> None:
        self.params = params

    def _Const(self, n: Const):
        return np.array([float(n.value)])

    def _Param(self, n: Param):
        return np.array([self.params[n.name]])

    def _Input(self, n: Input):
        return np.array([0.0, 1.0])

    def _Neg(self, n: Neg):
        p = self(n.arg)
        return None if p is None else -p

    def _Binary(self, n: Binary):
        a, b = self(n.left), self(n.right)
        if a is None or b is None:
            return None
        if n.op in "+-":
            out = np.zeros(max(a.size, b.size))
            out[:a.size] += a
            out[:b.size] += b if n.op == "+" else -b
            return out
        if n.op == "*":
            return np.convolve(a, b)
        return a / b[0] if b.size == 1 else None

    def _Pow(self, n: Pow):
        p = self(n.base)
        if p is None or (n.exponent < 0 and p.size > 1):
            return None
        if n.exponent < 0:
            return p ** n.exponent
        out = np.array([1.0])
        for _ in range(n.exponent):
            out = np.convolve(out, p)
        return out

    def _Call(self, n: Call):
        return np.array([constant(n, self.params)]) if is_constant(n.arg) else None


def decompose(tree: Node, params: Mapping[str, float]) -> tuple[float, np.ndarray, list[tuple[float, Node]]]:
    """(constant, coefficients of x^1..x^MAX_POWER, [(coefficient, tree)] of the other terms)."""
    const, poly, rest = 0.0, np.zeros(MAX_POWER + 1), []
    for c, t in additive_terms(tree, params):
        p = _Polynomial(params)(t)
        if p is not None:
            p = np.trim_zeros(p, "b")
        if p is not None and p.size <= MAX_POWER + 1:
            poly[:p.size] += c * p
        else:
            rest.append((c, t))
    const, poly[0] = poly[0], 0.0
    return float(const), poly[1:], rest


def affine_parts(node: Node, params: Mapping[str, float]) -> tuple[float, float, Node]:
    """node = times * inner + add with inner not affine in anything smaller (inner is node when it is not affine)."""
    if isinstance(node, Neg):
        t, a, inner = affine_parts(node.arg, params)
        return -t, -a, inner
    if isinstance(node, Binary) and (is_constant(node.left) != is_constant(node.right)):
        if node.op in "+-":
            c, v, left_const = (node.left, node.right, True) if is_constant(node.left) else (node.right, node.left, False)
            t, a, inner = affine_parts(v, params)
            k = constant(c, params)
            if node.op == "+":
                return t, a + k, inner
            return (-t, k - a, inner) if left_const else (t, a - k, inner)
        if node.op == "*":
            c, v = (node.left, node.right) if is_constant(node.left) else (node.right, node.left)
            t, a, inner = affine_parts(v, params)
            k = constant(c, params)
            return t * k, a * k, inner
        if node.op == "/" and is_constant(node.right):
            t, a, inner = affine_parts(node.left, params)
            k = constant(node.right, params)
            return t / k, a / k, inner
    return 1.0, 0.0, node


class Lowering(Visitor):
    """Ops for a non-constant tree on the builder's input (the edge's clamped input code)."""

    def __init__(self, b: Builder, params: Mapping[str, float]) -> None:
        self.b, self.params = b, params
        self.x_real = b.real(b.x)

    def values(self, node: Node) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.asarray(evaluate(node, self.x_real, self.params), dtype=np.float64)

    def frac(self, node: Node, limit: int = 2**31) -> int:
        v = self.values(node)
        if not np.all(np.isfinite(v)):
            raise Refused("a subexpression is not finite on the edge's domain")
        return frac_for(float(np.max(np.abs(v))) if v.size else 0.0, limit)

    def __call__(self, node: Node) -> QV:
        if is_constant(node):
            raise Refused("a constant subexpression reached the lowering")  # decompose folds them
        times, add, inner = affine_parts(node, self.params)
        if inner is not node:
            return self.b.scale(self(inner), times, self.frac(node), add)
        return super().__call__(node)

    def _Input(self, n: Input) -> QV:
        return self.b.x

    def _Binary(self, n: Binary) -> QV:
        if n.op == "/" and is_constant(n.left):
            return self.b.scale(kernels.reciprocal(self.b, self(n.right)), constant(n.left, self.params), self.frac(n))
        a, c = self(n.left), self(n.right)
        if n.op in "+-":
            return self.b.add(a, c, self.frac(n), subtract=n.op == "-")
        if n.op == "*":
            return self.b.mul(a, c, self.frac(n))
        return self.b.mul(a, kernels.reciprocal(self.b, c), self.frac(n))

    def _Pow(self, n: Pow) -> QV:
        """Square and multiply, each product in the format of its own range."""
        if n.exponent == 0:
            raise Refused("a power 0 of a non-constant base")
        real = self.values(n.base)

        def fmt(k: int) -> int:
            with np.errstate(over="ignore"):
                return frac_for(float(np.max(np.abs(real ** k))))

        e, result, result_k, power, power_k = abs(n.exponent), None, 0, self(n.base), 1
        while True:
            if e & 1:
                result_k += power_k
                result = power if result is None else self.b.mul(result, power, fmt(result_k))
            e >>= 1
            if not e:
                break
            power_k *= 2
            power = self.b.mul(power, power, fmt(power_k))
        return kernels.reciprocal(self.b, result) if n.exponent < 0 else result

    def _Call(self, n: Call) -> QV:
        if n.fn == "Abs":
            return self.b.abs(self(n.arg))
        if n.fn not in kernels.CALLS:
            raise Refused(f"{n.fn} has no fixed-point kernel (the kernels: {', '.join(sorted(kernels.CALLS))}, Abs)")
        times, add, inner = affine_parts(n.arg, self.params)
        if n.fn == "exp" and isinstance(inner, Pow) and inner.exponent == 2 and times < 0:
            # e^(-a t^2 + d) = 2^-(s t)^2 2^(d log2 e), s = sqrt(a log2 e): the square is the reduced argument
            s = math.sqrt(-times * kernels.LOG2E)
            bt, ba, base = affine_parts(inner.base, self.params)
            st = self.b.scale(self(base), s * bt, frac_for(float(np.max(np.abs(s * self.values(inner.base))))), s * ba)
            top = float(np.max(self.b.real(st) ** 2, initial=0.0)) + abs(add) * kernels.LOG2E
            v = self.b.mul(st, st, min(kernels.TURN_BITS, frac_for(top)), add=-add * kernels.LOG2E)
            return kernels.exp2_neg(self.b, v)
        return kernels.CALLS[n.fn](self.b, self(inner), times=times, add=add)
