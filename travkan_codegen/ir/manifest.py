"""The IR: the one model description every emitter reads (docs/architecture.md, "IR").

The dataclasses, their JSON manifest and its validation. A manifest is JSON, byte-deterministic
(sorted keys, indent 1, floats as repr so float64 round-trips). ``lowering.ir_from_model`` writes
the "spline" form from a trained TravKAN; the symbolic stage writes the "lite" form in the same
schema; ``reference`` evaluates either.

The "deployment" block carries what the model was trained for (model/deployment.py): the
intensity scales of its features and its operating threshold on the margin logit1 - logit0; a
manifest without it reads as scale 1 and threshold 0.

Format 2 adds the margin output (the last layer has one node, m = logit1 - logit0, and the
logits are (-m/2, m/2)) and the per-edge piecewise cubic ("ppoly" edges, own breakpoints); a
layer without spline edges may omit its grids. Format 3 adds bounded extrapolation and the input
domain: every symbolic and piecewise-cubic edge holds a ``tail`` (outside its domain the edge is
its value at the domain's end plus tail * (silu(x) - silu(end)), the parent spline edge's own
asymptote), and the top-level ``domain`` holds the normalised inputs' training range and the
margin beyond which a cell is out of the model's domain (absent: no cell is ever out of it; the
symbolic stage and lowering always write it). Format 1 and 2 spline manifests load as
format 3 (their domain is their first layer's grid range); a format 1 or 2 lite manifest has no
tails, so it is refused unless the model it came from is given to migrate it
(``Extrapolation``); anything else is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any, Union

import numpy as np
from pydantic import ValidationError

from ..atomic import write_text_atomic
from ..data.intensity import MAX_SCALE, MIN_SCALE, channels_of, scale_ok
from ..errors import InputError, param
from ..data.jsonfile import check_depth, read_json
from ..model.deployment import threshold_problem
from ..model.limits import F32_MAX
from ..names import name_problem
from . import expr as grammar
from .document import FORMAT, MAX_LAYERS, MAX_WIDTH, READABLE_FORMATS, described, document
from .tree import Node, to_sympy

FORMS = ("spline", "lite")
OUTPUTS = ("logits", "margin")
PPOLY_DEGREE = 3
# Bounds that keep reading any file fast (far below a second) and every emitted constant printable.
MAX_BYTES = 8 * 2**20
MAX_JSON_DEPTH = 12
MAX_KNOTS = 2048
MAX_EXPR_CHARS_TOTAL = 200_000
_SHA256 = re.compile(r"[0-9a-f]{64}\Z")
_FAMILY = re.compile(r"[A-Za-z0-9_+-]{1,40}\Z")


@dataclass(frozen=True)
class SplineEdge:
    """phi(x) = scale_base*silu(x) + scale_sp*sum_m coef[m]*B_m(x; grid_i), mask already applied."""

    i: int
    j: int
    coef: tuple[float, ...]
    scale_base: float
    scale_sp: float
    kind: str = field(default="spline", init=False)


@dataclass(frozen=True)
class SymbolicEdge:
    """phi(x) = expr(c; params) + tail * (silu(x) - silu(c)), c = x clamped into ``domain``: the fitted
    formula inside the range it was fitted on, the parent's SiLU asymptote beyond it. Constant
    offsets live in the layer's bias."""

    i: int
    j: int
    family: str
    expr: str
    params: dict[str, float]
    domain: tuple[float, float]
    fit_error: dict[str, float]
    tail: float = 0.0
    kind: str = field(default="symbolic", init=False)

    @property
    def tree(self) -> Node:
        """The typed tree of ``expr`` (ir/tree.py), parsed once per distinct text: what evaluates,
        prints and explains the edge. The ``family`` label is a name only; the tree is the formula."""
        return _parsed(self.expr, tuple(sorted(self.params)))


@dataclass(frozen=True)
class PPolyEdge:
    """phi(x) = sum_q coef[m][q] * (c - breaks[m])**q + tail * (silu(x) - silu(c)), c = x clamped into
    [breaks[0], breaks[-1]], m the piece with breaks[m] <= c < breaks[m+1] (the last piece includes
    breaks[-1]). Cubic pieces; outside the breakpoints the edge continues from its end value along
    the parent's SiLU asymptote (``SymbolicEdge``)."""

    i: int
    j: int
    breaks: tuple[float, ...]
    coef: tuple[tuple[float, ...], ...]  # [pieces][degree + 1], lowest power first
    tail: float = 0.0
    kind: str = field(default="ppoly", init=False)

    @property
    def domain(self) -> tuple[float, float]:
        return self.breaks[0], self.breaks[-1]


@dataclass(frozen=True)
class PrunedEdge:
    """An edge the symbolic stage removed (phi == 0 apart from a constant folded into bias)."""

    i: int
    j: int
    reason: str
    contribution: float
    kind: str = field(default="pruned", init=False)


Edge = Union[SplineEdge, SymbolicEdge, PPolyEdge, PrunedEdge]


@dataclass(frozen=True)
class Layer:
    in_dim: int
    out_dim: int
    grids: tuple[tuple[float, ...], ...]
    bias: tuple[float, ...]
    edges: tuple[Edge, ...]

    @property
    def n_knots(self) -> int:
        return len(self.grids[0]) if self.grids else 0

    @property
    def has_grids(self) -> bool:
        return bool(self.grids)

    def edges_of(self, kind: str) -> tuple[Edge, ...]:
        return tuple(e for e in self.edges if e.kind == kind)


@dataclass(frozen=True)
class Normalization:
    """z = clip((x - mean) * inv_std, -clip, clip): generated code multiplies by the reciprocal."""

    mean: tuple[float, ...]
    std: tuple[float, ...]
    clip: float

    @property
    def inv_std(self) -> tuple[float, ...]:
        return tuple(1.0 / s for s in self.std)


@dataclass(frozen=True)
class Domain:
    """Where the model was fitted, in normalised units z: per input [lo, hi] (the parent's first-layer
    grid range, which spans its training rows), and ``margin``: a cell with some z beyond
    [lo - margin, hi + margin] is out of the model's domain (``reference.FLAG_OUT_OF_DOMAIN``)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]
    margin: float

    def to_dict(self) -> dict[str, Any]:
        return {"lo": list(self.lo), "hi": list(self.hi), "margin": self.margin}


DEFAULT_DOMAIN_MARGIN = 0.25  # z units (training standard deviations): docs/symbolic.md, "Out of domain"
OOD_POLICIES = ("decide", "unknown")  # a cell out of the domain: decided as any other, or not traversable
DEFAULT_OOD = "unknown"  # docs/symbolic.md, "Out of domain": chosen from the figures there


@dataclass(frozen=True)
class Extrapolation:
    """What migrating a format-1/2 lite manifest needs from its model (``lowering.extrapolation``):
    the model's hash, its input domain and every edge's SiLU base scale, mask folded, per layer
    [in, out] in logit form."""

    sha256: str
    domain: Domain
    scale_base: tuple[np.ndarray, ...]

    def tails(self, li: int, margin: bool) -> np.ndarray:
        """Layer li's tails [in, out]; the last layer of a margin-form IR as phi_j1 - phi_j0, [in, 1]."""
        sb = self.scale_base[li]
        return sb[:, 1:2] - sb[:, 0:1] if margin and li == len(self.scale_base) - 1 else sb


@dataclass(frozen=True)
class ModelInfo:
    sha256: str
    feature_names: tuple[str, ...]
    widths: tuple[int, ...]
    k: int


@dataclass(frozen=True)
class IR:
    form: str
    generator: dict[str, str]
    model: ModelInfo
    normalization: Normalization
    layers: tuple[Layer, ...]
    report: dict[str, Any]
    threshold: float = 0.0  # operating threshold on the margin
    intensity_scales: dict[str, float] = field(default_factory=dict)  # channel prefix -> full scale
    output: str = "logits"  # "margin": the last layer computes m = logit1 - logit0 alone
    domain: Domain | None = None  # None: unknown (an in-memory IR), no cell is out of domain

    # -- serialisation -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "form": self.form,
            "output": self.output,
            "generator": dict(self.generator),
            "model": {
                "sha256": self.model.sha256,
                "feature_names": list(self.model.feature_names),
                "widths": list(self.model.widths),
                "k": self.model.k,
            },
            "normalization": {
                "mean": list(self.normalization.mean),
                "std": list(self.normalization.std),
                "clip": self.normalization.clip,
            },
            "layers": [
                {
                    "in_dim": layer.in_dim,
                    "out_dim": layer.out_dim,
                    "grids": [list(g) for g in layer.grids],
                    "bias": list(layer.bias),
                    "edges": [_edge_to_dict(e) for e in layer.edges],
                }
                for layer in self.layers
            ],
            "report": self.report,
            "deployment": {"threshold": self.threshold, "intensity_scales": dict(self.intensity_scales)},
            **({"domain": self.domain.to_dict()} if self.domain is not None else {}),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True, indent=1, allow_nan=False) + "\n"

    def sha256(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    def save(self, path: str | os.PathLike) -> None:
        write_text_atomic(path, self.to_json())

    @classmethod
    def from_json(cls, path: str | os.PathLike, arg: str | None = None, parent: Extrapolation | None = None) -> "IR":
        """Read and validate a manifest file; every problem is an InputError naming ``arg`` (default
        the ``lite`` parameter) and the path."""
        where = f"{arg or param('lite')} {Path(path)}"
        data = read_json(path, where, "IR manifest", MAX_BYTES, MAX_JSON_DEPTH)
        return cls.from_dict(data, source=where, parent=parent)

    @classmethod
    def from_dict(cls, data: Any, source: str = "IR", parent: Extrapolation | None = None) -> "IR":
        """Build and validate; any schema problem is an InputError naming ``source``. A format-1/2
        lite manifest is migrated with ``parent`` (its model's domain and base scales), or refused."""
        try:
            check_depth(data, MAX_JSON_DEPTH)
            ir, legacy = _parse(data)
            if legacy and parent is not None:
                ir = migrate(ir, parent)
        except ValidationError as exc:
            raise InputError(f"{source}: invalid IR manifest: {described(exc)}") from None
        except ValueError as exc:
            raise InputError(f"{source}: invalid IR manifest: {exc}") from None
        if legacy and parent is None:
            raise InputError(f"{source}: a {data['format']} lite manifest has no extrapolation tails or input "
                             f"domain ({FORMAT}): re-run `travkan-codegen symbolic`, or give the model it came from "
                             f"({param('model')}) to migrate it")
        problem = validate(ir)
        if problem:
            raise InputError(f"{source}: invalid IR manifest: {problem}")
        return ir

    # -- queries -------------------------------------------------------------------------------
    @property
    def n_in(self) -> int:
        return self.model.widths[0]

    @property
    def n_out(self) -> int:
        """Logits the generated code writes (2 in margin form, from one margin node)."""
        return self.model.widths[-1]

    @property
    def margin(self) -> bool:
        return self.output == "margin"

    def layer_widths(self) -> tuple[int, ...]:
        """Node counts per layer boundary: the model's widths, with one margin node last in margin form."""
        w = tuple(self.model.widths)
        return w[:-1] + (1,) if self.margin else w



def _edge_to_dict(e: Edge) -> dict[str, Any]:
    if isinstance(e, SplineEdge):
        return {"i": e.i, "j": e.j, "kind": "spline", "coef": list(e.coef),
                "scale_base": e.scale_base, "scale_sp": e.scale_sp}
    if isinstance(e, SymbolicEdge):
        return {"i": e.i, "j": e.j, "kind": "symbolic", "family": e.family, "expr": e.expr,
                "params": dict(e.params), "domain": list(e.domain), "fit_error": dict(e.fit_error), "tail": e.tail}
    if isinstance(e, PPolyEdge):
        return {"i": e.i, "j": e.j, "kind": "ppoly", "breaks": list(e.breaks), "coef": [list(c) for c in e.coef],
                "tail": e.tail}
    return {"i": e.i, "j": e.j, "kind": "pruned", "reason": e.reason, "contribution": e.contribution}


def _parse(data: Any) -> tuple[IR, bool]:
    """The IR, and whether it is a format-1/2 lite manifest (no tails, no domain: ``migrate``). Pydantic
    checks what each key holds (ir/document.py); this builds the dataclasses."""
    doc = document(data)
    output = doc.output if doc.format != READABLE_FORMATS[0] else "logits"
    if not isinstance(output, str):
        raise ValueError("output must be a string")
    m, nrm, d = doc.model, doc.normalization, doc.deployment
    ir = IR(str(doc.form), dict(doc.generator), ModelInfo(str(m.sha256), tuple(m.feature_names), tuple(m.widths), m.k),
            Normalization(tuple(nrm.mean), tuple(nrm.std), nrm.clip),
            tuple(Layer(ld.in_dim, ld.out_dim, tuple(tuple(g) for g in ld.grids), tuple(ld.bias),
                        tuple(_edge(e, f"layers[{li}].edges[{n}]") for n, e in enumerate(ld.edges)))
                  for li, ld in enumerate(doc.layers)),
            doc.report, d.threshold, dict(d.intensity_scales), output)
    if doc.format == FORMAT:  # a manifest may state no domain: then no cell is ever out of it
        dom = doc.domain
        return replace(ir, domain=None if dom is None else Domain(tuple(dom.lo), tuple(dom.hi), dom.margin)), False
    if ir.form == "spline":  # its edges extrapolate by their own semantics; its domain is its grid range
        return replace(ir, domain=grid_domain(ir.layers[0].grids, ir.model.k)), False
    return ir, ir.form == "lite"


def _edge(e, where: str) -> Edge:
    """One edge's dataclass from its document (a format-1/2 edge has no tail: 0 until ``migrate``)."""
    tail = getattr(e, "tail", 0.0)
    if e.kind == "spline":
        return SplineEdge(e.i, e.j, tuple(e.coef), e.scale_base, e.scale_sp)
    if e.kind == "symbolic":
        if len(e.domain) != 2:
            raise ValueError(f"{where}.domain must be [lo, hi]")
        return SymbolicEdge(e.i, e.j, e.family, e.expr, dict(e.params), (e.domain[0], e.domain[1]), dict(e.fit_error),
                            tail)
    if e.kind == "ppoly":
        return PPolyEdge(e.i, e.j, tuple(e.breaks), tuple(tuple(c) for c in e.coef), tail)
    return PrunedEdge(e.i, e.j, e.reason, e.contribution)


def grid_domain(grids: Any, k: int, margin: float = DEFAULT_DOMAIN_MARGIN) -> Domain:
    """The domain a first layer's knot vectors [in][G+2k+1] span: each input's original grid
    [t_k, t_{G+k}], which update_grid_from_samples sets to the training rows' range."""
    g = np.asarray(grids, dtype=np.float64)
    if g.ndim != 2 or g.shape[1] < 2 * k + 2:
        raise ValueError("layers[0].grids must hold one knot vector per input to give the model's domain")
    return Domain(tuple(float(v) for v in g[:, k]), tuple(float(v) for v in g[:, -k - 1]), margin)


def migrate(ir: IR, parent: Extrapolation) -> IR:
    """A format-1/2 lite IR as format 3: every kept edge's tail from its parent edge's base scale,
    the domain from the parent's first-layer grid."""
    if parent.sha256 != ir.model.sha256 or len(parent.scale_base) != len(ir.layers):
        raise ValueError("the model given to migrate it is not the model it was extracted from (sha256)")
    layers = []
    for li, layer in enumerate(ir.layers):
        tails = parent.tails(li, ir.margin)
        if tails.shape != (layer.in_dim, layer.out_dim):
            raise ValueError("the model given to migrate it has other layer widths")
        edges = tuple(replace(e, tail=float(tails[e.i, e.j])) if isinstance(e, (SymbolicEdge, PPolyEdge)) else e
                      for e in layer.edges)
        layers.append(replace(layer, edges=edges))
    return replace(ir, layers=tuple(layers), domain=parent.domain)


def validate(ir: IR) -> str | None:
    """Return the first problem found, or None. Emitters may rely on everything checked here."""
    if ir.form not in FORMS:
        return f"form {ir.form!r} is not one of {FORMS}"
    if ir.output not in OUTPUTS:
        return f"output {ir.output!r} is not one of {OUTPUTS}"
    w, k = ir.model.widths, ir.model.k
    if not 2 <= len(w) <= MAX_LAYERS + 1 or any(not 1 <= x <= MAX_WIDTH for x in w):
        return f"model.widths {list(w)} must have 2..{MAX_LAYERS + 1} entries in 1..{MAX_WIDTH}"
    if ir.margin and w[-1] != 2:
        return f"output 'margin' needs 2 logits, model.widths ends in {w[-1]}"
    if not 1 <= k <= 5:
        return f"model.k={k} must be in 1..5"
    problem = (_validate_model_block(ir.model) or _validate_normalization(ir.normalization, w[0])
               or _validate_deployment(ir) or _validate_domain(ir.domain, w[0]))
    if problem:
        return problem
    if len(ir.layers) != len(w) - 1:
        return f"{len(ir.layers)} layers for widths {list(w)}"
    if sum(len(e.expr) for layer in ir.layers for e in layer.edges_of("symbolic")) > MAX_EXPR_CHARS_TOTAL:
        return f"the symbolic edges' expressions exceed {MAX_EXPR_CHARS_TOTAL} characters in all"
    lw = ir.layer_widths()
    for li, layer in enumerate(ir.layers):
        problem = _validate_layer(layer, lw[li], lw[li + 1], k, ir.form)
        if problem:
            return f"layers[{li}]: {problem}"
    return None


def _validate_model_block(model: ModelInfo) -> str | None:
    if not _SHA256.match(model.sha256):
        return "model.sha256 must be 64 lowercase hex digits"
    if len(model.feature_names) != model.widths[0]:
        return f"{len(model.feature_names)} feature names for {model.widths[0]} inputs"
    for index, name in enumerate(model.feature_names):
        problem = name_problem(name)
        if problem:
            return f"model.feature_names[{index}] is {problem}"
    if len(set(model.feature_names)) != len(model.feature_names):
        return "model.feature_names holds a name twice"
    return None


def _validate_normalization(nrm: Normalization, d: int) -> str | None:
    """The generated code stores mean, 1/std and clip in float32: each must be finite there."""
    if len(nrm.mean) != d or len(nrm.std) != d:
        return f"normalization mean/std must have {d} entries"
    every = list(nrm.mean) + list(nrm.std) + [nrm.clip]
    if not all(math.isfinite(v) for v in every):
        return "normalization holds NaN/Inf"
    if any(s <= 0 for s in nrm.std) or nrm.clip <= 0:
        return "normalization std and clip must be > 0"
    if not all(abs(v) <= F32_MAX for v in every) or not all(s >= 1.0 / F32_MAX for s in nrm.std):
        return "normalization mean, std, 1/std and clip must lie inside the float32 range"
    return None


def _validate_deployment(ir: "IR") -> str | None:
    """The threshold and each intensity scale's reciprocal are float32 constants in the generated code."""
    problem = threshold_problem(ir.threshold)
    if problem:
        return f"deployment.threshold {ir.threshold!r} {problem}"
    used = channels_of(ir.model.feature_names)
    if sorted(ir.intensity_scales) != sorted(used) and ir.intensity_scales:
        return f"deployment.intensity_scales must name the channels {used} the features use"
    if not all(scale_ok(v) for v in ir.intensity_scales.values()):
        return f"deployment.intensity_scales must be numbers in {MIN_SCALE:g}..{MAX_SCALE:g}"
    return None


def _validate_domain(dom: Domain | None, d: int) -> str | None:
    """Ordered float32 ranges per input and a margin >= 0: the generated code compares z with
    lo - margin and hi + margin in float32."""
    if dom is None:
        return None
    if len(dom.lo) != d or len(dom.hi) != d:
        return f"domain lo/hi must have {d} entries"
    if not (0.0 <= dom.margin <= F32_MAX / 4) or not all(abs(v) <= F32_MAX / 4 for v in dom.lo + dom.hi):
        return "domain lo, hi and margin must be finite inside a quarter of the float32 range, margin >= 0"
    if any(a > b for a, b in zip(dom.lo, dom.hi)):
        return "domain lo must not exceed hi"
    return None


def _in_f32(values) -> bool:
    return all(abs(v) <= F32_MAX for v in values)


def _validate_layer(layer: Layer, n_in: int, n_out: int, k: int, form: str) -> str | None:
    if (layer.in_dim, layer.out_dim) != (n_in, n_out):
        return f"in_dim/out_dim {layer.in_dim}/{layer.out_dim} do not match widths {n_in}/{n_out}"
    if len(layer.bias) != n_out or not _in_f32(layer.bias):
        return f"bias must hold {n_out} finite numbers inside the float32 range"
    problem = _validate_grids(layer, n_in, k, form)
    if problem:
        return problem
    n_coef = layer.n_knots - k - 1
    seen = set()
    kept: dict[int, tuple[float, float]] = {}
    for e in layer.edges:
        if isinstance(e, (SymbolicEdge, PPolyEdge)):
            if not (math.isfinite(e.tail) and abs(e.tail) <= F32_MAX):
                return f"edge ({e.i}, {e.j}) has a tail outside the float32 range"
            if isinstance(e, PPolyEdge) and len(e.breaks) < 2:  # it has no domain to compare
                return f"edge ({e.i}, {e.j}): {_validate_ppoly(e)}"
            if kept.setdefault(e.i, e.domain) != e.domain:  # the generated code clamps each input once
                return (f"edge ({e.i}, {e.j}): domain {list(e.domain)} differs from input {e.i}'s other "
                        f"edges' {list(kept[e.i])} (the kept edges of one input share its fitted range)")
        if not (0 <= e.i < n_in and 0 <= e.j < n_out):
            return f"edge ({e.i}, {e.j}) out of range"
        if (e.i, e.j) in seen:
            return f"edge ({e.i}, {e.j}) appears twice"
        seen.add((e.i, e.j))
        if isinstance(e, SplineEdge):
            if len(e.coef) != n_coef:
                return f"edge ({e.i}, {e.j}) has {len(e.coef)} coefficients, expected G+k={n_coef}"
            if not _in_f32((*e.coef, e.scale_base, e.scale_sp)):
                return f"edge ({e.i}, {e.j}) holds NaN/Inf or a number outside the float32 range"
        elif form == "spline":
            return f"edge ({e.i}, {e.j}) is {e.kind} in a spline-form IR"
        elif isinstance(e, SymbolicEdge):
            problem = _validate_expr(e)
            if problem:
                return f"edge ({e.i}, {e.j}): {problem}"
        elif isinstance(e, PPolyEdge):
            problem = _validate_ppoly(e)
            if problem:
                return f"edge ({e.i}, {e.j}): {problem}"
    keys = [(e.j, e.i) for e in layer.edges]
    if keys != sorted(keys):
        return "edges must be sorted by (j, i)"
    return None


def _validate_grids(layer: Layer, n_in: int, k: int, form: str) -> str | None:
    """Every input's knots, or none at all in a lite layer without spline edges; the C holds them
    and the reciprocals of their spans in float32."""
    if not layer.grids and form == "lite" and not layer.edges_of("spline"):
        return None
    if len(layer.grids) != n_in:
        return f"{len(layer.grids)} grids for {n_in} inputs"
    n_knots = layer.n_knots
    if not 2 * k + 2 <= n_knots <= MAX_KNOTS:
        return f"grids need 2k+2={2 * k + 2}..{MAX_KNOTS} knots"
    for gi, g in enumerate(layer.grids):
        if len(g) != n_knots:
            return f"grids[{gi}] has {len(g)} knots, grids[0] has {n_knots}"
        if not _in_f32(g) or any(b < a for a, b in zip(g, g[1:])):
            return f"grids[{gi}] must be finite, inside the float32 range and non-decreasing"
        if any(0.0 < b - a < 1.0 / F32_MAX for a, b in zip(g, g[1:])):
            return f"grids[{gi}] has knots too close to invert in float32"
    return None


def _validate_ppoly(e: PPolyEdge) -> str | None:
    """Ordered float32 breakpoints, cubic pieces, and every value a piece takes on its interval
    (bounded by sum |c_q| h^q) inside float32."""
    b = e.breaks
    if not 2 <= len(b) <= MAX_KNOTS or len(e.coef) != len(b) - 1:
        return (f"ppoly needs 2..{MAX_KNOTS} breaks and one piece per interval ({len(b)} breaks, "
                f"{len(e.coef)} pieces)")
    if not _in_f32(b) or any(y <= x for x, y in zip(b, b[1:])):
        return "ppoly breaks must be finite, inside the float32 range and strictly increasing"
    if any(len(c) != PPOLY_DEGREE + 1 for c in e.coef):
        return f"every ppoly piece must hold {PPOLY_DEGREE + 1} coefficients (cubic)"
    if not all(_in_f32(c) for c in e.coef):
        return "ppoly coefficients hold NaN/Inf or a number outside the float32 range"
    try:  # plain floats: a manifest holds thousands of 4-coefficient pieces
        bound = max(sum(abs(cq) * (hi - lo) ** q for q, cq in enumerate(c)) for lo, hi, c in zip(b, b[1:], e.coef))
    except OverflowError:
        bound = math.inf
    if not bound <= F32_MAX:
        return "a ppoly piece reaches values outside the float32 range on its interval"
    return None


def _validate_expr(e: SymbolicEdge) -> str | None:
    """The bounded grammar of ``ir.expr``, an ordered float32 domain, and finite float32 values on it."""
    if not _FAMILY.match(e.family):
        return f"family {e.family[:40]!r} must be 1-40 letters, digits or _ + -"
    lo, hi = e.domain
    if not (_in_f32(e.domain) and lo <= hi):
        return f"domain [{lo!r}, {hi!r}] must be finite, inside the float32 range and ordered (lo <= hi)"
    if not all(math.isfinite(v) for v in e.params.values()):
        return "params hold NaN/Inf"
    try:
        tree = _parsed(e.expr, tuple(sorted(e.params)))
    except grammar.ExprError as exc:
        return f"expr {e.expr[:80]!r} is not parsable ({exc})"
    try:
        grammar.check(tree, e.params, e.domain)
    except grammar.ExprError as exc:
        return f"expr {e.expr[:80]!r} on domain [{lo!r}, {hi!r}]: {exc}"
    return None


@lru_cache(maxsize=4096)
def _parsed(expr: str, names: tuple[str, ...]) -> Node:
    """One parse per distinct expression text (a manifest repeats a dozen families hundreds of times)."""
    return grammar.parse(expr, names)


def parse_expr(expr: str, params: dict[str, float]):
    """An edge expression as sympy, with ``x`` and the parameter names as plain symbols (``ir.tree``)."""
    import sympy  # see ir.tree.to_sympy

    names = tuple(sorted(params))
    symbols = {"x": sympy.Symbol("x"), **{p: sympy.Symbol(p) for p in names}}
    return to_sympy(_parsed(expr, names), symbols)
