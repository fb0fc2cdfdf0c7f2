"""Human-readable view of a Lite manifest: one plot per kept edge and a markdown report.

Each plot overlays the learned edge (full model, float64), the symbolic term (shifted by its
best constant, which the manifest folded into the bias) and the histogram of the edge's input
on the table. The report writes each node as the paper's equation does -- linear, polynomial,
exponential, trigonometric, rational and composite terms, then the bias -- and ranks features by
how much the Lite margin moves when a feature's edges are held at their mean.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import sympy

from ..atomic import write_text_atomic
from ..ir.bspline import bspline_basis, silu
from ..ir.manifest import IR, SplineEdge, SymbolicEdge
from ..ir.reference import forward_normalized, normalize, spline_edge
from .assemble import edge_expr
from .model_arrays import LayerArrays
from .families import FAMILIES

GROUPS = (("linear", "Linear terms"), ("polynomial", "Quadratic and cubic terms"), ("exponential", "Exponential terms"),
          ("trigonometric", "Trigonometric terms"), ("rational", "Rational terms"), ("composite", "Composite terms"),
          ("spline", "Exact spline terms (no primitive within budget)"))


def _edge_values(ir: IR, li: int, e, x: np.ndarray) -> np.ndarray:
    layer = ir.layers[li]
    if isinstance(e, SymbolicEdge):
        fam = FAMILIES[e.family]
        return fam.evaluate(x, [e.params[f"p{n}"] for n in range(len(e.params))])
    if isinstance(e, SplineEdge):
        return spline_edge(e, bspline_basis(x[:, None], np.asarray(layer.grids[e.i])[None], ir.model.k)[:, 0], silu(x))
    return np.zeros_like(x)


def layer_inputs(ir: IR, X: np.ndarray) -> list[np.ndarray]:
    z, _ = normalize(ir.normalization, X)
    acts = [z]
    for li in range(len(ir.layers) - 1):
        acts.append(forward_normalized(_prefix(ir, li + 1), acts[0])[0])
    return acts


def _prefix(ir: IR, n_layers: int) -> IR:
    return replace(ir, layers=ir.layers[:n_layers])


def feature_ranking(ir: IR, X: np.ndarray) -> list[tuple[str, float]]:
    """RMS change of the Lite margin when feature i's first-layer edges are held at their mean."""
    acts = layer_inputs(ir, X)
    z, h = acts[0], acts[1]
    rest = _tail(ir)
    base, _ = forward_normalized(rest, h)
    m0 = base[:, 1] - base[:, 0]
    scores = []
    for i, name in enumerate(ir.model.feature_names):
        dh = np.zeros_like(h)
        for e in ir.layers[0].edges:
            if e.i == i and not e.kind == "pruned":
                v = _edge_values(ir, 0, e, z[:, i])
                dh[:, e.j] += v - v.mean()
        out, _ = forward_normalized(rest, h - dh)
        scores.append((name, float(np.sqrt(np.mean((out[:, 1] - out[:, 0] - m0) ** 2)))))
    return sorted(scores, key=lambda t: (-t[1], t[0]))


def _tail(ir: IR) -> IR:
    return replace(ir, layers=ir.layers[1:])


def _term(e, ir: IR, li: int) -> str:
    name = ir.model.feature_names[e.i] if li == 0 else f"h{e.i}"
    arg = f"z[{name}]" if li == 0 else name
    if isinstance(e, SymbolicEdge):
        expr = edge_expr(e)
        expr = expr.xreplace({f: sympy.Float(f, 4) for f in expr.atoms(sympy.Float)})
        text = sympy.sstr(expr)
        return text.replace("x", arg)
    return f"spline_{li}_{e.i}_{e.j}({arg})"


def node_markdown(ir: IR, li: int, j: int) -> list[str]:
    layer = ir.layers[li]
    out_name = f"h{j}" if li < len(ir.layers) - 1 else f"logit{j}"
    lines = [f"#### {out_name}", ""]
    for group, title in GROUPS:
        terms = []
        for e in layer.edges:
            if e.j != j or e.kind == "pruned":
                continue
            g = "spline" if isinstance(e, SplineEdge) else FAMILIES[e.family].group
            if g == group:
                terms.append(_term(e, ir, li))
        if terms:
            lines.append(f"- {title}: " + " + ".join(f"`{t}`" for t in terms))
    lines.append(f"- Bias: `{layer.bias[j]:.6g}`")
    lines.append("")
    return lines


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
            learned = model_layers[li].edges_from(e.i, x)[:, e.j]
            fitted = _edge_values(ir, li, e, x)
            inside = (x >= lo) & (x <= hi)
            fitted = fitted + np.mean(learned[inside] - fitted[inside])
            fig, ax = plt.subplots(figsize=(5, 3.2), dpi=80)
            ax2 = ax.twinx()
            ax2.hist(v, bins=40, color="0.85")
            ax2.set_yticks([])
            ax.set_zorder(ax2.get_zorder() + 1)
            ax.patch.set_visible(False)
            ax.plot(x, learned, color="C0", lw=2, label="learned spline")
            label = "exact spline (kept)" if isinstance(e, SplineEdge) else f"{e.family} fit"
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
    lines = ["# TravKAN-Lite explained", "",
             "Inputs are the normalised features `z[name] = clamp((x - mean)/std, -clip, clip)`; "
             f"clip = {ir.normalization.clip:g}. Constants of every edge are folded into the bias.", ""]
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
    lines += ["## Feature ranking", "", "RMS change of the logit margin when the feature's edges are held at their mean.",
              "", "| rank | feature | margin RMS change |", "|---:|---|---:|"]
    lines += [f"| {n + 1} | {name} | {score:.4g} |" for n, (name, score) in enumerate(ranking)]
    lines += ["", "## Formula", ""]
    for li, layer in enumerate(ir.layers):
        lines += [f"### Layer {li}", ""]
        for j in range(layer.out_dim):
            lines += node_markdown(ir, li, j)
    pruned = rep.get("pruned", []) if rep else []
    if pruned:
        lines += ["## Pruned edges", "", "| layer | i | j | contribution | reason |", "|---|---|---|---:|---|"]
        lines += [f"| {p['layer']} | {p['i']} | {p['j']} | {p['contribution']:.3g} | {p['reason']} |" for p in pruned]
        lines.append("")
    lines += ["## Edge plots", ""] + [f"![{p}]({p})" for p in plots] + [""]
    return "\n".join(lines)


def explain(ir: IR, model_layers: list[LayerArrays], X: np.ndarray, out_dir: str | Path) -> Path:
    """Write every plot and ``report.md`` into out_dir (created); returns the report path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    acts = layer_inputs(ir, X)
    plots = plot_edges(ir, model_layers, acts, out)
    path = out / "report.md"
    write_text_atomic(path, report_markdown(ir, feature_ranking(ir, X), plots))
    return path
