"""Context builder for the fixed-point targets: templates/model_q.{c,h,py}.j2 from the integer model.

``emit_fixed_c(ir, name)`` returns ``{"NAME.c": text, "NAME.h": text}``, ``emit_fixed_numpy`` ``{"NAME.py":
text}``: the integer model of quant/model.py, its proved bound (quant/bound.py) in the header, and
self-test goldens from quant/evaluate.py. The two printers hold one method per op kind of
quant/ops.py (C: int32 values, int64 where the op's ``wide`` flag says; NumPy: int64 arrays).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from .. import __version__
from ..ir.manifest import DEFAULT_OOD, IR
from ..ir.tree import Visitor
from ..quant import ops
from ..quant.bound import Bound, bound
from ..quant.evaluate import ZQ_NONFINITE, forward
from ..quant.model import QLayer, QModel, build
from . import literals
from .c import OUTPUT_NAMES, threshold_context
from .env import check_c_identifier, render

PRECISION_FIXED = "fixed"


def _c_int(v: int) -> str:
    """A C integer literal of any int64 value (INT32 range plain, else INT64_C)."""
    v = int(v)
    if ops.INT32[0] < v <= ops.INT32[1]:
        return str(v)
    return f"INT64_C({v})" if v != -(2**63) else "INT64_MIN"


def _offset(v: str, lo: int) -> str:
    """C text of v - lo (lo a literal)."""
    return f"{v} - {lo}" if lo > 0 else f"{v} + {-lo}" if lo < 0 else v


def _wide_lit(v: int) -> str:
    v = int(v)
    return f"(int64_t){v}" if ops.INT32[0] < v <= ops.INT32[1] else f"INT64_C({v})"


class CPrinter(Visitor):
    """One C expression per op (the value assigned to its int32 output); ``table`` names an op's table."""

    def __init__(self, table, prefix: str) -> None:
        self.table, self.prefix = table, prefix

    def _Affine(self, o: ops.Affine) -> str:
        if o.wide and ops.INT32[0] < o.mul <= ops.INT32[1]:
            return self._mulsh(o.a, str(o.mul), o.k, o.shift, o.split)
        prod = (f"(int64_t){o.a} * {_wide_lit(o.mul)}" if o.wide else
                o.a if o.mul == 1 else f"-{o.a}" if o.mul == -1 else f"{o.a} * {o.mul}")
        return self._shifted(prod, o.k, o.shift, o.wide, o.split)

    def _Mul(self, o: ops.Mul) -> str:
        if o.wide:
            return self._mulsh(o.a, o.b, o.k, o.shift, o.split)
        return self._shifted(f"{o.a} * {o.b}", o.k, o.shift, False, o.split)

    def _mulsh(self, a: str, b: str, k: int, shift: int, split: bool) -> str:
        """A 64-bit product through the one helper tk_mulsh (inlined at -O2; one call each at -Os)."""
        q, r = ops.split_constant(k, shift) if split else (0, k)
        return f"{self.prefix}_mulsh({a}, {b}, {_c_int(r)}, {shift})" + (f" + {q}" if q > 0 else f" - {-q}" if q < 0 else "")

    @staticmethod
    def _shifted(prod: str, k: int, shift: int, wide: bool, split: bool) -> str:
        """(prod + k) >> shift, as ((prod + r) >> shift) + q where the op allows (ops.split_constant)."""
        q, r = ops.split_constant(k, shift) if split else (0, k)
        lit = _wide_lit if wide else str
        body = prod + (f" + {lit(r)}" if r > 0 else f" - {lit(-r)}" if r < 0 else "")
        if shift:
            body = f"(int32_t)(({body}) >> {shift})" if wide else f"(({body}) >> {shift})"
        elif wide:
            body = f"(int32_t)({body})"
        return body + (f" + {q}" if q > 0 else f" - {-q}" if q < 0 else "")

    def _MulHi(self, o: ops.MulHi) -> str:
        return f"{self.prefix}_mulhi({o.a}, {o.b}, {o.shift})" + (f" + {o.add}" if o.add > 0 else f" - {-o.add}" if o.add < 0 else "")

    def _Add(self, o: ops.Add) -> str:
        return f"{o.a} {'-' if o.subtract else '+'} {o.b}"

    def _Clamp(self, o: ops.Clamp) -> str:
        low = f"{o.a} < {o.lo} ? {o.lo} : " if o.lo is not None else ""
        return low + (f"{o.a} > {o.hi} ? {o.hi} : {o.a}" if o.hi is not None else o.a)

    def _Div(self, o: ops.Div) -> str:
        """Unsigned (both operands are non-negative): the smaller division routine on a core without one."""
        n = f"{o.n}u" if isinstance(o.n, int) else f"(uint32_t){o.n}"
        if o.wide:
            return f"(int32_t)(((uint64_t){n} * {2**o.shift}u + ((uint64_t){o.d} >> 1)) / (uint64_t){o.d})"
        num = n if o.shift == 0 else f"{n} * {2**o.shift}u"
        return f"(int32_t)(({num} + ((uint32_t){o.d} >> 1)) / (uint32_t){o.d})"

    def _Mask(self, o: ops.Mask) -> str:
        return f"{o.a} & {2**o.bits - 1}"

    def _Piece(self, o: ops.Piece) -> str:
        return f"{self.table(o)}_count({o.a})"

    def _Lookup(self, o: ops.Lookup) -> str:
        return f"{self.table(o)}[{o.m}]"

    def _Call(self, o: ops.Call) -> str:
        return f"{self.prefix}_{o.fn}_core({o.a})"

    def _Exp2Neg(self, o: ops.Exp2Neg) -> str:
        return f"{self.prefix}_exp2n({o.v}, {o.c})"

    def _Abs(self, o: ops.Abs) -> str:
        return f"{o.a} < 0 ? -{o.a} : {o.a}"

    def _Select(self, o: ops.Select) -> str:
        return f"{o.s} >= 0 ? {o.a} : {'-' if o.negate else ''}{o.b}"


class NumPyPrinter(Visitor):
    """One NumPy expression per op, on int64 arrays (the same arithmetic, exact: every value fits)."""

    def __init__(self, table, prefix: str = "") -> None:
        self.table = table

    def _Affine(self, o: ops.Affine) -> str:
        prod = o.a if o.mul == 1 else f"{o.a} * {o.mul}"
        body = prod + (f" + {o.k}" if o.k else "")
        return f"({body}) >> {o.shift}" if o.shift else body

    def _Mul(self, o: ops.Mul) -> str:
        body = f"{o.a} * {o.b}" + (f" + {o.k}" if o.k else "")
        return f"({body}) >> {o.shift}" if o.shift else body

    def _MulHi(self, o: ops.MulHi) -> str:
        return f"(({o.a} * {o.b}) >> {32 + o.shift})" + (f" + {o.add}" if o.add else "")

    def _Add(self, o: ops.Add) -> str:
        return f"{o.a} {'-' if o.subtract else '+'} {o.b}"

    def _Clamp(self, o: ops.Clamp) -> str:
        return f"np.clip({o.a}, {o.lo}, {o.hi})"  # None: no bound on that side

    def _Div(self, o: ops.Div) -> str:
        return f"({o.n} * {2**o.shift} + ({o.d} >> 1)) // {o.d}"

    def _Mask(self, o: ops.Mask) -> str:
        return f"{o.a} & {2**o.bits - 1}"

    def _Piece(self, o: ops.Piece) -> str:
        return f"np.searchsorted({self.table(o)}, {o.a}, side='right')"

    def _Lookup(self, o: ops.Lookup) -> str:
        return f"{self.table(o)}[{o.m}]"

    def _Call(self, o: ops.Call) -> str:
        return f"_{o.fn}_core({o.a})"

    def _Exp2Neg(self, o: ops.Exp2Neg) -> str:
        return f"_exp2n({o.v}, {o.c})"

    def _Abs(self, o: ops.Abs) -> str:
        return f"np.abs({o.a})"

    def _Select(self, o: ops.Select) -> str:
        return f"np.where({o.s} >= 0, {o.a}, {'-' if o.negate else ''}{o.b})"


@dataclass(frozen=True)
class Table:
    """A Piece op's sorted bounds (``count``: printed as a counting function) or a Lookup op's values."""

    name: str
    values: tuple[int, ...]
    ctype: str
    count: bool


def _ctype(values) -> str:
    lo, hi = min(values, default=0), max(values, default=0)
    for t, (a, b) in (("uint8_t", (0, 255)), ("int8_t", (-128, 127)), ("uint16_t", (0, 65535)), ("int16_t", ops.INT16),
                      ("int32_t", ops.INT32)):
        if a <= lo and hi <= b:
            return t
    return "int64_t"


def _program(program: ops.Program, outputs, name: str, printer: type, prefix: str) -> tuple[list[tuple[str, str]], list[Table]]:
    """(output name, expression) per op that ``outputs`` need, and the tables their Piece/Lookup ops read."""
    tables = []

    def table(o) -> str:
        t = Table(f"{name}_{o.out}", tuple(int(v) for v in o.table), _ctype(o.table), isinstance(o, ops.Piece))
        tables.append(t)
        return t.name

    p = printer(table, prefix)
    return [(o.out, p(o)) for o in program.live(outputs)], tables


def _halves(q: QModel) -> list[list[int]]:
    """Per layer, what C adds to each node's bias: the rounding half of the shift that narrows the node's
    sum (to the next layer's code, or to the margin), so that the shift itself floors (fewer instructions)."""
    out = [[0] * layer.out_dim for layer in q.layers]
    for prev, layer in zip(out, q.layers[1:]):
        for qi in layer.inputs:
            prev[qi.index] = 1 << (qi.shift - 1) if qi.shift > 0 else 0
    if q.out_shift > 0:
        out[-1][0 if q.margin else 1] = 1 << (q.out_shift - 1)  # the margin is s[0], or s[1] - s[0]
    return out


def _layer(q: QModel, layer: QLayer, name: str, printer: type, prefix: str = "", halves=None) -> dict:
    """The template's view of one layer: slot a of the feature array holds input a's clamped code, the
    other features follow, each input's program fills them; the sums' and the ends' tables. ``halves``:
    added to the C sums' starting values (see _halves)."""
    halves = halves or [0] * layer.out_dim
    bias = [int(b) + h for b, h in zip(layer.bias, halves)]
    pre = f"{name}_l{layer.index}"
    used = {t.feature for t in layer.terms}
    slots = {qi.program.input: a for a, qi in enumerate(layer.inputs)}
    inputs, tables = [], []
    for a, qi in enumerate(layer.inputs):
        feats = []
        for f in qi.features:
            if f.name in used and f.name not in slots:
                slots[f.name] = len(slots)
                feats.append((slots[f.name], f.name))
        statements, t = _program(qi.program, [f for _, f in feats], pre, printer, prefix)
        tables += t
        inputs.append({"index": qi.index, "slot": a, "lo": qi.lo, "hi": qi.hi, "offset": _offset("v", qi.lo),
                       "span": qi.hi - qi.lo, "shift": qi.shift, "x": qi.program.input, "ops": statements,
                       "features": feats,
                       "ends": len(qi.ends) > 0})
    dual = {j: [t for t in layer.terms if t.node == j and not t.wide] for j in range(layer.out_dim)}
    wide = {j: [t for t in layer.terms if t.node == j and t.wide] for j in range(layer.out_dim)}
    pairs = {j: [(ts[k], ts[k + 1] if k + 1 < len(ts) else None) for k in range(0, len(ts), 2)] for j, ts in dual.items()}
    sums = [{"node": j, "bias": _c_int(bias[j]),
             "dual": [(slots[a.feature], slots[(b or a).feature], a.coef, b.coef if b else 0) for a, b in pairs[j]],
             "wide": [(slots[t.feature], _c_int(t.coef)) for t in wide[j]]} for j in range(layer.out_dim)]
    ends = [(a, e) for a, qi in enumerate(layer.inputs) for e in qi.ends]
    silu = None
    if layer.silu is not None:
        statements, t = _program(layer.silu, [layer.silu.output], pre, printer, prefix)
        tables += t
        silu = {"x": layer.silu.input, "ops": statements, "out": layer.silu.output}
    if layer.index == 0:  # the unrolled C checks the bounds (clip, domain) only of a code outside its fitted range
        first = {qi.index: inp for qi, inp in zip(layer.inputs, inputs)}
        dom = list(zip(q.dom_lo, q.dom_hi)) if q.dom_lo is not None else [(-q.clip_q, q.clip_q)] * q.n_in
        cells = [{"i": i, "input": first.get(i), "nested": i in first and max(-q.clip_q, dom[i][0]) <= first[i]["lo"]
                  and first[i]["hi"] <= min(q.clip_q, dom[i][1])} for i in range(q.n_in)]
    dense = np.zeros((len(slots), layer.out_dim), dtype=np.int64)  # the NumPy target's one product
    for t in layer.terms:
        dense[slots[t.feature], t.node] += t.coef
    return {
        "index": layer.index, "pre": pre, "in_dim": layer.in_dim, "out_dim": layer.out_dim,
        "src": "int16_t" if layer.index == 0 else "int64_t", "inputs": inputs, "cells": cells if layer.index == 0 else [], "n_features": max(len(slots), 1),
        "bias": [_c_int(v) for v in bias], "bias_py": list(layer.bias), "tables": tables, "sums": sums,
        "n_terms": len(layer.terms), "silu": silu, "dense": dense.ravel().tolist(),
        "compact": {  # -DNAME_COMPACT: the inputs and the sums from tables (every term a 32 x 32-bit one)
            "index": [qi.index for qi in layer.inputs], "lo": [qi.lo for qi in layer.inputs],
            "identity": [qi.index for qi in layer.inputs] == list(range(layer.in_dim)),
            "span": [qi.hi - qi.lo for qi in layer.inputs], "shift": [qi.shift for qi in layer.inputs],
            "term_first": _firsts([len(dual[j]) + len(wide[j]) for j in range(layer.out_dim)]),
            "term_f": [slots[t.feature] for j in range(layer.out_dim) for t in dual[j] + wide[j]],
            "term_c": [t.coef for j in range(layer.out_dim) for t in dual[j] + wide[j]],
        },
        "ends": {"n": len(ends), "first": _firsts([len(qi.ends) for qi in layer.inputs]),
                 "node": [e.node for _, e in ends], "coef": [e.coef for _, e in ends], "shift": layer.end_shift,
                 "half": _c_int(1 << (layer.end_shift - 1)) if layer.end_shift else "0",
                 "kexp": list(layer.end_kexp), "below": [e.below >> layer.end_kexp[e.node] for _, e in ends],
                 "above": [e.above >> layer.end_kexp[e.node] for _, e in ends], "lo": [qi.lo for qi in layer.inputs],
                 "tail_shift": [layer.tail_shift(qi) for qi in layer.inputs],
                 "narrowed": any(layer.tail_shift(qi) for qi in layer.inputs),
                 "below_py": [e.below for _, e in ends], "above_py": [e.above for _, e in ends],
                 "input": [a for a, _ in ends], "s_lo": [qi.s_lo for qi in layer.inputs],
                 "s_hi": [qi.s_hi for qi in layer.inputs]},
        "itype": _ctype,
    }


def _firsts(counts: list[int]) -> list[int]:
    """[0, c0, c0 + c1, ...]: where each group's entries start."""
    return [int(v) for v in np.concatenate([[0], np.cumsum(counts, dtype=np.int64)])]


def _cores(q: QModel, printer: type, prefix: str) -> list[dict]:
    """The kernel cores the model's programs call, each once: name, input, statements, output."""
    used = sorted({"exp2" if isinstance(o, ops.Exp2Neg) else o.fn for layer in q.layers
                   for p in [qi.program for qi in layer.inputs] + [layer.silu]
                   if p is not None for o in p.ops if isinstance(o, (ops.Call, ops.Exp2Neg))})
    out = []
    for fn in used:
        core = ops.CORES[fn]
        statements, _ = _program(core, [core.output], fn, printer, prefix)
        out.append({"fn": fn, "x": core.input, "ops": statements, "out": core.output})
    return out


def _helpers(ctx: dict, name: str) -> set[str]:
    """The multiply helpers (templates/runtime/q_*.h) the printed statements and sums call."""
    text = "\n".join(e for L in ctx["layers"] for I in L["inputs"] for _, e in I["ops"])
    text += "\n".join(e for L in ctx["layers"] if L["silu"] for _, e in L["silu"]["ops"])
    text += "\n".join(e for K in ctx["cores"] for _, e in K["ops"])
    used = {h for h in ("mulsh", "mulhi") if f"{name}_{h}(" in text}
    return used | {"mac"} | ({"dual"} if any(S["dual"] for L in ctx["layers"] for S in L["sums"]) else set())


def _selftest(q: QModel, ir: IR, n: int) -> dict:
    """n golden rows of zq codes (the zero row, a clipped row, a non-finite row, the rest uniform in
    [-clip, clip] seeded by the IR hash) and their integer outputs: bit-exact expectations."""
    rng = np.random.default_rng(int(ir.sha256()[:12], 16))
    zq = rng.integers(-q.clip_q, q.clip_q + 1, size=(n, q.n_in))
    if n > 0:
        zq[0] = 0
    if n > 1:
        zq[1] = np.where(np.arange(q.n_in) % 2 == 0, 32767, -32767)
    if n > 2:
        zq[2, q.n_in // 2] = ZQ_NONFINITE
    margin, flags = forward(q, zq) if n else (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    return {"n": n, "zq": zq.ravel().tolist(), "margin": margin.tolist(), "flags": flags.tolist()}


def _bound_lines(b: Bound, q: QModel) -> dict:
    return {"margin": f"{b.margin:.6g}", "margin_z": f"{b.margin_z:.6g}",
            "margin_q": math.ceil(b.margin * 2.0**q.out_frac), "margin_z_q": math.ceil(b.margin_z * 2.0**q.out_frac)}


def stack_bytes(q: QModel) -> int:
    """Worst-case stack of NAME_classify_q_batch: every layer's source values and feature slots of one
    cell (int64 sums, int32 codes and features), and 192 bytes per function for saved registers and
    spills (tests compare it with gcc -fstack-usage on the host and the Cortex-M0+)."""
    sums = sum(layer.out_dim for layer in q.layers)
    features = max(len({t.feature for t in layer.terms}) for layer in q.layers)
    return int(4 * q.n_in + 8 * sums + 4 * features + 192 * (4 + len(q.layers)))


def context(ir: IR, name: str, ood: str) -> tuple[dict, QModel]:
    check_c_identifier(name)
    q = build(ir)
    b = bound(q, ir)
    widths = list(ir.model.widths)
    ctx = {
        "name": name, "NAME": name.upper(), "version": __version__, "form": ir.form, "model_sha256": ir.model.sha256,
        "ir_sha256": ir.sha256(), "n_in": q.n_in, "widths": widths, "in_frac": q.in_frac, "out_frac": q.out_frac,
        "out_shift": q.out_shift,
        "clip_q": q.clip_q, "threshold_q": q.threshold_q, "zq_nonfinite": ZQ_NONFINITE,
        "margin": q.margin, "ood": ood, "has_domain": q.dom_lo is not None,
        "domain": [{"offset": _offset("v", lo), "lo": lo, "span": hi - lo} for lo, hi in zip(q.dom_lo or (), q.dom_hi or ())],
        "ood_margin_f32": literals.c_float(ir.domain.margin if ir.domain is not None else 0.0, "f32"),
        "feature_names": list(ir.model.feature_names), "output_names": list(OUTPUT_NAMES),
        "mean": literals.c_floats(ir.normalization.mean, "f32"), "inv_std": literals.c_floats(ir.normalization.inv_std, "f32"),
        "mean_py": [literals.py_float(float(np.float32(v))) for v in ir.normalization.mean],
        "inv_std_py": [literals.py_float(float(np.float32(v))) for v in ir.normalization.inv_std],
        "clip_f32": literals.c_float(ir.normalization.clip, "f32"), "clip_py": literals.py_float(float(np.float32(ir.normalization.clip))), "scale_f32": literals.c_float(2.0**q.in_frac, "f32"),
        "bound": _bound_lines(b, q), "stack_bytes": stack_bytes(q),
        "out_step": literals.c_float(2.0**-q.out_frac, "f64"),
        "n_symbolic_edges": sum(len(lay.edges_of("symbolic")) for lay in ir.layers),
        "n_ppoly_edges": sum(len(lay.edges_of("ppoly")) for lay in ir.layers),
        "n_pruned_edges": sum(len(lay.edges_of("pruned")) for lay in ir.layers),
        **threshold_context(ir),
    }
    return ctx, q


def emit_fixed_c(ir: IR, name: str, selftest_vectors: int = 8, ood: str = DEFAULT_OOD) -> dict[str, str]:
    ctx, q = context(ir, name, ood)
    ctx["layers"] = [_layer(q, layer, name, CPrinter, name, h) for layer, h in zip(q.layers, _halves(q))]
    ctx["cores"] = _cores(q, CPrinter, name)
    ctx["helpers"] = _helpers(ctx, name)
    ctx["selftest"] = _selftest(q, ir, selftest_vectors)
    header = render("model_q.h.j2", **ctx)
    source = render("model_q.c.j2", header_sha256=hashlib.sha256(header.encode()).hexdigest(), **ctx)
    return {f"{name}.h": header, f"{name}.c": source}


def emit_fixed_numpy(ir: IR, name: str, ood: str = DEFAULT_OOD) -> dict[str, str]:
    ctx, q = context(ir, name, ood)
    ctx["layers"] = [_layer(q, layer, "_", NumPyPrinter) for layer in q.layers]
    ctx["cores"] = _cores(q, NumPyPrinter, "")
    return {f"{name}.py": render("model_q.py.j2", **ctx)}
