"""Per-frame CPU time of every model on the same 1,100 cells, one thread (group "per-frame").

``taskset -c 0 pytest --benchmark-only tests/bench -k per_frame --benchmark-json=bench.json``;
``travkan-codegen report --bench-json bench.json`` turns the JSON into the complexity table.
The C models (ours and the embedded peers, tl2cgen_xgboost and emlearn_mlp, which skip without the
optional ``peers`` extra) are timed inside one batch call over the frame, never per-cell FFI calls.
"""

from __future__ import annotations

import numpy as np
import pytest

from travkan_codegen.evaluation.runners import FRAME_CELLS, LABELS

# every row of the complexity table but the report's own (the paper-protocol Lite, the early-stopped
# XGBoost's predict): the suite benchmarks the packaged model and 3000 x 6 XGBoost beside the C peers
MODELS = [m for m in LABELS if m not in ("lite_paper_c", "xgboost_es")]


@pytest.mark.benchmark(group="per-frame", disable_gc=True, warmup=True)
@pytest.mark.parametrize("model", MODELS)
def test_per_frame(benchmark, runners, provenance, model):
    runner = runners.get(model)
    benchmark.extra_info.update(provenance)
    benchmark.extra_info.update(runner.extra)
    benchmark.extra_info.update({"model": model, "label": runner.label, "params": runner.n_params,
                                 "size_bytes": runner.size_bytes})
    out = benchmark(runner.fn)
    out = np.asarray(out.detach() if hasattr(out, "detach") else out)
    assert out.shape[0] == FRAME_CELLS and np.isfinite(out).all()
