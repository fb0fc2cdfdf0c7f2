"""The typed expression tree of a symbolic edge, and one visitor per form derived from it.

A symbolic edge's formula is built once -- by its family (symbolic/families.py) or by the
manifest parser (ir/expr.py) -- as a tree of the frozen node kinds below. Everything else is
derived from that tree, one visitor each, so no two places can disagree about a formula: its
text (the manifest's ``expr``), its values (one interpreter over an array namespace, NumPy or
torch: the fitter, the Lite's forward, the refit, ``explain``, the manifest checks; over intervals,
ir/interval.py: the ranges the emitter proves) and its sympy form (CSE, the C and NumPy printers,
the reference evaluator). A formula is a function of one input ``x`` and named parameters; the
evaluators take any array (or symbol) for ``x``, so a caller may wrap the formula (clamp its
input, add a tail) without looking inside.

Adding a node kind means one dataclass and one handler in each visitor (``_Text``, ``Values``,
``_Sympy``); a new one-argument function is one entry of FUNCTIONS (its NumPy/torch name) and
its range in ir/interval.py's INTERVALS -- the parser's whitelist and the C printer (via sympy)
follow.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Mapping, Union

import numpy as np

# one-argument functions: grammar name -> name in NumPy and torch (sympy uses the grammar name)
FUNCTIONS = {"exp": "exp", "sin": "sin", "cos": "cos", "tanh": "tanh", "sqrt": "sqrt", "log": "log", "Abs": "abs"}


class _Algebra:
    """Python operators build nodes, so a family writes its formula as a formula."""

    def __add__(self, other): return Binary("+", self, _node(other))
    def __radd__(self, other): return Binary("+", _node(other), self)
    def __sub__(self, other): return Binary("-", self, _node(other))
    def __rsub__(self, other): return Binary("-", _node(other), self)
    def __mul__(self, other): return Binary("*", self, _node(other))
    def __rmul__(self, other): return Binary("*", _node(other), self)
    def __truediv__(self, other): return Binary("/", self, _node(other))
    def __rtruediv__(self, other): return Binary("/", _node(other), self)
    def __neg__(self): return Neg(self)
    def __pow__(self, exponent: int): return Pow(self, exponent)


@dataclass(frozen=True)
class Const(_Algebra):
    """A number written in the formula; an int stays an int (sympy's Integer, not a Float)."""

    value: int | float


@dataclass(frozen=True)
class Param(_Algebra):
    """A named parameter (p0..p99 in a manifest): its number travels beside the formula."""

    name: str


@dataclass(frozen=True)
class Input(_Algebra):
    """The edge's input x (the normalised feature, or a hidden node's value)."""


@dataclass(frozen=True)
class Neg(_Algebra):
    arg: "Node"


@dataclass(frozen=True)
class Binary(_Algebra):
    op: str  # + - * /
    left: "Node"
    right: "Node"


@dataclass(frozen=True)
class Pow(_Algebra):
    """An integer power of a base (the grammar bounds |exponent| and refuses a power of a power)."""

    base: "Node"
    exponent: int


@dataclass(frozen=True)
class Call(_Algebra):
    fn: str  # a key of FUNCTIONS
    arg: "Node"


Node = Union[Const, Param, Input, Neg, Binary, Pow, Call]
X = Input()


def _node(v: Any) -> Node:
    return v if isinstance(v, _Algebra) else Const(v)


def param(n: int) -> Param:
    return Param(f"p{n}")


def call(fn: str, arg: Node) -> Call:
    return Call(fn, arg)


def children(node: Node) -> tuple[Node, ...]:
    if isinstance(node, Binary):
        return node.left, node.right
    if isinstance(node, Pow):
        return (node.base,)
    if isinstance(node, (Neg, Call)):
        return (node.arg,)
    return ()


def walk(node: Node) -> Iterator[Node]:
    """Every node once, parents before children."""
    stack = [node]
    while stack:
        n = stack.pop()
        yield n
        stack.extend(reversed(children(n)))


def param_names(node: Node) -> list[str]:
    """The parameters a formula uses, p2 before p10."""
    names = {n.name for n in walk(node) if isinstance(n, Param)}
    return sorted(names, key=lambda s: (len(s), s))


class Visitor:
    """One handler per node kind: ``_Const``, ``_Param``, ... (dispatch on the class name)."""

    def __call__(self, node: Node):
        return getattr(self, f"_{type(node).__name__}")(node)


# -- text ------------------------------------------------------------------------------------------
_PREC = {"+": 1, "-": 1, "*": 2, "/": 2}
_NEG, _POW, _ATOM = 3, 4, 5


class _Text(Visitor):
    """Python syntax, ``+``/``-`` spaced and ``*``/``/``/``**`` tight: p0*x + p1*exp(p2*x + p3).
    Returns (text, precedence); parentheses only where Python's precedence needs them."""

    def _Const(self, n: Const):
        s = repr(n.value)
        return s, _NEG if n.value < 0 else _ATOM

    def _Param(self, n: Param):
        return n.name, _ATOM

    def _Input(self, n: Input):
        return "x", _ATOM

    def _Neg(self, n: Neg):
        return "-" + self._wrap(n.arg, _NEG), _NEG

    def _Binary(self, n: Binary):
        prec = _PREC[n.op]
        sep = f" {n.op} " if prec == 1 else n.op
        return self._wrap(n.left, prec) + sep + self._wrap(n.right, prec + 1), prec

    def _Pow(self, n: Pow):
        return f"{self._wrap(n.base, _POW + 1)}**{n.exponent}", _POW

    def _Call(self, n: Call):
        return f"{n.fn}({self(n.arg)[0]})", _ATOM

    def _wrap(self, node: Node, at_least: int) -> str:
        s, prec = self(node)
        return s if prec >= at_least else f"({s})"


def text(node: Node) -> str:
    """The formula as the manifest's ``expr`` string; ir/expr.py parses it back to the same tree."""
    return _Text()(node)[0]


# -- values ----------------------------------------------------------------------------------------
_BINARY = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}


class Values(Visitor):
    """The formula's values at ``x`` with ``params`` (name -> number or array), in the array
    namespace ``xp`` (``numpy`` or ``torch``): the same operations in the same order for both.
    Numbers become float64 scalars of ``xp``; parameters are used as given (they broadcast with x)."""

    def __init__(self, x: Any, params: Mapping[str, Any], xp: Any = np) -> None:
        self.x, self.params, self.xp = x, params, xp

    def _Const(self, n: Const):
        return self.xp.asarray(float(n.value), dtype=self.xp.float64)

    def _Param(self, n: Param):
        return self.params[n.name]

    def _Input(self, n: Input):
        return self.x

    def _Neg(self, n: Neg):
        return -self(n.arg)

    def _Binary(self, n: Binary):
        return _BINARY[n.op](self(n.left), self(n.right))

    def _Pow(self, n: Pow):
        return self(n.base) ** n.exponent

    def _Call(self, n: Call):
        return getattr(self.xp, FUNCTIONS[n.fn])(self(n.arg))


class _CallArguments(Values):
    """Values that also keeps the value each call's argument takes, by call node."""

    def __init__(self, x: Any, params: Mapping[str, Any], xp: Any = np) -> None:
        super().__init__(x, params, xp)
        self.arguments: dict[Call, Any] = {}

    def _Call(self, n: Call):
        self.arguments[n] = arg = self(n.arg)
        return getattr(self.xp, FUNCTIONS[n.fn])(arg)


def call_arguments(node: Node, x: Any, params: Mapping[str, Any], xp: Any = np) -> dict[Call, Any]:
    """Each call of the formula (equal subtrees are one node) -> its argument's value at x; with
    ``xp=interval.INTERVALS`` and x an interval, the range each function is applied to."""
    visitor = _CallArguments(x, params, xp)
    visitor(node)
    return visitor.arguments


def evaluate(node: Node, x: Any, params: Mapping[str, Any], xp: Any = np) -> Any:
    """The formula at x (any shape), shaped like x even where it does not depend on x."""
    out = Values(x, params, xp)(node)
    shape = tuple(np.shape(x))
    return out if tuple(np.shape(out)) == shape else xp.broadcast_to(xp.asarray(out, dtype=xp.float64), shape)


# -- sympy -----------------------------------------------------------------------------------------
class _Sympy(Visitor):
    def __init__(self, symbols: Mapping[str, Any], calls: Mapping[Call, Callable[[Any], Any]]) -> None:
        import sympy  # ~0.25 s: the CLI reads manifests without it

        self.sympy, self.symbols, self.calls = sympy, symbols, calls

    def _Const(self, n: Const):
        return self.sympy.Integer(n.value) if type(n.value) is int else self.sympy.Float(n.value)

    def _Param(self, n: Param):
        return self.symbols[n.name]

    def _Input(self, n: Input):
        return self.symbols["x"]

    def _Neg(self, n: Neg):
        return -self(n.arg)

    def _Binary(self, n: Binary):
        a, b = self(n.left), self(n.right)
        if n.op == "+":
            return self.sympy.Add(a, b)
        if n.op == "*":
            return self.sympy.Mul(a, b)
        return a - b if n.op == "-" else a / b

    def _Pow(self, n: Pow):
        return self.sympy.Pow(self(n.base), self.sympy.Integer(n.exponent))

    def _Call(self, n: Call):
        return self.calls.get(n, getattr(self.sympy, n.fn))(self(n.arg))


def to_sympy(node: Node, symbols: Mapping[str, Any], calls: Mapping[Call, Callable[[Any], Any]] | None = None):
    """The sympy expression of a formula; ``symbols`` maps ``x`` and the parameter names to sympy
    objects (or numbers), ``calls`` gives some call nodes another sympy function than their
    grammar name's (the emitter's sines with a proven argument range). Built node by node, never
    through sympy's string parser (which evaluates Python)."""
    return _Sympy(symbols, calls or {})(node)
