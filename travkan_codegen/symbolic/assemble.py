"""From a lite IR manifest to one formula per logit, simplified per edge, CSE'd for the whole model.

The formula's inputs are the normalised features z_i = clamp((x_i - mean_i)/std_i, -clip, clip),
named ``z0 .. z{d-1}``; the normalisation itself stays in the manifest. A symbolic edge reads its
input clamped into its domain and adds its tail beyond it (manifest.SymbolicEdge). Polynomial edges are put
in Horner form (the only per-edge rewrite that helps; the other families are emitted minimal),
and sympy.simplify is never called on the network. Whole-model CSE runs twice -- sympy.cse and a
CasADi SX function with {"cse": True} -- and the report keeps both operation counts.

Everything here reads the manifest only (edge ``expr`` strings and numbers); the tests check the
formula against the IR's own evaluator (``ir.reference``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy
from sympy.printing.numpy import NumPyPrinter
from sympy.utilities.lambdify import implemented_function

from ..ir.bspline import bspline_basis, silu, spline_pieces
from ..ir.manifest import IR, PPolyEdge, SplineEdge, SymbolicEdge, parse_expr
from ..ir.reference import ppoly_edge, spline_edge

X = sympy.Symbol("x")


class _ExactPrinter(NumPyPrinter):
    """lambdify printer that writes floats as repr (17 digits), so float64 survives the round trip."""

    def _print_Float(self, expr):  # noqa: N802 (sympy's naming)
        return repr(float(expr))


def lambdify(args, expr):
    printer = _ExactPrinter({"fully_qualified_modules": False, "inline": True, "allow_unknown_functions": True,
                             "user_functions": {}})
    return sympy.lambdify(args, expr, modules="numpy", printer=printer)


def edge_expr(e: SymbolicEdge) -> sympy.Expr:
    """The edge as a sympy expression in ``x`` with its numbers substituted, simplified per edge."""
    parsed = parse_expr(e.expr, e.params)
    expr = parsed.xreplace({sympy.Symbol(k): sympy.Float(v, 17) for k, v in e.params.items()})
    if expr.is_polynomial(X):
        expr = sympy.horner(sympy.expand(expr), X)
    return expr


def spline_expr(e: SplineEdge, grid: tuple[float, ...], k: int, x: sympy.Expr = X) -> sympy.Expr:
    """scale_base*silu(x) + scale_sp*S(x), S piecewise polynomial, exactly 0 outside [t_0, t_last)."""
    brk = np.asarray(grid, dtype=np.float64)
    c = spline_pieces(brk, np.asarray(e.coef, dtype=np.float64), k)  # [n_knots-1, k+1]
    # evaluate=False: deciding x < t on a whole hidden-node expression is what makes sympy slow
    def below(t: float):
        return sympy.StrictLessThan(x, sympy.Float(t, 17), evaluate=False)

    branches = [(sympy.Integer(0), below(brk[0]))]
    for m in range(brk.size - 1):
        if brk[m + 1] <= brk[m]:
            continue
        loc = x - sympy.Float(brk[m], 17)
        poly = sympy.Integer(0)
        for q in range(k, -1, -1):
            poly = poly * loc + sympy.Float(c[m, q], 17)
        branches.append((poly, below(brk[m + 1])))
    branches.append((sympy.Integer(0), sympy.true))
    spline = sympy.Piecewise(*branches, evaluate=False)
    return sympy.Float(e.scale_base, 17) * x / (1 + sympy.exp(-x)) + sympy.Float(e.scale_sp, 17) * spline


def spline_function(e: SplineEdge, grid: tuple[float, ...], k: int, name: str):
    """A spline edge as an opaque sympy function with a float64 NumPy implementation.

    A Piecewise of a whole hidden-node sum makes sympy decide inequalities symbolically (it
    calls simplify on them), so the network formula refers to each kept spline by name; its
    exact piecewise form is ``spline_expr`` and its operations are counted separately.
    """
    g = np.asarray(grid, dtype=np.float64)[None]

    def value(x):
        x = np.asarray(x, dtype=np.float64)
        flat = x.reshape(-1)
        return spline_edge(e, bspline_basis(flat[:, None], g, k)[:, 0], silu(flat)).reshape(x.shape)

    return implemented_function(sympy.Function(name), value)


def ppoly_expr(e: PPolyEdge, x: sympy.Expr = X) -> sympy.Expr:
    """The clamped piecewise cubic as a Piecewise of Horner cubics (operation counts)."""
    b = [sympy.Float(t, 17) for t in e.breaks]
    xc = sympy.Min(sympy.Max(x, b[0], evaluate=False), b[-1], evaluate=False)
    branches = []
    for m, piece in enumerate(e.coef):
        loc = xc - b[m]
        poly = sympy.Integer(0)
        for c in reversed(piece):
            poly = poly * loc + sympy.Float(c, 17)
        cond = sympy.StrictLessThan(xc, b[m + 1], evaluate=False) if m < len(e.coef) - 1 else sympy.true
        branches.append((poly, cond))
    return sympy.Piecewise(*branches, evaluate=False)


def ppoly_function(e: PPolyEdge, name: str):
    """A ppoly edge as an opaque sympy function with its float64 NumPy implementation (see spline_function)."""

    def value(x):
        x = np.asarray(x, dtype=np.float64)
        return ppoly_edge(e, x.reshape(-1)).reshape(x.shape)

    return implemented_function(sympy.Function(name), value)


def _silu(x: sympy.Expr) -> sympy.Expr:
    return x / (1 + sympy.exp(-x))


def bounded_expr(e: SymbolicEdge, x: sympy.Expr) -> sympy.Expr:
    """The edge at input x: its formula on c = clamp(x, domain), plus tail * (silu(x) - silu(c))."""
    lo, hi = (sympy.Float(v, 17) for v in e.domain)
    c = sympy.Min(sympy.Max(x, lo, evaluate=False), hi, evaluate=False)
    term = edge_expr(e).xreplace({X: c})
    return term + sympy.Float(e.tail, 17) * (_silu(x) - _silu(c)) if e.tail else term


def layer_exprs(ir: IR, li: int, inputs: list[sympy.Expr]) -> list[sympy.Expr]:
    layer = ir.layers[li]
    out = [sympy.Float(b, 17) for b in layer.bias]
    terms: list[list[sympy.Expr]] = [[] for _ in out]
    for e in layer.edges:
        if isinstance(e, SymbolicEdge):
            terms[e.j].append(bounded_expr(e, inputs[e.i]))
        elif isinstance(e, SplineEdge):
            fn = spline_function(e, layer.grids[e.i], ir.model.k, f"spline{li}_{e.i}_{e.j}")
            terms[e.j].append(fn(inputs[e.i]))
        elif isinstance(e, PPolyEdge):
            terms[e.j].append(ppoly_function(e, f"ppoly{li}_{e.i}_{e.j}")(inputs[e.i]))
    return [sympy.Add(b, *t) for b, t in zip(out, terms)]


def spline_ops(ir: IR) -> int:
    """Operations of every kept spline or piecewise-cubic edge in its piecewise form (one evaluation each)."""
    total = 0
    for layer in ir.layers:
        for e in layer.edges:
            if isinstance(e, SplineEdge):
                total += int(sympy.count_ops(spline_expr(e, layer.grids[e.i], ir.model.k)))
            elif isinstance(e, PPolyEdge):
                total += int(sympy.count_ops(ppoly_expr(e)))
    return total


def node_exprs(ir: IR) -> tuple[list[list[sympy.Expr]], list[list[sympy.Symbol]]]:
    """Per layer, each node's expression in that layer's input symbols (z.., then h0_.., ...)."""
    syms = [list(sympy.symbols(f"z0:{ir.n_in}"))]
    exprs = []
    for li in range(len(ir.layers)):
        exprs.append(layer_exprs(ir, li, syms[-1]))
        syms.append(list(sympy.symbols(f"h{li}_0:{ir.layers[li].out_dim}")))
    return exprs, syms


def logit_exprs(ir: IR) -> tuple[list[sympy.Expr], list[sympy.Symbol]]:
    """One sympy expression per logit in the normalised inputs z0..z{d-1}.

    Built per layer on node symbols, then substituted with automatic evaluation off: sympy would
    otherwise distribute every numeric coefficient over a whole hidden-node sum.
    """
    exprs, syms = node_exprs(ir)
    values = exprs[0]
    with sympy.evaluate(False):
        for li in range(1, len(exprs)):
            sub = dict(zip(syms[li], values))
            values = [e.xreplace(sub) for e in exprs[li]]
        if ir.margin:
            half = sympy.Float(0.5) * values[0]
            values = [-half, half]
    return values, syms[0]


@dataclass
class Cse:
    sympy_ops: int
    casadi_ops: int
    casadi_instructions: int
    sympy_ops_no_cse: int

    @property
    def best(self) -> str:
        return "casadi" if self.casadi_ops < self.sympy_ops else "sympy"


def sympy_cse(exprs: list[sympy.Expr]) -> tuple[list, list, int]:
    """sympy.cse and its operation count (replacements plus reduced outputs)."""
    repl, reduced = sympy.cse(exprs, optimizations="basic", order="none")
    ops = sum(sympy.count_ops(rhs) for _, rhs in repl) + sum(sympy.count_ops(r) for r in reduced)
    return repl, reduced, int(ops)


def casadi_function(ir: IR):
    """The manifest as a CasADi SX function z [d] -> logits [n_out], built with CSE."""
    import casadi as ca  # ~0.2 s, for the operation count only (explain and the tests use the rest)

    z = ca.SX.sym("z", ir.n_in)
    values = [z[i] for i in range(ir.n_in)]
    fns = {"exp": ca.exp, "sin": ca.sin, "cos": ca.cos, "tanh": ca.tanh, "sqrt": ca.sqrt, "log": ca.log, "Abs": ca.fabs}
    for layer in ir.layers:
        out = [ca.SX(b) for b in layer.bias]
        for e in layer.edges:
            x = values[e.i]
            if isinstance(e, SymbolicEdge):
                names = sorted(e.params)
                f = sympy.lambdify([X, *[sympy.Symbol(n) for n in names]], parse_expr(e.expr, e.params), modules=[fns])
                c = ca.fmin(ca.fmax(x, e.domain[0]), e.domain[1])
                out[e.j] = out[e.j] + f(c, *[e.params[n] for n in names])
                if e.tail:
                    out[e.j] = out[e.j] + e.tail * (x / (1 + ca.exp(-x)) - c / (1 + ca.exp(-c)))
            elif isinstance(e, SplineEdge):
                out[e.j] = out[e.j] + _casadi_spline(ca, e, layer.grids[e.i], ir.model.k, x)
            elif isinstance(e, PPolyEdge):
                out[e.j] = out[e.j] + _casadi_ppoly(ca, e, x)
        values = out
    if ir.margin:
        values = [-0.5 * values[0], 0.5 * values[0]]
    return ca.Function("travkan_lite", [z], [ca.vertcat(*values)], ["z"], ["logits"], {"cse": True})


def _casadi_ppoly(ca, e: PPolyEdge, x):
    xc = ca.fmin(ca.fmax(x, e.breaks[0]), e.breaks[-1])
    tail = e.tail * (x / (1 + ca.exp(-x)) - xc / (1 + ca.exp(-xc))) if e.tail else 0.0
    acc = None
    for m in range(len(e.coef) - 1, -1, -1):
        loc = xc - e.breaks[m]
        poly = ca.SX(e.coef[m][-1])
        for c in reversed(e.coef[m][:-1]):
            poly = poly * loc + c
        acc = poly if acc is None else ca.if_else(xc < e.breaks[m + 1], poly, acc)
    return acc + tail


def _casadi_spline(ca, e: SplineEdge, grid, k: int, x):
    brk = np.asarray(grid, dtype=np.float64)
    c = spline_pieces(brk, np.asarray(e.coef, dtype=np.float64), k)  # [n_knots-1, k+1]
    acc = ca.SX(0.0)
    for m in range(brk.size - 2, -1, -1):
        if brk[m + 1] <= brk[m]:
            continue
        loc = x - float(brk[m])
        poly = ca.SX(float(c[m, k]))
        for q in range(k - 1, -1, -1):
            poly = poly * loc + float(c[m, q])
        acc = ca.if_else(x < float(brk[m + 1]), poly, acc)
    acc = ca.if_else(x < float(brk[0]), 0.0, acc)
    return e.scale_base * x / (1 + ca.exp(-x)) + e.scale_sp * acc


def casadi_ops(f) -> tuple[int, int]:
    """(arithmetic instructions, all instructions) of a CasADi function."""
    import casadi as ca  # see casadi_function

    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER}
    n = f.n_instructions()
    return sum(1 for k in range(n) if f.instruction_id(k) not in skip), n


def count_ops(ir: IR) -> Cse:
    exprs, _ = logit_exprs(ir)
    _, _, s_ops = sympy_cse(exprs)
    s_ops += spline_ops(ir)
    f = casadi_function(ir)
    c_ops, c_all = casadi_ops(f)
    return Cse(s_ops, c_ops, c_all, int(sum(sympy.count_ops(e) for e in exprs)) + spline_ops(ir))
