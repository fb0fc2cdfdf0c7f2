"""Human-readable view of a Lite manifest: the whole model as one grouped formula, one plot per kept
edge and a markdown report.

The formula writes the margin m = logit1 - logit0 the way the seed paper writes its Lite: a sum
of groups -- linear, quadratic (and cubic), exponential (exp, tanh, gaussian), sinusoidal,
rational, composite terms, piecewise cubics, then the bias. A hidden node whose output edge is
linear is substituted into m (its terms scaled), and every input's polynomial terms are summed
into one polynomial, so most of a sparse Lite reads as one flat sum; a hidden node behind a
nonlinear output edge is written once, below, in the same groups. Each plot overlays the learned
edge (full model, float64), the Lite's term (shifted by its best constant, which the manifest
folded into the bias) and the histogram of the edge's input on the table.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import sympy

from ..atomic import write_text_atomic
from ..ir.bspline import bspline_basis, silu
from ..ir.manifest import IR, PPolyEdge, SplineEdge, SymbolicEdge
from ..ir.reference import extrapolated, forward_normalized, normalize, ppoly_edge, spline_edge
from ..ir.tree import evaluate
from .assemble import edge_expr
from .families import library
from .model_arrays import LayerArrays, margin_layer

GROUPS = (("linear", "L", "linear"), ("quadratic", "Q", "quadratic and cubic"), ("exponential", "E", "exponential"),
          ("sinusoidal", "S", "sinusoidal"), ("rational", "R", "rational"), ("composite", "C", "composite"),
          ("piecewise", "P", "piecewise cubic"), ("spline", "B", "exact B-spline"))
DIGITS = 3
X = sympy.Symbol("x")
FAMILY_OF_TREE = {f.tree: f for f in library()}  # the family whose formula an edge's expression is


def edge_values(ir: IR, li: int, e, x: np.ndarray) -> np.ndarray:
    """The edge the manifest holds at x [B]: a symbolic edge by its expression (its family label
    is only a name, and a manifest may say "custom"), clamped into its domain, its tail beyond."""
    layer = ir.layers[li]
    if isinstance(e, SymbolicEdge):
        c = np.clip(x, *e.domain)
        return extrapolated(evaluate(e.tree, c, e.params), x, c, e.tail)
    if isinstance(e, PPolyEdge):
        return ppoly_edge(e, x)
    if isinstance(e, SplineEdge):
        return spline_edge(e, bspline_basis(x[:, None], np.asarray(layer.grids[e.i])[None], ir.model.k)[:, 0], silu(x))
    return np.zeros_like(x)


def layer_inputs(ir: IR, X: np.ndarray) -> list[np.ndarray]:
    z, _ = normalize(ir.normalization, X)
    acts = [z]
    for li in range(len(ir.layers) - 1):
        acts.append(forward_normalized(replace(ir, layers=ir.layers[:li + 1], output="logits"), acts[0])[0])
    return acts


def feature_ranking(ir: IR, X: np.ndarray) -> list[tuple[str, float]]:
    """RMS change of the Lite margin when feature i's first-layer edges are held at their mean."""
    acts = layer_inputs(ir, X)
    z, h = acts[0], acts[1]
    rest = replace(ir, layers=ir.layers[1:], domain=None)  # the domain is the first layer's inputs'
    base, _ = forward_normalized(rest, h)
    m0 = base[:, 1] - base[:, 0]
    scores = []
    for i, name in enumerate(ir.model.feature_names):
        dh = np.zeros_like(h)
        for e in ir.layers[0].edges:
            if e.i == i and not e.kind == "pruned":
                v = edge_values(ir, 0, e, z[:, i])
                dh[:, e.j] += v - v.mean()
        out, _ = forward_normalized(rest, h - dh)
        scores.append((name, float(np.sqrt(np.mean((out[:, 1] - out[:, 0] - m0) ** 2)))))
    return sorted(scores, key=lambda t: (-t[1], t[0]))


# -- the grouped formula ---------------------------------------------------------------------------
def _rounded(expr: sympy.Expr, digits: int) -> sympy.Expr:
    return expr.xreplace({f: sympy.Float(f, digits) for f in expr.atoms(sympy.Float)})


def _group(e) -> str:
    """A symbolic edge's group is its expression's family's (whatever its label says), else composite."""
    if isinstance(e, SymbolicEdge):
        fam = FAMILY_OF_TREE.get(e.tree)
        return fam.group if fam is not None else "composite"
    return "piecewise" if isinstance(e, PPolyEdge) else "spline"


def _affine(e) -> tuple[float, float] | None:
    """(slope, offset) of an edge whose expression is at most linear in its input, else None."""
    if not isinstance(e, SymbolicEdge):
        return None
    expr = edge_expr(e)
    if not expr.is_polynomial(X):
        return None
    poly = sympy.Poly(expr, X)
    return (float(poly.coeff_monomial(X)), float(poly.coeff_monomial(1))) if poly.degree() <= 1 else None


class _Node:
    """One node's terms in the groups: polynomials summed per argument, the rest listed."""

    def __init__(self, digits: int) -> None:
        self.digits = digits
        self.poly: dict[str, sympy.Expr] = {}
        self.terms: dict[str, list[str]] = {g: [] for g, _, _ in GROUPS}
        self.bias = 0.0

    def add(self, e, arg: str, scale: float, li: int) -> None:
        if isinstance(e, SymbolicEdge):
            expr = edge_expr(e) * scale
            if expr.is_polynomial(X):  # summed per argument, split by degree in ``lines``
                self.poly[arg] = self.poly.get(arg, sympy.Integer(0)) + sympy.expand(expr)
            else:
                self.terms[_group(e)].append(sympy.sstr(_rounded(expr, self.digits).xreplace({X: sympy.Symbol(arg)})))
        else:
            kind = "p" if isinstance(e, PPolyEdge) else "s"
            size = f"{len(e.coef)} pieces on [{e.breaks[0]:.3g}, {e.breaks[-1]:.3g}]" if isinstance(e, PPolyEdge) else "B-spline"
            factor = "" if scale == 1.0 else f"{scale:.{self.digits}g}*"
            self.terms[_group(e)].append(f"{factor}{kind}{li}_{e.i}_{e.j}({arg}; {size})")

    def absorb(self, other: "_Node", scale: float) -> None:
        for arg, poly in other.poly.items():
            self.poly[arg] = self.poly.get(arg, sympy.Integer(0)) + sympy.expand(poly * scale)
        for g, ts in other.terms.items():
            self.terms[g].extend(f"{scale:.{self.digits}g}*({t})" for t in ts)
        self.bias += scale * other.bias

    def lines(self, name: str) -> list[str]:
        groups = {g: list(ts) for g, ts in self.terms.items()}
        bias = self.bias
        for arg, poly in sorted(self.poly.items()):
            p = sympy.Poly(poly, X)
            for (deg,), c in sorted(p.terms()):
                if deg == 0:
                    bias += float(c)
                elif float(c) != 0.0:
                    mono = arg if deg == 1 else f"{arg}**{deg}"
                    groups["linear" if deg == 1 else "quadratic"].append(f"{float(c):.{self.digits}g}*{mono}")
        out = [f"{name} ="]
        for g, letter, title in GROUPS:
            if groups[g]:
                out.append(f"  {letter} ({title}, {len(groups[g])}): " + " + ".join(groups[g]).replace("+ -", "- "))
        out.append(f"  b (bias): {bias:.{self.digits}g}")
        return out


def _arg(ir: IR, li: int, i: int) -> str:
    return f"z[{ir.model.feature_names[i]}]" if li == 0 else f"h{i}"


def grouped_formula(ir: IR, digits: int = DIGITS) -> str:
    """The whole Lite as m = (grouped terms), plus the hidden nodes that must stay named (see module
    doc); numbers to ``digits`` significant digits."""
    if len(ir.layers) != 2:
        raise ValueError("the grouped formula is written for [d, hidden, out] Lites")
    hidden = [_Node(digits) for _ in range(ir.layers[0].out_dim)]
    for j, node in enumerate(hidden):
        node.bias = ir.layers[0].bias[j]
    for e in ir.layers[0].edges:
        if e.kind != "pruned":
            hidden[e.j].add(e, _arg(ir, 0, e.i), 1.0, 0)
    out = ir.layers[1]
    signs = [1.0] if ir.margin else [-1.0, 1.0] if out.out_dim == 2 else [0.0] * (out.out_dim - 1) + [1.0]
    m = _Node(digits)
    m.bias = sum(s * b for s, b in zip(signs, out.bias))
    linear = [0.0] * len(hidden)
    named = set()
    for e in out.edges:
        if e.kind == "pruned" or signs[e.j] == 0.0:
            continue
        affine = _affine(e)
        if affine is not None:  # h_i enters m linearly: its terms are substituted
            linear[e.i] += signs[e.j] * affine[0]
            m.bias += signs[e.j] * affine[1]
        else:
            m.add(e, f"h{e.i}", signs[e.j], 1)
            named.add(e.i)
    for i, scale in enumerate(linear):
        if scale != 0.0:
            m.absorb(hidden[i], scale)
    what = "m = logit_traversable - logit_not_traversable (traversable where m > 0)"
    lines = [f"TravKAN-Lite: {what}; z[f] = clamp((f - mean_f)/std_f, -{ir.normalization.clip:g}, "
             f"{ir.normalization.clip:g}); inside each input's fitted range (beyond it an edge continues along "
             "its parent's SiLU: docs/symbolic.md)", ""]
    lines += m.lines("m")
    for i in sorted(named):
        lines += [""] + hidden[i].lines(f"h{i}")
    return "\n".join(lines) + "\n"


def plot_edges(ir: IR, model_layers: list[LayerArrays], acts: list[np.ndarray], out: Path) -> list[str]:
    import matplotlib  # ~1.3 s: only the plots need it, not the report's ranking and formula

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    for li, layer in enumerate(ir.layers):
        for e in layer.edges:
            if e.kind == "pruned":
                continue
            v = acts[li][:, e.i]
            lo, hi = float(v.min()), float(v.max())
            pad = 0.1 * max(hi - lo, 1e-6)
            x = np.linspace(lo - pad, hi + pad, 400)
            learned = model_layers[li].edges_from(e.i, x)[:, e.j]  # the caller passes margin-form arrays
            fitted = edge_values(ir, li, e, x)
            inside = (x >= lo) & (x <= hi)
            fitted = fitted + np.mean(learned[inside] - fitted[inside])
            fig, ax = plt.subplots(figsize=(5, 3.2), dpi=80)
            ax2 = ax.twinx()
            ax2.hist(v, bins=40, color="0.85")
            ax2.set_yticks([])
            ax.set_zorder(ax2.get_zorder() + 1)
            ax.patch.set_visible(False)
            ax.plot(x, learned, color="C0", lw=2, label="learned spline")
            label = ("exact spline (kept)" if isinstance(e, SplineEdge) else
                     f"piecewise cubic, {len(e.coef)} pieces" if isinstance(e, PPolyEdge) else f"{e.family} fit")
            ax.plot(x, fitted, color="C3", lw=1.2, ls="--", label=label)
            src = ir.model.feature_names[e.i] if li == 0 else f"h{e.i}"
            dst = f"h{e.j}" if li < len(ir.layers) - 1 else f"logit{e.j}"
            ax.set_title(f"layer {li}: {src} -> {dst}", fontsize=9)
            ax.legend(fontsize=7, loc="best")
            fig.tight_layout()
            fname = f"edge_l{li}_i{e.i}_j{e.j}.png"
            fig.savefig(out / fname)
            plt.close(fig)
            names.append(fname)
    return names


def report_markdown(ir: IR, ranking: list[tuple[str, float]], plots: list[str]) -> str:
    rep = ir.report
    lines = ["# TravKAN-Lite explained", ""]
    if rep:
        fam = ", ".join(f"{k}: {v}" for k, v in rep.get("families", {}).items())
        lines += [f"- Families: {fam}", f"- Parameters: {rep.get('n_params', {}).get('total', '?')}",
                  f"- Operations: sympy cse {rep.get('ops', {}).get('sympy_cse', '?')}, "
                  f"casadi cse {rep.get('ops', {}).get('casadi_cse', '?')}"]
        cmp_ = rep.get("lite_vs_full", {})
        if cmp_:
            lines.append(f"- Lite vs full ({cmp_.get('split', '?')}, {cmp_.get('rows', '?')} cells): agreement "
                         f"{100 * cmp_.get('agreement', float('nan')):.2f} %")
        lines.append("")
    lines += ["## Formula", "", "```", grouped_formula(ir).rstrip(), "```", ""]
    lines += ["## Feature ranking", "", "RMS change of the logit margin when the feature's edges are held at their mean.",
              "", "| rank | feature | margin RMS change |", "|---:|---|---:|"]
    lines += [f"| {n + 1} | {name} | {score:.4g} |" for n, (name, score) in enumerate(ranking)]
    lines.append("")
    pruned = rep.get("pruned", []) if rep else []
    if pruned:
        lines += ["## Pruned edges", "", "| layer | i | j | contribution | reason |", "|---|---|---|---:|---|"]
        lines += [f"| {p['layer']} | {p['i']} | {p['j']} | {p['contribution']:.3g} | {p['reason']} |" for p in pruned]
        lines.append("")
    lines += ["## Edge plots", ""] + [f"![{p}]({p})" for p in plots] + [""]
    return "\n".join(lines)


def plot_layers(ir: IR, model_layers: list[LayerArrays]) -> list[LayerArrays]:
    """The model's layers in the manifest's output form (margin edges last in margin form)."""
    return model_layers[:-1] + [margin_layer(model_layers[-1])] if ir.margin else model_layers


def explain(ir: IR, model_layers: list[LayerArrays], X: np.ndarray, out_dir: str | Path) -> Path:
    """Write every plot and ``report.md`` into out_dir (created); returns the report path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    acts = layer_inputs(ir, X)
    plots = plot_edges(ir, plot_layers(ir, model_layers), acts, out)
    path = out / "report.md"
    write_text_atomic(path, report_markdown(ir, feature_ranking(ir, X), plots))
    return path
