"""Context builder for the NumPy target: templates/model.py.j2 -> NAME.py (imports only numpy).

Spline layers use the efficient-kan layout: basis [B, n_sp*(G+k)] @ W [n_sp*(G+k), out];
piecewise-cubic edges are evaluated together on padded tables (breakpoints padded with +inf, so a
shorter edge never passes them); symbolic edges are the same cse'd sympy expressions as the C
target, printed for NumPy. The basis and silu helpers are emitted only when a spline edge exists.
"""

from __future__ import annotations

import numpy as np

from .. import __version__
from ..ir.manifest import DEFAULT_OOD, IR
from ..ir.reference import domain_bounds, ppoly_tables
from . import literals
from .env import check_c_identifier, render
from .plan import PPolyBlock, input_symbol, plan
from .printers import KanNumPyPrinter


def _lits(values) -> list[str]:
    return [literals.py_float(v) for v in np.asarray(values, dtype=np.float64).ravel()]


def _ppoly_context(q: PPolyBlock) -> dict:
    """The padded tables of ``ir.reference.ppoly_tables`` as literals."""
    edges = [(q.breaks[q.first[e]:q.first[e] + q.pieces[e] + 1], q.coef[q.first[e] - e:q.first[e] - e + q.pieces[e]])
             for e in range(q.n_edges)]
    t = ppoly_tables(edges)
    return {"n_edges": q.n_edges, "width": t.start.shape[1], "n_inner": t.inner.shape[1], "degree": q.coef.shape[1] - 1,
            "inputs": list(q.inputs), "outputs": list(q.outputs), "lo": _lits(t.lo), "hi": _lits(t.hi),
            "inner": [literals.py_float(v) if np.isfinite(v) else "np.inf" for v in t.inner.ravel()],
            "start": _lits(t.start), "coef": _lits(t.coef)}


def emit_numpy(ir: IR, name: str, ood: str = DEFAULT_OOD) -> dict[str, str]:
    check_c_identifier(name)
    layers = []
    for lp in plan(ir):
        ctx = {"index": lp.index, "in_dim": lp.in_dim, "out_dim": lp.out_dim, "has_bias": lp.has_bias,
               "bias": _lits(lp.bias), "spline": None, "symbolic": None, "bounds": None,
               "ppoly": None if lp.ppoly is None else _ppoly_context(lp.ppoly)}
        s = lp.spline
        if s is not None:
            k, n_coef = s.k, s.n_knots - s.k - 1
            w = s.coef[:, k:k + n_coef, :].reshape(s.n_sp * n_coef, lp.out_dim)
            grids = s.knots[:, k:k + s.n_knots]
            ctx["spline"] = {"n_sp": s.n_sp, "n_knots": s.n_knots, "n_coef": n_coef, "inputs": list(s.inputs),
                             "identity": s.identity and s.n_sp == lp.in_dim, "grid": _lits(grids), "w": _lits(w), "sb": _lits(s.scale_base)}
        b = lp.bounds
        if b is not None:
            tails = np.zeros((len(b.inputs), lp.out_dim))  # dense [input, node]: one matrix product
            for a in range(len(b.inputs)):
                tails[a, list(b.nodes[b.first[a]:b.first[a + 1]])] = b.tails[b.first[a]:b.first[a + 1]]
            ctx["bounds"] = {"n_inputs": len(b.inputs), "inputs": list(b.inputs), "lo": _lits(b.lo), "hi": _lits(b.hi),
                             "tails": _lits(tails) if b.has_tails else []}
        y = lp.symbolic
        if y is not None:
            names = {input_symbol(i).name: f"v[:, {i}]" for i in range(lp.in_dim)}
            names.update({t: t for t, _ in y.temps})
            pr = KanNumPyPrinter(names)
            ctx["symbolic"] = {"temps": [(t, pr.doprint(e)) for t, e in y.temps],
                               "outputs": [(j, pr.doprint(e)) for j, e in y.outputs]}
        layers.append(ctx)
    text = render("model.py.j2", name=name, version=__version__, form=ir.form, model_sha256=ir.model.sha256,
                  ir_sha256=ir.sha256(), n_in=ir.n_in, n_out=ir.n_out, k=ir.model.k, widths=list(ir.model.widths),
                  feature_names=list(ir.model.feature_names), mean=_lits(ir.normalization.mean),
                  inv_std=_lits(ir.normalization.inv_std),
                  clip=literals.py_float(ir.normalization.clip), threshold=literals.py_float(ir.threshold),
                  layers=layers, margin=ir.margin, uses_spline=any(L["spline"] for L in layers),
                  uses_silu=any(L["spline"] or (L.get("bounds") or {}).get("tails") for L in layers),
                  ood=ood, ood_margin=literals.py_float(ir.domain.margin if ir.domain is not None else 0.0),
                  domain=None if ir.domain is None else dict(zip(("lo", "hi"), map(_lits, domain_bounds(ir.domain)))))
    return {f"{name}.py": text}
