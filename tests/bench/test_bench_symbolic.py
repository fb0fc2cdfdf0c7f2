"""Symbolic extraction speed on a [29, 24, 2] TravKAN (744 edges), one core, one process.

Run: ``taskset -c 0 pytest tests/bench/test_bench_symbolic.py --benchmark-only``. Target: the
whole extraction (per-edge fits + global refit) <= 60 s. The model is the packaged default when
present, else the bench suite's briefly trained [29, 24, 2] (see conftest.travkan_model).
"""

from __future__ import annotations

import pytest

from travkan_codegen.symbolic.pipeline import DEFAULT_BUDGET, extract


@pytest.mark.benchmark(group="symbolic")
@pytest.mark.parametrize("stage", ["per_edge", "per_edge_and_refit"])
def test_symbolic_extraction_744_edges(benchmark, travkan_model, bench_data, provenance, stage):
    train = bench_data[0]
    widths = [int(travkan_model.layers[0].coef.shape[0])] + [int(la.coef.shape[1]) for la in travkan_model.layers]
    n_edges = sum(a * b for a, b in zip(widths, widths[1:]))
    lite = benchmark.pedantic(extract, args=(travkan_model, train, "--data", DEFAULT_BUDGET, 1),
                              kwargs={"refit_global": stage != "per_edge"}, rounds=1, iterations=1)
    fits = [f for layer in lite.layers for f in layer.fits]
    assert len(fits) == n_edges
    counts: dict[str, int] = {}
    for f in fits:
        counts[f.family if f.status == "symbolic" else f.status] = counts.get(f.family if f.status == "symbolic" else f.status, 0) + 1
    benchmark.extra_info.update(provenance)
    benchmark.extra_info.update({"widths": widths, "edges": n_edges, "rows": len(train), "budget": DEFAULT_BUDGET,
                                 "families": dict(sorted(counts.items()))})
