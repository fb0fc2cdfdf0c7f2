"""Speed of the symbolic stage (the whole constraint search: ladders, refits, validation) on a
[29, 24, 2] TravKAN, one core, one process.

Run: ``taskset -c 0 pytest tests/bench/test_bench_symbolic.py --benchmark-only``. Target: <= 60 s on
the default model and its full training table (``default_table``: train/default/model.pt with the
tables train/make_default.sh builds under build/default-model/; skipped where they are absent);
``bench_table`` runs the same on the bench suite's simulated tables (4 scans train, 1 validation).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from travkan_codegen.symbolic.pipeline import run_search

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_TABLES = ROOT / "build" / "default-model"


def _tables(which: str, bench_data, travkan_model):
    from travkan_codegen.data.table import load_table
    from travkan_codegen.model.checkpoint import load_checkpoint

    if which == "bench_table":
        return travkan_model, bench_data[0], bench_data[1]
    paths = [ROOT / "train" / "default" / "model.pt"] + [DEFAULT_TABLES / f"sim_{s}.npz" for s in ("train", "val")]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        pytest.skip(f"default model or tables absent ({', '.join(missing)}): run train/make_default.sh")
    return load_checkpoint(paths[0]), load_table(paths[1]), load_table(paths[2])


@pytest.mark.benchmark(group="symbolic")
@pytest.mark.parametrize("which", ["bench_table", "default_table"])
def test_symbolic_search(benchmark, travkan_model, bench_data, provenance, which):
    model, train, val = _tables(which, bench_data, travkan_model)
    widths = [int(model.layers[0].coef.shape[0])] + [int(la.coef.shape[1]) for la in model.layers]
    outcome = benchmark.pedantic(run_search, args=(model, train, None, val), rounds=1, iterations=1)
    fits = [f for layer in outcome.lite.layers for f in layer.fits]
    assert len(fits) == widths[0] * widths[1] + widths[1]  # margin form: one output edge per hidden node
    benchmark.extra_info.update(provenance)
    benchmark.extra_info.update({"widths": widths, "rows": len(train), "val_rows": len(val),
                                 "params": outcome.point.params, "met": outcome.met,
                                 "front_points": len(outcome.search.points)})
