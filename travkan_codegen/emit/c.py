"""Context builder for the C target: templates/model.h.j2 and templates/model.c.j2.

``emit_c(ir, name)`` returns ``{"NAME.c": text, "NAME.h": text}``. All C text comes from the
templates; this module only turns the plan into typed values (literal strings, sizes, and
single expressions from the sympy printer).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from .. import __version__
from ..errors import InputError
from ..ir import reference
from ..ir.manifest import DEFAULT_OOD, IR
from ..model.deployment import threshold_problem
from . import literals
from .env import FLAGS_PARITY, PRECISION, check_c_identifier, render
from .plan import LayerPlan, input_symbol, plan
from .printers import KanCPrinter

OUTPUT_NAMES = ("logit_not_traversable", "logit_traversable")


M4F_STACK = 2048       # the Cortex-M4F stack target of scripts/firmware_check.sh
FRAME_RESERVE = 256    # of it, left for frames, spills and scalars (248 B measured on the default Lite)


def block_size(ir: IR, plans: tuple[LayerPlan, ...]) -> int:
    """Cells per block of the layer loops (NAME_BLOCK). 8 for a formula whose float32 block buffers
    (inputs, logits, hidden layers) leave FRAME_RESERVE of the M4F stack: two 128-bit vectors
    (or one 256-bit) per operation, so each broadcast constant serves twice the cells; else 4, one
    128-bit vector of floats, also wherever a layer keeps spline edges (per-cell scratch)."""
    buffers = ir.n_in + ir.n_out + sum(ir.model.widths[1:-1])
    fits = 4 * 8 * buffers <= M4F_STACK - FRAME_RESERVE
    return 8 if fits and all(lp.spline is None for lp in plans) else 4


@dataclass(frozen=True)
class Precision:
    name: str          # "f32" / "f64"
    ctype: str         # "float" / "double"
    uint: str          # integer type of the same width, for the fast-math-proof bit test
    exp_mask: str
    mant_mask: str
    sign_shift: int
    fn_suffix: str     # libm name suffix: expf vs exp
    abs_mask: str      # all bits but the sign: |v| as an unsigned integer

    def lit(self, v: float) -> str:
        return literals.c_float(v, self.name)

    def lits(self, values) -> list[str]:
        return literals.c_floats(values, self.name)

    def bits(self, v: float) -> str:
        """The representation of v in this precision, as an unsigned C literal."""
        if self.name == "f32":
            return f"0x{int(np.float32(v).view(np.uint32)):08x}u"
        return f"0x{int(np.float64(v).view(np.uint64)):016x}u"

    def tokens(self, clip: float) -> dict[str, str]:
        """Values of the fixed runtime's precision placeholders (templates/runtime/contract.h)."""
        return {PRECISION: self.name, "fp_real": self.ctype, "fp_bits": self.uint, "fp_exp": "exp" + self.fn_suffix,
                "REAL_ZERO": self.lit(0.0), "REAL_ONE": self.lit(1.0), "REAL_CLIP": self.lit(clip),
                "REAL_ABS_MASK": self.abs_mask, "REAL_CLIP_BITS": self.bits(clip),
                "REAL_EXP_MASK": self.exp_mask, "REAL_MANT_MASK": self.mant_mask, "REAL_SIGN_SHIFT": str(self.sign_shift)}


F32 = Precision("f32", "float", "uint32_t", "0x7f800000u", "0x007fffffu", 31, "f", "0x7fffffffu")
F64 = Precision("f64", "double", "uint64_t", "0x7ff0000000000000u", "0x000fffffffffffffu", 63, "", "0x7fffffffffffffffu")
PRECISIONS = (F32, F64)


def _layer_context(lp: LayerPlan, p: Precision, name: str) -> dict:
    ctx: dict = {"index": lp.index, "in_dim": lp.in_dim, "out_dim": lp.out_dim, "has_bias": lp.has_bias,
                 "bias": p.lits(lp.bias), "spline": None, "symbolic": None, "ppoly": None, "bounds": None}
    q = lp.ppoly
    if q is not None:
        ctx["ppoly"] = {
            "n_edges": q.n_edges, "n_breaks": int(q.breaks.size), "n_coef": int(q.coef.size),
            "degree": q.coef.shape[1] - 1, "breaks": p.lits(q.breaks), "coef": p.lits(q.coef),
            "index": [v for e in range(q.n_edges) for v in (q.inputs[e], q.outputs[e], q.first[e], q.pieces[e])],
            "itype": "unsigned short" if q.max_index < 65536 else "unsigned long",
        }
    s = lp.spline
    if s is not None:
        ctx["spline"] = {
            "n_sp": s.n_sp, "k": s.k, "n_knots": s.n_knots, "n_padded_knots": s.n_padded_knots,
            "n_padded_coef": s.n_padded_coef, "identity": s.identity, "inputs": list(s.inputs),
            "search_steps": search_steps(s.n_knots), "lut": None if s.lut is None else {
                "buckets": s.lut.buckets, "steps": s.lut.steps, "inv_w": p.lits(s.lut.inv_w),
                "start": [int(v) for v in s.lut.start.ravel()],
                "itype": "unsigned char" if s.n_knots <= 256 else "unsigned short"},
            "knots": p.lits(s.knots), "scale_base": p.lits(s.scale_base),
            "ppoly": None if s.ppoly is None else p.lits(s.ppoly),
            "inv_dt": p.lits(s.inv_dt) if s.ppoly is None else None,
            "coef": p.lits(s.coef) if s.ppoly is None else None,
        }
    b = lp.bounds
    if b is not None:
        ctx["bounds"] = {"n_inputs": len(b.inputs), "inputs": list(b.inputs), "lo": p.lits(b.lo), "hi": p.lits(b.hi),
                         "n_tails": len(b.tails), "tails": p.lits(b.tails), "nodes": list(b.nodes), "first": list(b.first)}
    y = lp.symbolic
    if y is not None:
        names = {input_symbol(i).name: f"x{i}" for i in range(lp.in_dim)}  # loaded per cell by the template
        names.update({t: t for t, _ in y.temps})
        # float32 calls the inline, vectorisable e^x of templates/runtime/exp.c and, where the argument
        # is bounded, sin and cos of templates/runtime/sin.c; float64 keeps libm's
        f32 = p.name == "f32"
        printer = KanCPrinter(p.name, names, f"{name}_exp_f32" if f32 else None, f"{name}_sin_f32" if f32 else None)
        ctx["symbolic"] = {
            "inputs": list(y.inputs),
            "temps": [(t, printer.doprint(e)) for t, e in y.temps],
            "outputs": [(j, printer.doprint(e)) for j, e in y.outputs],
        }
        ctx["inline_exp"] = printer.used_exp_fn
        ctx["inline_sin"] = printer.used_sin_fn
    return ctx


def _precision_context(ir: IR, plans: tuple[LayerPlan, ...], p: Precision, name: str) -> dict:
    layers = [_layer_context(lp, p, name) for lp in plans]
    # silu: the base of spline edges and the tails of bounded formula edges; in float32 on the inline e^x,
    # so the float32 path links no libm
    uses_silu = any(lp.spline is not None or (lp.bounds is not None and lp.bounds.has_tails) for lp in plans)
    tokens = p.tokens(ir.normalization.clip)
    if p.name == "f32" and uses_silu:
        tokens["fp_exp"] = f"{name}_exp_f32"
    domain = None
    if ir.domain is not None:
        lo, hi = reference.domain_bounds(ir.domain)
        domain = {"lo": p.lits(lo), "hi": p.lits(hi)}
    return {"name": p.name, "T": p.ctype, "zero": p.lit(0.0), "one": p.lit(1.0), "half": p.lit(0.5),
            "tokens": tokens, "mean": p.lits(ir.normalization.mean), "domain": domain,
            "inv_std": p.lits(ir.normalization.inv_std), "layers": layers, "uses_silu": uses_silu,
            "inline_exp": any(layer.get("inline_exp", False) for layer in layers) or (p.name == "f32" and uses_silu),
            "inline_sin": any(layer.get("inline_sin", False) for layer in layers)}


def search_steps(n: int) -> list[int]:
    """Step sizes of the branch-free binary search over n sorted knots (fixed at generation time)."""
    steps = []
    while n > 1:
        steps.append(n // 2)
        n -= n // 2
    return steps


def golden_inputs(ir: IR, n: int) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """n self-test rows (float32-representable) and their special injections (kind, column).

    Row 0: the mean (normalised 0); row 1: far outside (clipped); row 2: NaN in one column;
    row 3: +Inf in one column; the rest: mean + std * U(-3, 3), seeded by the IR hash.
    Kinds: 0 none, 1 NaN, 2 +Inf, 3 -Inf.
    """
    d = ir.n_in
    mean, std = np.asarray(ir.normalization.mean), np.asarray(ir.normalization.std)
    rng = np.random.default_rng(int(ir.sha256()[:12], 16))
    rows, special = [], []
    for r in range(n):
        if r == 0:
            x = mean.copy()
        elif r == 1:
            x = mean + 1e3 * std * np.where(np.arange(d) % 2 == 0, 1.0, -1.0)
        else:
            x = mean + std * rng.uniform(-3.0, 3.0, d)
        rows.append(x)
        special.append((1, 0) if r == 2 else (2, d - 1) if r == 3 else (0, 0))
    f32_max = float(np.finfo(np.float32).max)  # a mean near the float32 limit must not round row 1 to inf
    X = np.clip(np.asarray(rows).reshape(n, d), -f32_max, f32_max).astype(np.float32).astype(np.float64)
    return X, special


def _selftest_context(ir: IR, n: int) -> dict:
    X, special = golden_inputs(ir, n)
    Xs = X.copy()
    for r, (kind, col) in enumerate(special):
        if kind:
            Xs[r, col] = {1: np.nan, 2: np.inf, 3: -np.inf}[kind]
    magnitude = np.zeros(n)
    with np.errstate(over="ignore", invalid="ignore"):  # the far rows may overflow an edge: the goldens say so
        y, flags = reference.forward(ir, Xs, magnitude) if n else (np.zeros((0, ir.n_out)), np.zeros(0, dtype=int))
    # 12 significant digits: far inside the tolerances, and an ulp-level libm difference on another
    # machine (NumPy's SIMD exp) does not change the generated text
    y = np.array([float(f"{v:.12g}") for v in y.ravel()]).reshape(y.shape)
    tol64 = 1e-10 * (1.0 + np.abs(y))
    # f32 rounding grows with the sum of |terms| (cancellation in long symbolic sums), not |y|
    # (rounded to 3 digits so the text stays machine-independent)
    scale = np.array([float(f"{m:.3g}") for m in magnitude])[:, None]
    tol32 = 1e-4 * (1.0 + np.abs(y)) + 64 * float(np.finfo(np.float32).eps) * scale
    return {"n": n, "x": literals.c_floats(X, "f64"), "special": special, "y": literals.c_floats(y, "f64"),
            "tol32": literals.c_floats(tol32, "f64"), "tol64": literals.c_floats(tol64, "f64"),
            "flags": [int(f) for f in flags]}


def stack_bytes(ir: IR, plans: tuple[LayerPlan, ...]) -> int:
    """Worst-case stack of the f64 path (the larger), as an upper bound on any call chain.

    block: z and logits of the block's cells, two int flag arrays (the block's, the batch's);
    forward: every inter-layer buffer of the block; the largest layer: span (size_t), k+1
    bases and silu per spline input of one cell; plus 128 bytes per function for saved registers,
    spills and scalars (tests compare it with gcc -fstack-usage), one more function for
    classify_f32_batch above an entry.
    """
    k = ir.model.k
    layer = max((8 * lp.spline.n_sp * (k + 2) + 8 * lp.spline.n_sp if lp.spline else 0) for lp in plans)  # >= ppoly's
    doubles = ir.n_in + ir.n_out + sum(ir.model.widths[1:-1])
    return int(block_size(ir, plans) * (8 * doubles + 4 * 2) + layer + 128 * (5 + len(plans)))


def threshold_context(ir: IR) -> dict:
    """NAME_THRESHOLD as a float32 literal: train stores float32-representable thresholds, and another
    is refused, since a float and a double comparison of a float margin could then disagree."""
    t = float(ir.threshold)
    problem = threshold_problem(t)
    if problem:  # a manifest or model file was refused on reading; this is an IR built in memory
        raise InputError(f"manifest: threshold {t!r} {problem}")
    return {"threshold_f32": literals.c_float(t, "f32")}


def emit_c(ir: IR, name: str, selftest_vectors: int = 8, spline_eval: str = "auto",
           ood: str = DEFAULT_OOD) -> dict[str, str]:
    check_c_identifier(name)
    plans = plan(ir, spline_eval)
    ir_sha = ir.sha256()
    widths = list(ir.model.widths)
    out_names = list(OUTPUT_NAMES) if ir.n_out == 2 else [f"logit_{j}" for j in range(ir.n_out)]
    ctx = {
        "name": name, "NAME": name.upper(), "version": __version__, "form": ir.form,
        "model_sha256": ir.model.sha256, "ir_sha256": ir_sha, "flags": " ".join(FLAGS_PARITY),
        "n_in": ir.n_in, "n_out": ir.n_out, "widths": widths, "max_width": max(widths),
        "hidden": [(li, w) for li, w in enumerate(widths[1:-1], start=1)],
        "n_layers": len(plans), "k": ir.model.k, "margin": ir.margin, "block": block_size(ir, plans),
        "feature_names": list(ir.model.feature_names), "output_names": out_names,
        "stack_bytes": stack_bytes(ir, plans),
        "has_spline": any(lp.spline is not None for lp in plans),
        "ood": ood, "has_domain": ir.domain is not None,
        "ood_margin_f32": literals.c_float(ir.domain.margin if ir.domain is not None else 0.0, "f32"),
        "n_spline_edges": sum(len(lay.edges_of("spline")) for lay in ir.layers),
        "n_symbolic_edges": sum(len(lay.edges_of("symbolic")) for lay in ir.layers),
        "n_ppoly_edges": sum(len(lay.edges_of("ppoly")) for lay in ir.layers),
        "n_pruned_edges": sum(lp.n_pruned for lp in plans),
        "selftest": _selftest_context(ir, selftest_vectors),
        **threshold_context(ir),
        "precisions": [_precision_context(ir, plans, p, name) for p in PRECISIONS],
    }
    header = render("model.h.j2", **ctx)
    source = render("model.c.j2", header_sha256=hashlib.sha256(header.encode()).hexdigest(), **ctx)
    return {f"{name}.h": header, f"{name}.c": source}
