"""An experiment docs/symbolic.md reports ("Measured and not adopted"): the symbolic stage with its
joint refit also fitted on the fit rows pushed past the model's domain (symbolic/probes.py), the
parent's margin as their target, at WEIGHT times the fit rows' total weight; then the Lite against
its parent on the shifted tables of scripts/safety_figures.py.

    .venv/bin/python scripts/refit_on_probes.py 0.3 build/refit-probes.json
    .venv/bin/python scripts/safety_figures.py policies --lite build/refit-probes.json --margins 0.25
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from travkan_codegen.data.table import load_table  # noqa: E402
from travkan_codegen.ir.lowering import extrapolation  # noqa: E402
from travkan_codegen.model.checkpoint import load_checkpoint  # noqa: E402
from travkan_codegen.symbolic import pipeline, refit, search  # noqa: E402
from travkan_codegen.symbolic.model_arrays import margin_layer, model_arrays  # noqa: E402
from travkan_codegen.symbolic.probes import pushed  # noqa: E402
from travkan_codegen.symbolic.sensitivity import row_weights  # noqa: E402


def main() -> int:
    weight, out = float(sys.argv[1]), sys.argv[2]
    model = load_checkpoint(REPO / "train" / "default" / "model.pt")
    tables = {k: load_table(REPO / "build" / "default-model" / f"sim_{k}.npz") for k in ("train", "val", "test")}
    layers, norm = model_arrays(model)
    l0, l1 = layers[0], margin_layer(layers[1])
    domain = extrapolation(model).domain
    plain = refit.refit

    def on_probes_too(lite, z, target, rho, *args, **kwargs):
        zp = pushed(z, domain, norm.clip)
        tp = l1.forward(l0.forward(zp))[:, 0]
        rp = row_weights(tp)
        rp *= weight * rho.sum() / rp.sum()
        return plain(lite, np.concatenate([z, zp]), np.concatenate([target, tp]), np.concatenate([rho, rp]),
                     *args, **kwargs)

    search.refit = on_probes_too  # the search's only refit call site
    ir, outcome = pipeline.run_pipeline(model, tables["train"], pipeline.SymbolicOptions(jobs=2), tables["val"],
                                        tables["test"])
    ir.save(out)
    p = outcome.point
    print(f"{p.params} parameters, threshold {p.threshold:+.4g}{' (raised)' if p.threshold_raised else ''}, "
          f"probe cells Lite-go-parent-stop {p.unsafe:.2f} %, test {ir.report['lite_vs_full']['lite_go_full_stop_percent']:.2f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
