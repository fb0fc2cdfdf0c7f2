"""The integer TravKAN-Lite: every layer's formats, integer constants and programs, built from a lite IR.

Layer by layer (docs/fixed-point.md has the picture):

* inputs: a layer-0 input is the caller's int16 code zq in Q``in_frac`` (the normalised, clipped z);
  a deeper layer's input is the previous node's int64 sum. Each input with kept edges is tested
  against its fitted range by integer bounds (exact: OUT_OF_GRID), clamped into it and, past layer
  0, narrowed to an int16 code in its own Q format;
* features: int32 values (int16 where their range allows) the node sums read -- the clamped code x
  itself and, where two or more edges of the input have a polynomial part, its powers x^2, x^3
  (shared); an input's only polynomial part of degree 2 or 3 is one feature (Horner, so its terms
  cannot cancel into rounding); and one value per other term of an edge (an integer program:
  quant/lower.py);
* nodes: sum_j = bias_j + sum of coefficient * feature in int64 at Q``frac_j``: every coefficient an
  int32 of at least PRECISE bits where the node's format allows, and as many as it allows int16 of
  at least that on int16 features (they pair up in dual 16-bit multiply-accumulates, SMLALD on
  Armv7E-M);
* ends: where an input lies outside its fitted range, each of its edges adds
  (coef * (silu(x) - silu(c))) >> end_shift + k: silu by one integer program per layer on the
  input's tail code, c the clamped end code, coef the edge's tail (int32), and k (a small quotient
  of a power of two per node) what makes the edge's value there its formula at the exact end of the
  range (the clamped code's terms differ from it by up to a code step times the slope);
* output: the margin logit1 - logit0 (the margin node, or the difference of the two logit nodes,
  which then share a format), narrowed to int32 at Q``out_frac``.

Every program runs on every code it can see while it is built (kernels.Builder); every node's range
is the sum over its inputs of their contributions' exact ranges, and the sum of the magnitudes of all
its additions stays inside int64 too (so no partial sum can leave it, whatever the order), so no value
can overflow its type. A formula that cannot be represented is refused with one line naming its edge (``InputError``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ..errors import InputError, given
from ..ir.bspline import silu as silu_f64
from ..ir.manifest import IR, Layer, PPolyEdge, SplineEdge, SymbolicEdge
from . import kernels, ops
from .kernels import QV, Builder, Refused, frac_for
from .lower import Lowering, decompose
from .ops import INT16, INT32, OverflowRefused, Program

MAX_FRAC = 44        # no sum keeps more fractional bits than this
PRECISE = 13         # int16 coefficients of at least 2^13: rounding below 2^-14 of the term
DEEP_BITS = 18       # past layer 0, an input's code (and the tails' silu input) has 18 significant bits
SUM_LIMIT = 2**62    # every sum's proven range stays inside this (int64, with room)
INT16_MAX = INT16[1]
INT8 = (-128, 127)   # an end correction: an int8 quotient (where it fits) of a power of two per node


@dataclass(frozen=True)
class Feature:
    """An int32 value per cell (int16 when ``narrow``): ``name`` in its input's program, code / 2^frac."""

    name: str
    frac: int
    lo: int
    hi: int

    @property
    def narrow(self) -> bool:
        return INT16[0] <= self.lo and self.hi <= INT16_MAX


@dataclass(frozen=True)
class Term:
    """sum_node += coef * feature, coef in Q(node frac - feature frac): int16 on an int16 feature
    (``wide`` False: such terms pair up in dual 16-bit multiply-accumulates), else an int32 coefficient
    in a 32 x 32 -> 64-bit multiply-accumulate; ``edge``: its index into QLayer.edges."""

    node: int
    feature: str
    coef: int
    edge: int
    wide: bool


@dataclass(frozen=True)
class End:
    """Where the input is outside its fitted range: sum_node += (coef * (silu(x) - silu(end))) >> the
    layer's end_shift (rounded; silu(end) the input's s_lo or s_hi) + (below if x < lo else above).
    coef (int32) is the edge's tail in Q(node frac + end_shift - silu frac); below/above (sum units)
    make the edge's value at the range's end its formula there rather than at the clamped code (a
    step times the slope, and the rounding of silu(end)): quotients (int8 where they fit) times 2^end_kexp[node]."""

    node: int
    coef: int
    below: int
    above: int
    edge: int


@dataclass(frozen=True)
class QInput:
    """A layer input with kept edges. Its source (the caller's code in layer 0, the previous node's sum
    after) narrowed by ``shift`` bits is its code, in Q``frac`` (int16 in layer 0, DEEP_BITS after),
    one of ``code_lo`` .. ``code_hi``; the fitted range is [lo, hi] in code units (so a code below lo
    is exactly a value below the range's end), and the program reads the code clamped into it.
    ``ends``: what its edges add where the code lies outside, from silu(x) - silu(end)."""

    index: int
    src_frac: int
    frac: int
    code_lo: int
    code_hi: int
    lo: int
    hi: int
    program: Program
    features: tuple[Feature, ...]
    ends: tuple[End, ...]
    s_lo: int = 0  # the silu program at the fitted range's end codes (narrowed to tail codes), Q(silu frac)
    s_hi: int = 0

    @property
    def shift(self) -> int:
        return self.src_frac - self.frac

    @property
    def codes(self) -> np.ndarray:
        """Every code the program can see: the fitted range."""
        return np.arange(self.lo, self.hi + 1, dtype=np.int64)


@dataclass(frozen=True)
class EdgeQ:
    """A kept edge as the bound sees it: the IR edge, and its formula's constant (folded into the bias)."""

    i: int
    j: int
    const: float
    source: SymbolicEdge | PPolyEdge


@dataclass(frozen=True)
class QLayer:
    index: int
    in_dim: int
    out_dim: int
    inputs: tuple[QInput, ...]
    fracs: tuple[int, ...]
    bias: tuple[int, ...]
    terms: tuple[Term, ...]          # sorted by node
    edges: tuple[EdgeQ, ...]
    tail_frac: int                   # the code silu reads: an input's code narrowed by tail_shift
    silu_frac: int
    silu: Program | None             # tail code -> silu in Q(silu_frac); None: no edge has a tail
    tail_codes: tuple[int, int]      # every code silu can see
    acc_lo: tuple[int, ...]          # each node's proven range
    acc_hi: tuple[int, ...]
    end_shift: int = 0               # End: the tail products' shift (per layer)
    end_kexp: tuple[int, ...] = ()   # and the corrections' scale (per node)

    def tail_shift(self, q: QInput) -> int:
        return q.frac - self.tail_frac


@dataclass(frozen=True)
class QModel:
    n_in: int
    in_frac: int
    clip_q: int
    dom_lo: tuple[int, ...] | None  # out of the domain: a code below dom_lo or above dom_hi
    dom_hi: tuple[int, ...] | None
    layers: tuple[QLayer, ...]
    out_frac: int                   # margin_q = the margin sum narrowed by out_shift bits
    out_shift: int
    threshold_q: int
    margin: bool                    # the IR's last layer is the margin node (else two logits)


def narrow(v, shift: int):
    """v >> shift rounded half up; v * 2^-shift (exact) for shift <= 0."""
    if shift <= 0:
        return v * 2 ** (-shift)
    return (v + (1 << (shift - 1))) >> shift


def input_frac(clip: float) -> int:
    """Q format of the caller's codes: the most fractional bits with clip * 2^frac inside int16."""
    frac = math.floor(math.log2(INT16_MAX / clip))
    if not 0 <= frac <= 30:
        raise InputError(f"normalization.clip {clip!r}: z in [-clip, clip] does not fit an int16 code with 0..30 "
                         f"fractional bits ({given('precision', 'fixed')} needs 2^-30 * 32767 <= clip <= 32767)")
    return frac


def build(ir: IR) -> QModel:
    """The integer model of a lite IR, or InputError naming what cannot be represented."""
    if ir.form != "lite":
        raise InputError(f"{given('precision', 'fixed')}: takes the lite form only ({given('form', 'lite')}); the "
                         "spline form has no integer target")
    if ir.n_out != 2:
        raise InputError(f"{given('precision', 'fixed')}: the model has {ir.n_out} logits; the integer margin needs 2")
    try:
        return _build(ir)
    except (Refused, OverflowRefused) as exc:  # a whole-model format (an edge's own names the edge)
        raise InputError(f"{given('precision', 'fixed')}: {exc}") from None


def _build(ir: IR) -> QModel:
    in_frac = input_frac(ir.normalization.clip)
    clip_q = round(ir.normalization.clip * 2**in_frac)
    sources = [(in_frac, -clip_q, clip_q)] * ir.n_in
    layers = []
    for li, layer in enumerate(ir.layers):
        q = _layer(li, layer, sources, shared=li == len(ir.layers) - 1 and not ir.margin)
        layers.append(q)
        sources = list(zip(q.fracs, q.acc_lo, q.acc_hi))
    last = layers[-1]
    lo, hi = (last.acc_lo[0], last.acc_hi[0]) if ir.margin else (last.acc_lo[1] - last.acc_hi[0],
                                                                  last.acc_hi[1] - last.acc_lo[0])
    top = max(abs(lo), abs(hi)) / 2.0 ** last.fracs[-1]
    out_frac = min(last.fracs[-1], frac_for(top + 2.0 ** -last.fracs[-1]))
    dom_lo = dom_hi = None
    if ir.domain is not None:
        dom_lo = tuple(int(np.clip(math.ceil((v - ir.domain.margin) * 2**in_frac), INT16[0], INT16_MAX))
                       for v in ir.domain.lo)
        dom_hi = tuple(int(np.clip(math.floor((v + ir.domain.margin) * 2**in_frac), INT16[0], INT16_MAX))
                       for v in ir.domain.hi)
    threshold_q = int(np.clip(math.floor(ir.threshold * 2.0**out_frac), INT32[0], INT32[1]))
    return QModel(ir.n_in, in_frac, clip_q, dom_lo, dom_hi, tuple(layers), out_frac, last.fracs[-1] - out_frac,
                  threshold_q, ir.margin)


def _refused(li: int, e, why: str) -> InputError:
    return InputError(f"{given('precision', 'fixed')}: layers[{li}] edge ({e.i}, {e.j}): {why}")


@dataclass
class _Pending:
    """A term before its node's format is known: a real coefficient on a feature."""

    node: int
    feature: Feature
    coef: float
    edge: int


def _layer(li: int, layer: Layer, sources: Sequence[tuple[int, int, int]], shared: bool) -> QLayer:
    for e in layer.edges:
        if isinstance(e, SplineEdge):
            raise _refused(li, e, f"a spline edge has no integer form (export it with {given('precision', 'float')}, or "
                           "refit the Lite so every kept edge is a formula or a piecewise cubic)")
    kept = [e for e in layer.edges if isinstance(e, (SymbolicEdge, PPolyEdge))]
    edges: list[EdgeQ] = []
    pending: list[_Pending] = []
    programs = {}
    codes = {}
    for i in sorted({e.i for e in kept}):
        mine = [e for e in kept if e.i == i]
        src_frac, src_lo, src_hi = sources[i]
        lo, hi = mine[0].domain
        frac = src_frac if li == 0 else min(src_frac, frac_for(max(abs(lo), abs(hi)), 2 ** (DEEP_BITS - 1)))
        codes[i] = (frac, narrow(src_lo, src_frac - frac), narrow(src_hi, src_frac - frac))
        if not INT32[0] <= codes[i][1] <= codes[i][2] <= INT32[1] - 1:
            raise InputError(f"{given('precision', 'fixed')}: layers[{li}] input {i}: its source (the previous node's sum) "
                             f"reaches {max(-src_lo, src_hi) * 2.0**-src_frac:.3g}, beyond an int32 code in Q{frac}")
        lo_q, hi_q = _fitted_range(lo, hi, frac)
        b = Builder(f"l{li}_{i}_", np.arange(lo_q, hi_q + 1), frac)
        features = [_feature(b, b.x)]
        parts = []
        for e in mine:
            try:
                parts.append((e, *_edge_parts(b, e)))
            except (Refused, OverflowRefused) as exc:
                raise _refused(li, e, str(exc)) from None
        shared_powers = sum(1 for *_, poly, _ in parts if np.any(poly)) >= 2
        powers = [b.x]
        for e, const, poly, rest in parts:
            edge = len(edges)
            edges.append(EdgeQ(e.i, e.j, const, e))
            try:
                for coef, value in _poly_terms(b, poly, powers, features, shared_powers) + rest:
                    f = next((f for f in features if f.name == value.name), None) or _feature(b, value)
                    if f not in features:
                        features.append(f)
                    pending.append(_Pending(e.j, f, coef, edge))
            except (Refused, OverflowRefused) as exc:
                raise _refused(li, e, str(exc)) from None
        programs[i] = (src_frac, frac, lo_q, hi_q, b.program, features)
    tails = [(n, e) for n, e in enumerate(edges) if e.source.tail != 0.0]
    tail_frac, silu_frac, silu, tail_codes = _silu_program(li, codes, tails)
    bias_real = np.asarray(layer.bias, dtype=np.float64).copy()
    for e in edges:
        bias_real[e.j] += e.const
    fracs = _node_fracs(layer.out_dim, pending, tails, silu_frac, shared)
    terms = []
    for p in pending:
        c = round(p.coef * 2.0 ** (fracs[p.node] - p.feature.frac))
        if abs(c) > INT32[1]:
            raise AssertionError("a coefficient left int32 after its node's format was chosen")
        if c:
            terms.append(Term(p.node, p.feature.name, c, p.edge,
                              not (p.feature.narrow and 2**PRECISE <= abs(c) <= INT16_MAX)))
    terms.sort(key=lambda t: (t.node, t.edge, t.feature))
    inputs = []
    end_shift = min((30 - math.floor(math.log2(abs(e.source.tail))) - 1 - (fracs[e.j] - silu_frac)
                     for _, e in tails), default=0)
    end_shift = max(0, end_shift)
    raw = []
    for i, (src_frac, frac, lo_q, hi_q, program, features) in programs.items():
        lo, hi = next(e.source.domain for e in edges if e.i == i)
        s_lo, s_hi = (int(silu.run(np.array([narrow(v, frac - tail_frac)]))[silu.output][0]) if silu is not None else 0
                      for v in (lo_q, hi_q))
        qi = QInput(i, src_frac, frac, codes[i][1], codes[i][2], lo_q, hi_q, program, tuple(features), (), s_lo, s_hi)
        raw.append((qi, _ends(qi, terms, edges, fracs, silu_frac, end_shift)))
    end_kexp = [_end_exponent([k for _, ends in raw for e in ends if e.node == j for k in (e.below, e.above)])
                for j in range(layer.out_dim)]
    if any(max(abs(e.below), abs(e.above)) >= 2**(30 + end_kexp[e.node]) for _, ends in raw for e in ends):
        raise InputError(f"{given('precision', 'fixed')}: layers[{li}]: an end correction leaves int32 * 2^30")
    for qi, ends in raw:
        rounded = tuple(replace(e, below=round(e.below / 2**end_kexp[e.node]) * 2**end_kexp[e.node],
                                above=round(e.above / 2**end_kexp[e.node]) * 2**end_kexp[e.node]) for e in ends)
        inputs.append(replace(qi, ends=tuple(e for e in rounded if e.coef or e.below or e.above)))
    bias = tuple(round(v * 2.0**f) for v, f in zip(bias_real, fracs))
    q = QLayer(li, layer.in_dim, layer.out_dim, tuple(inputs), tuple(fracs), bias, tuple(terms), tuple(edges),
               tail_frac, silu_frac, silu, tail_codes, (), (), end_shift, tuple(end_kexp))
    lo_sum, hi_sum = list(bias), list(bias)
    reach = [abs(v) for v in bias]  # above every partial sum, whatever the order of the additions
    mag = {f.name: max(-f.lo, f.hi) for qi in q.inputs for f in qi.features}
    for t in q.terms:
        reach[t.node] += abs(t.coef) * mag[t.feature]
    for qi in q.inputs:
        lo_c, hi_c = contribution_range(q, qi)
        for j in range(q.out_dim):
            lo_sum[j] += lo_c[j]
            hi_sum[j] += hi_c[j]
            reach[j] += max(-lo_c[j], hi_c[j])
    if any(not -SUM_LIMIT < v < SUM_LIMIT for v in lo_sum + hi_sum + reach):
        raise InputError(f"{given('precision', 'fixed')}: layers[{li}]: a node's sum leaves int64")
    return replace(q, acc_lo=tuple(lo_sum), acc_hi=tuple(hi_sum))


def _end_exponent(values: list[int]) -> int:
    """The least k in 0..30 with every round(v / 2^k) inside int8 (else 30: the quotients get a wider
    type), so that C scales a quotient by one int32 multiply."""
    k = max(0, max((abs(v) for v in values), default=0).bit_length() - 7)
    while k < 30 and any(not INT8[0] <= round(v / 2**k) <= INT8[1] for v in values):
        k += 1
    return min(k, 30)


def contribution_range(q: QLayer, qi: QInput) -> tuple[list[int], list[int]]:
    """The exact range of one input's contribution (its terms and ends) to every node of its layer, over
    every value its source can take: the terms on every code, and beyond each end what the end adds."""
    inside = edge_sums(q, qi, None, qi.program.run(qi.codes))
    lo, hi = inside.min(axis=0).tolist(), inside.max(axis=0).tolist()
    below, above = outside_silu(q, qi)
    for e in qi.ends:
        for s, k, code, end in ((below, e.below, 0, qi.s_lo), (above, e.above, -1, qi.s_hi)):
            if s is not None:
                v = inside[code, e.node] + k + narrow(e.coef * (s - end), q.end_shift)
                lo[e.node], hi[e.node] = min(lo[e.node], int(v.min())), max(hi[e.node], int(v.max()))
    return lo, hi


def edge_sums(q: QLayer, qi: QInput, edge: int | None, env: dict[str, np.ndarray]) -> np.ndarray:
    """The terms of one input (of one of its edges) on every code it can take (``env``: its program run on
    them): [codes, nodes] in sum units (for ``edge``: [codes])."""
    mine = {f.name for f in qi.features}
    out = np.zeros((qi.codes.size, q.out_dim), dtype=np.int64)
    for t in q.terms:
        if t.feature in mine and edge in (None, t.edge):
            out[:, t.node] += t.coef * env[t.feature]
    return out if edge is None else out.sum(axis=1)


def outside_codes(q: QLayer, qi: QInput) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The tail codes an input reaches below and above its fitted range (None: that side never)."""
    shift = q.tail_shift(qi)
    below = np.arange(narrow(qi.code_lo, shift), narrow(qi.lo - 1, shift) + 1) if qi.code_lo < qi.lo else None
    above = np.arange(narrow(qi.hi + 1, shift), narrow(qi.code_hi, shift) + 1) if qi.code_hi > qi.hi else None
    return below, above


def outside_silu(q: QLayer, qi: QInput) -> tuple[np.ndarray | None, np.ndarray | None]:
    """silu on those codes (zeros where no edge of the layer has a tail)."""
    def silu(t):
        if t is None:
            return None
        return q.silu.run(t)[q.silu.output] if q.silu is not None else np.zeros(t.size, dtype=np.int64)
    return tuple(silu(t) for t in outside_codes(q, qi))


def _ends(qi: QInput, terms, edges: list[EdgeQ], fracs, silu_frac: int, shift: int) -> tuple[End, ...]:
    """Each edge of the input: its tail coefficient (for the layer's ``shift``) and the corrections that
    make its value beyond each end the formula at the exact end plus the tail (sum units, unrounded)."""
    layer_like = QLayer(0, 0, len(fracs), (qi,), tuple(fracs), (), tuple(terms), tuple(edges), 0, silu_frac,
                        None, (0, 0), (), ())
    out = []
    reach_below, reach_above = qi.code_lo < qi.lo, qi.code_hi > qi.hi
    env = qi.program.run(qi.codes)
    for n, e in enumerate(edges):
        if e.i != qi.index or not (reach_below or reach_above):
            continue
        a = fracs[e.j]
        tail = e.source.tail
        coef = round(tail * 2.0 ** (a + shift - silu_frac))
        clamped = edge_sums(layer_like, qi, n, env)
        ks = []
        for end, code, reach, s_end in ((e.source.domain[0], 0, reach_below, qi.s_lo),
                                        (e.source.domain[1], -1, reach_above, qi.s_hi)):
            silu_error = s_end / 2.0**silu_frac - float(silu_f64(np.float64(end)))
            value = _inside_value(e.source, end) - e.const + tail * silu_error
            ks.append(round(value * 2.0**a) - int(clamped[code]) if reach else 0)
        out.append(End(e.j, coef, ks[0], ks[1], n))
    return tuple(out)


def _inside_value(e: SymbolicEdge | PPolyEdge, x: float) -> float:
    """The edge's formula at x inside its range (no tail)."""
    from ..ir.reference import formula, ppoly_values

    xs = np.asarray([x], dtype=np.float64)
    if isinstance(e, SymbolicEdge):
        return float(formula(e, xs)[0])
    return float(ppoly_values(np.asarray(e.breaks), np.asarray(e.coef), xs)[0])


def _fitted_range(lo: float, hi: float, frac: int) -> tuple[int, int]:
    """[ceil(lo 2^frac), floor(hi 2^frac)]: for an integer code, x < lo exactly when code < the first;
    a range narrower than one step keeps its nearest code."""
    lo_q, hi_q = math.ceil(lo * 2.0**frac), math.floor(hi * 2.0**frac)
    if lo_q > hi_q:
        lo_q = hi_q = round((lo + hi) / 2 * 2.0**frac)
    return lo_q, hi_q


def _feature(b: Builder, v: QV) -> Feature:
    c = b.codes(v)  # inside int32: Builder.emit checks every value
    return Feature(v.name, v.frac, int(c.min(initial=0)), int(c.max(initial=0)))


def _edge_parts(b: Builder, e: SymbolicEdge | PPolyEdge) -> tuple[float, np.ndarray, list[tuple[float, QV]]]:
    """(constant, coefficients of x^1..x^3, [(coefficient, feature value)] of its other terms)."""
    if isinstance(e, PPolyEdge):
        return 0.0, np.zeros(3), [(1.0, _ppoly(b, e))]
    const, poly, rest = decompose(e.tree, e.params)
    low = Lowering(b, e.params)
    return const, poly, [(c, low(tree)) for c, tree in rest]


def _poly_terms(b: Builder, poly: np.ndarray, powers: list[QV], features: list[Feature],
                shared: bool) -> list[tuple[float, QV]]:
    """The polynomial part as (coefficient, feature): on the shared powers of x (int32, each exact where
    the product fits), or, for the input's only polynomial of degree 2 or 3, one Horner feature."""
    degree = int(np.max(np.nonzero(poly)[0], initial=-1)) + 1
    if degree == 0:
        return []
    if shared or degree == 1:
        x = b.real(b.x)
        while len(powers) < degree:
            prev = powers[-1]
            powers.append(b.mul(prev, b.x, min(prev.frac + b.x.frac, _frac(x ** (len(powers) + 1)))))
        return [(float(c), powers[k]) for k, c in enumerate(poly[:degree]) if c != 0.0]
    x = b.real(b.x)
    acc_real = poly[degree - 1] * x + poly[degree - 2]  # Horner: ((c3 x + c2) x + c1) x
    acc = b.scale(b.x, float(poly[degree - 1]), _frac(acc_real), add=float(poly[degree - 2]))
    for k in range(degree - 3, -1, -1):
        acc_real = acc_real * x + poly[k]
        acc = b.mul(acc, b.x, _frac(acc_real), add=float(poly[k]))
    acc_real = acc_real * x
    return [(1.0, b.mul(acc, b.x, _frac(acc_real)))]


def _frac(values: np.ndarray, limit: int = 2**31) -> int:
    """The format of values' exact range."""
    return frac_for(float(np.max(np.abs(values), initial=0.0)), limit)


def _ppoly(b: Builder, e: PPolyEdge) -> QV:
    """A piecewise cubic at the clamped code: its piece by integer breakpoints (exact), Horner in dx."""
    brk = np.asarray(e.breaks, dtype=np.float64)
    coef = np.asarray(e.coef, dtype=np.float64)
    x = b.real(b.x)
    frac = b.x.frac
    m = b.emit(ops.Piece(b.name(), b.x.name, tuple(math.ceil(v * 2.0**frac) for v in brk[1:-1])), 0)
    piece = b.codes(m)
    dx_real = x - brk[piece]
    room = math.floor(math.log2(INT32[1] / max(1, int(np.max(np.abs(b.codes(b.x)), initial=1)))))
    dx_frac = max(frac, min(frac + room, _frac(dx_real)))
    start = b.emit(ops.Lookup(b.name(), m.name, tuple(round(v * 2.0**dx_frac) for v in brk[:-1])), dx_frac)
    dx = b.add(b.to_frac(b.x, dx_frac), start, dx_frac, subtract=True)
    acc_real = coef[piece, -1]
    acc = _table(b, m, coef[:, -1])
    for k in range(coef.shape[1] - 2, -1, -1):
        prod_real = acc_real * dx_real
        prod = b.mul(acc, dx, _frac(prod_real))
        acc_real = prod_real + coef[piece, k]
        acc = b.add(prod, _table(b, m, coef[:, k]), _frac(acc_real))
    return acc


def _table(b: Builder, m: QV, values: np.ndarray) -> QV:
    frac = _frac(values)
    return b.emit(ops.Lookup(b.name(), m.name, tuple(round(v * 2.0**frac) for v in values)), frac)


def _silu_program(li: int, codes: dict[int, tuple[int, int, int]], tails) -> tuple[int, int, Program | None, tuple[int, int]]:
    """The layer's tail code format (every input's code narrowed to it: at most DEEP_BITS), silu's
    output format (int32), the silu program (None: no edge has a tail) and the codes it sees."""
    if not codes:
        return 0, 0, None, (0, 0)
    top = max(max(abs(lo), abs(hi)) / 2.0**f for f, lo, hi in codes.values())
    tail_frac = min(min(f for f, _, _ in codes.values()), frac_for(top, 2 ** (DEEP_BITS - 1)))
    t_lo = min(narrow(lo, f - tail_frac) for f, lo, _ in codes.values())
    t_hi = max(narrow(hi, f - tail_frac) for f, _, hi in codes.values())
    if t_hi - t_lo >= 2**DEEP_BITS:
        raise InputError(f"{given('precision', 'fixed')}: layers[{li}]: the inputs' ranges ({top:.3g}) are too wide for "
                         f"{DEEP_BITS}-bit tail codes")
    if not tails:
        return tail_frac, 0, None, (t_lo, t_hi)
    # twice the largest |silu|: silu(x) - silu(end) stays inside int32
    silu_frac = frac_for(2 * float(np.max(np.abs(silu_f64(np.array([t_lo, t_hi]) / 2.0**tail_frac)))))
    b = Builder(f"l{li}_t_", np.arange(t_lo, t_hi + 1), tail_frac)
    try:
        out = kernels.silu(b, b.x, silu_frac)
    except (Refused, OverflowRefused) as exc:
        raise InputError(f"{given('precision', 'fixed')}: layers[{li}]: the tails' silu: {exc}") from None
    b.program.output = out.name
    return tail_frac, out.frac, b.program, (t_lo, t_hi)


def _node_fracs(out_dim: int, pending: list[_Pending], tails, silu_frac: int, shared: bool) -> list[int]:
    """Each node's Q format: at most one with every coefficient (tails' too) inside int32, at least one
    with every coefficient of PRECISE bits (where both hold); of those, the one with the most int16
    coefficients of PRECISE bits on int16 features (the dual-MAC terms), the larger on a tie. The sums
    are int64: their ranges are checked once the coefficients exist."""
    top = np.full(out_dim, MAX_FRAC, dtype=np.int64)
    low = np.full(out_dim, -60, dtype=np.int64)
    scale = [[] for _ in range(out_dim)]  # log2 of each coefficient at frac 0, of the dual-MAC candidates
    for p in pending:
        if p.coef != 0.0:
            k = math.log2(abs(p.coef)) - p.feature.frac
            if p.feature.narrow:
                scale[p.node].append(k)
            top[p.node] = min(top[p.node], math.floor(math.log2(INT32[1]) - k))
            low[p.node] = max(low[p.node], math.ceil(PRECISE - k))
    groups = [list(range(out_dim))] if shared else [[j] for j in range(out_dim)]
    fracs = [0] * out_dim
    for g in groups:
        hi, lo = int(min(top[j] for j in g)), int(max(low[j] for j in g))
        ks = [k for j in g for k in scale[j]]

        def dual(a: int) -> int:
            return sum(1 for k in ks if PRECISE <= k + a < 15)
        best = max(range(min(lo, hi), hi + 1), key=lambda a: (dual(a), a))
        for j in g:
            fracs[j] = best
    return fracs
