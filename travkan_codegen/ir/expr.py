"""Edge expressions of a manifest, parsed with limits: the manifest is untrusted input.

An expression is read by Python's own parser (nothing is evaluated) and accepted only as a tree
of whitelisted nodes: numbers, ``x``, the parameters ``p0..p99``, ``+ - * /``, integer powers
``**n`` with |n| <= MAX_POWER of a base that holds no power itself, and one-argument calls of
FUNCTIONS. Text length, node count and depth are bounded, so parsing, checking and printing an
edge take microseconds, whatever the file holds. The checked syntax tree becomes the edge's typed
tree (``ir.tree``), from which every evaluator and printer derives. ``check`` then evaluates that
tree in float64 on points of the edge's domain: every subexpression must be finite and inside the
float32 range there (the f32 path computes each one), which refuses ``log(-1)``, ``x/0``,
``exp(1000)`` and a parameter of 1e300 before an emitter sees them.
"""

from __future__ import annotations

import ast
import re
import warnings
from typing import Mapping

import numpy as np

from ..model.limits import F32_MAX
from .tree import FUNCTIONS, Binary, Call, Const, Input, Neg, Node, Param, Pow, Values, text
from .tree import to_sympy  # noqa: F401 (parse -> check -> to_sympy: the grammar's path to a printable form)

MAX_CHARS = 400
MAX_NODES = 100
MAX_DEPTH = 20
MAX_POWER = 8
MAX_PARAMS = 16
MAX_INT = 10**6
DOMAIN_POINTS = 9
PARAM_NAME = re.compile(r"p[0-9]{1,2}\Z")

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}


class ExprError(ValueError):
    """An expression outside the grammar or its limits; the message says what is wrong."""


def check_param_names(names) -> None:
    if len(names) > MAX_PARAMS:
        raise ExprError(f"{len(names)} parameters (at most {MAX_PARAMS})")
    bad = [n for n in names if not (isinstance(n, str) and PARAM_NAME.match(n))]
    if bad:
        raise ExprError(f"parameter name {bad[0]!r} is not p0..p99")


def parse(text: str, params) -> Node:
    """The checked tree of ``text`` over ``x`` and the names in ``params``; ExprError otherwise."""
    if not isinstance(text, str):
        raise ExprError("expr must be a string")
    if len(text) > MAX_CHARS:
        raise ExprError(f"expr is longer than {MAX_CHARS} characters")
    if not (text.isascii() and text.isprintable()):
        raise ExprError("expr holds characters other than printable ASCII")
    check_param_names(list(params))
    try:
        with warnings.catch_warnings():  # "'\\.'" warns of an invalid escape: stderr is no place for it,
            warnings.simplefilter("ignore")  # and _check refuses the string anyway
            tree = ast.parse(text, mode="eval").body
    except (SyntaxError, ValueError, RecursionError, MemoryError) as exc:
        raise ExprError(f"not an expression ({exc.__class__.__name__})") from None
    _check(tree, {"x", *params})
    return _build(tree)


def _check(tree: ast.expr, names: set[str]) -> None:
    """Walk without recursion; count nodes and depth before anything else looks at the tree."""
    count = 0
    stack: list[tuple[ast.AST, int]] = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ExprError(f"expr has more than {MAX_NODES} nodes")
        if depth > MAX_DEPTH:
            raise ExprError(f"expr is nested deeper than {MAX_DEPTH}")
        stack.extend((child, depth + 1) for child in _children(node, names))


def _children(node: ast.AST, names: set[str]) -> list[ast.expr]:
    if isinstance(node, ast.Constant):
        _number(node)
        return []
    if isinstance(node, ast.Name):
        if node.id not in names:
            raise ExprError(f"name {node.id!r} is not allowed (only x and the parameters)")
        return []
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        return [node.operand]
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        if isinstance(node.op, ast.Pow):
            _power_exponent(node.right)
            if any(isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow) for n in ast.walk(node.left)):
                raise ExprError("a power of a power is not allowed")
            return [node.left]
        return [node.left, node.right]
    if isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id in FUNCTIONS):
            raise ExprError(f"only {', '.join(FUNCTIONS)} may be called")
        if len(node.args) != 1 or node.keywords or isinstance(node.args[0], ast.Starred):
            raise ExprError(f"{node.func.id} takes exactly one argument")
        return [node.args[0]]
    raise ExprError(f"{type(node).__name__} is not allowed in an expression")


def _number(node: ast.Constant) -> float:
    v = node.value
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ExprError(f"constant {v!r} is not a real number")
    if isinstance(v, int) and abs(v) > MAX_INT:
        raise ExprError(f"integer {v} is larger than {MAX_INT}")
    if not abs(float(v)) <= F32_MAX:
        raise ExprError(f"constant {v!r} is outside the float32 range")
    return float(v)


def _power_exponent(node: ast.expr) -> int:
    """The exponent of ``**``: an integer literal (optionally signed), |n| <= MAX_POWER."""
    sign = 1
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        sign = -1 if isinstance(node.op, ast.USub) else 1
        node = node.operand
    if not (isinstance(node, ast.Constant) and type(node.value) is int and node.value <= MAX_POWER):
        raise ExprError(f"an exponent must be an integer literal in -{MAX_POWER}..{MAX_POWER}")
    return sign * node.value


def _build(node: ast.expr) -> Node:
    """The typed tree of a checked syntax tree (its depth is bounded: recursion is safe)."""
    if isinstance(node, ast.Constant):
        return Const(node.value)
    if isinstance(node, ast.Name):
        return Input() if node.id == "x" else Param(node.id)
    if isinstance(node, ast.UnaryOp):
        inner = _build(node.operand)
        return Neg(inner) if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        return Pow(_build(node.left), _power_exponent(node.right))
    if isinstance(node, ast.BinOp):
        return Binary(_BINOPS[type(node.op)], _build(node.left), _build(node.right))
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    return Call(node.func.id, _build(node.args[0]))


class _Checked(Values):
    """The NumPy interpreter, refusing any subexpression that leaves the float32 range."""

    def __call__(self, node: Node):
        v = super().__call__(node)
        if not np.all(np.abs(v) <= F32_MAX):  # NaN fails too
            raise ExprError(f"{text(node)!r} is not finite within float32 on the domain")
        return v


def check(tree: Node, params: Mapping[str, float], domain: tuple[float, float]) -> None:
    """Every subexpression finite and inside the float32 range on DOMAIN_POINTS points of ``domain``."""
    x = np.linspace(domain[0], domain[1], DOMAIN_POINTS)
    with np.errstate(all="ignore"):
        _Checked(x, {k: np.float64(v) for k, v in params.items()})(tree)
