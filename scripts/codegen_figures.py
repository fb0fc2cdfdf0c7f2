"""Regenerate the parity figures of docs/codegen.md on untrained-but-adaptive KANs (no data needed).

    .venv/bin/python scripts/codegen_figures.py

1. `travkan-codegen verify` on a [29, 24, 2], G=48, k=3 TravKAN (grids adapted to random cells,
   random coefficients) plus a lite manifest fixture of the same widths;
2. the float32 ULP spread over five models (the measurement behind parity.F32_ULP_BOUND).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from irfixtures import lite_ir  # noqa: E402

from travkan_codegen.cli import main  # noqa: E402
from travkan_codegen.emit import render  # noqa: E402
from travkan_codegen.ir import reference  # noqa: E402
from travkan_codegen.ir.lowering import ir_from_model  # noqa: E402
from travkan_codegen.model.checkpoint import model_sha256, save_checkpoint  # noqa: E402
from travkan_codegen.model.kan import TravKAN  # noqa: E402
from travkan_codegen.verify import model_parity as parity  # noqa: E402


def make_kan(d: int, hidden: int, G: int, seed: int) -> TravKAN:
    torch.manual_seed(seed)
    m = TravKAN([f"f{i}" for i in range(d)], hidden=hidden, grid_size=G, k=3, seed=seed)
    X = torch.randn(4000, d) * 2 + 1
    m.set_normalization(X)
    m.update_grids(X)
    with torch.no_grad():
        for layer in m.layers:
            layer.coef.normal_(0, 0.3)
    return m.eval()


def ulp_spread() -> None:
    print("\nfloat32: C vs torch, ULP at max(|y|, 1); cells = mean + 1.5 std N(0,1), knots = every knot +-1 ulp")
    worst = 0.0
    for seed, (d, h, G) in enumerate([(29, 24, 48), (29, 24, 48), (36, 24, 48), (10, 24, 8), (29, 24, 24)]):
        m = make_kan(d, h, G, seed)
        ir = ir_from_model(m)
        out = Path(tempfile.mkdtemp())
        name = f"fig_u{seed}"
        for fname, text in render(ir, "c", name).items():
            (out / fname).write_text(text)
        cm = parity.load_c_abi(out / f"{name}.c", out / f"{name}.h", name)
        mean, std = m.norm_mean.double().numpy(), m.norm_std.double().numpy()
        X = (mean + std * np.random.default_rng(seed).normal(0, 1.5, (3000, d))).astype(np.float32)
        t32, t64 = parity.torch_logits(m, X, "f32"), parity.torch_logits(m, X.astype(np.float64), "f64")
        c32 = cm(X)
        z0, _ = reference.normalize(ir.normalization, X[:1].astype(np.float64))
        Z = parity.knot_probe_rows(ir, z0[0]).astype(np.float32)
        u = parity.ulp_err(c32, t32)
        uk = parity.ulp_err(cm.f32_prenormalized(Z)[0], parity.torch_logits(m, Z, "f32", normalized=True))
        ratio = np.abs(c32 - t64).max() / np.abs(t32 - t64).max()
        worst = max(worst, u, uk)
        print(f"  [{d},{h},2] G={G}: cells {u:6.1f} ulp, knots {uk:6.1f} ulp, |C32-T64|/|T32-T64| {ratio:.2f}, "
              f"argmax mismatches {parity.argmax_mismatches(c32, t32)}")
    print(f"  worst {worst:.1f} ulp (bound {parity.F32_ULP_BOUND:g})")


def main_figures() -> int:
    tmp = Path(tempfile.mkdtemp())
    m = make_kan(29, 24, 48, 0)
    save_checkpoint(m, tmp / "model.pt")
    lite_ir((29, 24, 2), G=48, n_spline=3, seed=3, sha=model_sha256(m)).save(tmp / "lite.json")
    print("$ travkan-codegen verify --model model.pt --lite lite.json   ([29,24,2], G=48)")
    rc = main(["verify", "--model", str(tmp / "model.pt"), "--lite", str(tmp / "lite.json")])
    ulp_spread()
    return rc


if __name__ == "__main__":
    sys.exit(main_figures())
