"""SymPy printers for symbolic edges: one method per node kind, literals via emit.literals.

The C printer is precision-aware (float32: 'f' literals and expf/sinf/...; float64: plain),
expands small integer powers into products, and maps symbols to C lvalues given by the
caller; the NumPy printer does the same for the generated NumPy module. Both print the plan's
``BoundedCall`` (a sine or cosine with a proven argument bound) as the plain function, except
float32 C within SIN_F32_ARG_MAX, which calls templates/runtime/sin.c's.
"""

from __future__ import annotations

import sympy
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter
from sympy.printing.numpy import NumPyPrinter

from . import literals

MAX_EXPANDED_POWER = 8
# templates/runtime/sin.c holds on |u| <= 1024 (NaN beyond): an argument proven within 1000 in real
# arithmetic stays inside it after float32 rounding (of the clamped input, the parameters and the
# argument's few operations: a few float32 ulp, where 1000 leaves 2 %)
SIN_F32_ARG_MAX = 1000.0
QUARTER_TURNS = {"sin": 0, "cos": 1}  # cos u = sin(u + pi/2)


def _expanded_power(printer, expr) -> str | None:
    """x**n (|n| <= 8) as a product, so no pow() call and no errno semantics."""
    base, exp = expr.as_base_exp()
    if not (exp.is_Integer and 1 <= abs(int(exp)) <= MAX_EXPANDED_POWER):
        return None
    b = printer.parenthesize(base, sympy.printing.precedence.PRECEDENCE["Mul"] + 1)
    product = "*".join([b] * abs(int(exp)))
    if int(exp) < 0:
        return f"({printer._one()}/({product}))"
    return f"({product})" if abs(int(exp)) > 1 else product


class KanCPrinter(C99CodePrinter):
    """C99 for one precision ('f32' or 'f64'); ``symbols`` maps symbol names to C text; ``exp_fn``
    names an inline e^x to call instead of libm's, ``sin_fn`` an inline sin(u + q pi/2) (q = 0: sin,
    1: cos) for arguments bounded within SIN_F32_ARG_MAX (``used_exp_fn``, ``used_sin_fn`` record
    whether one was printed)."""

    def __init__(self, precision: str, symbols: dict[str, str], exp_fn: str | None = None,
                 sin_fn: str | None = None):
        alias = float32 if precision == "f32" else float64
        super().__init__({"type_aliases": {real: alias}})
        self.precision = precision
        self.symbols = symbols
        self.exp_fn = exp_fn
        self.used_exp_fn = False
        self.sin_fn = sin_fn
        self.used_sin_fn = False

    def _one(self) -> str:
        return literals.c_float(1.0, self.precision)

    def _print_Symbol(self, expr) -> str:
        return self.symbols[expr.name]

    def _print_Float(self, expr) -> str:
        return literals.c_float(float(expr), self.precision)

    def _print_Integer(self, expr) -> str:
        return literals.c_float(float(expr), self.precision)

    def _print_Rational(self, expr) -> str:
        return literals.c_float(float(expr), self.precision)

    def _print_Pow(self, expr) -> str:
        expanded = _expanded_power(self, expr)
        if expanded is not None:
            return expanded
        if expr.exp == sympy.S.Half:
            return f"{self._ns_fn('sqrt')}({self._print(expr.base)})"
        return f"{self._ns_fn('pow')}({self._print(expr.base)}, {self._print(expr.exp)})"

    def _print_Abs(self, expr) -> str:
        return f"{self._ns_fn('fabs')}({self._print(expr.args[0])})"

    def _exp(self, arg: str) -> str:
        if self.exp_fn is None:
            return f"{self._ns_fn('exp')}({arg})"
        self.used_exp_fn = True
        return f"{self.exp_fn}({arg})"

    def _print_exp(self, expr) -> str:
        return self._exp(self._print(expr.args[0]))

    def _print_tanh(self, expr) -> str:
        """tanh(u) = 1 - 2/(exp(2u) + 1): glibc's tanhf costs 2.5x its expf (and newlib's pulls in
        expm1f); the identity's absolute error is an ulp of 1, it is exact at +-inf and keeps NaN."""
        one, two = self._one(), literals.c_float(2.0, self.precision)
        return f"({one} - {two}/({self._exp(f'{two}*({self._print(expr.args[0])})')} + {one}))"

    def _bounded_call(self, expr) -> str:
        """plan.BoundedCall (sympy dispatches on the subclass's own name, hence one alias per kind)."""
        arg = self._print(expr.args[0])
        if self.sin_fn is not None and float(expr.args[1]) <= SIN_F32_ARG_MAX:
            self.used_sin_fn = True
            return f"{self.sin_fn}({arg}, {QUARTER_TURNS[expr.fn]}u)"
        return f"{self._ns_fn(expr.fn)}({arg})"

    _print_BoundedSin = _print_BoundedCos = _bounded_call

    def _ns_fn(self, name: str) -> str:
        return name + ("f" if self.precision == "f32" else "")


class KanNumPyPrinter(NumPyPrinter):
    """NumPy float64 expressions over column arrays named by ``symbols``."""

    def __init__(self, symbols: dict[str, str]):
        super().__init__({"fully_qualified_modules": True})
        self.symbols = symbols

    def _one(self) -> str:
        return "1.0"

    def _module_format(self, fqn, register=True) -> str:
        """The generated module imports numpy as np."""
        text = super()._module_format(fqn, register)
        return "np." + text[len("numpy."):] if text.startswith("numpy.") else text

    def _print_Symbol(self, expr) -> str:
        return self.symbols[expr.name]

    def _print_Float(self, expr) -> str:
        return literals.py_float(float(expr))

    def _print_Integer(self, expr) -> str:
        return literals.py_float(float(expr))

    def _print_Rational(self, expr) -> str:
        return literals.py_float(float(expr))

    def _print_Pow(self, expr, rational=False) -> str:
        expanded = _expanded_power(self, expr)
        if expanded is not None:
            return expanded
        return super()._print_Pow(expr, rational=rational)

    def _bounded_call(self, expr) -> str:
        return f"{self._module_format('numpy.' + expr.fn)}({self._print(expr.args[0])})"

    _print_BoundedSin = _print_BoundedCos = _bounded_call
