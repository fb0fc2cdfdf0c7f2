"""``travkan-codegen verify``: compile the generated C through cffi and prove parity with torch.

The parity module is imported when the verb runs: it pulls in the IR reference's scipy and the
C emitter's sympy, a second or more of start-up that ``--help`` does without.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from ..data.table import check_feature_names, load_table
from ..emit import render
from ..emit.inputs import resolve
from ..errors import InputError
from ..verify import cffi_build


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("verify", help="compile the generated C (cffi) and check parity with the torch model",
                       description="Export the spline form (and the lite form when a manifest is known) into a "
                       f"temporary directory, build it with {' '.join(cffi_build.FLAGS_PARITY)}, and compare with torch "
                       "float64/float32, the generated NumPy module and the IR's sympy expressions. Exit 1 on failure.")
    p.add_argument("--model", help="trained checkpoint (.pt); default: the packaged default model")
    p.add_argument("--lite", help="symbolic IR manifest; default: the packaged one (if present)")
    p.add_argument("--data", help="feature table (.npz) whose cells are compared (default: 2000 synthetic cells)")
    p.add_argument("--max-cells", type=int, default=5000, help="compare at most this many cells of --data")
    p.set_defaults(func=run)


def _cells(model, data: str | None, max_cells: int) -> np.ndarray:
    if data is None:
        mean = model.norm_mean.detach().double().numpy()
        std = model.norm_std.detach().double().numpy()
        return mean + std * np.random.default_rng(0).normal(0.0, 1.5, (2000, mean.size))
    table = load_table(data, arg="--data")
    check_feature_names(model.feature_names, table.feature_names, f"--data {data}")
    return table.X[:max_cells].astype(np.float64)


def run(args: argparse.Namespace) -> int:
    from ..verify import model_parity as parity

    cffi_build.require_compiler()
    if args.max_cells < 1:
        raise InputError(f"--max-cells {args.max_cells}: must be >= 1")
    src = resolve(args.model, args.lite, "both")
    X = _cells(src.model, args.data, args.max_cells)
    rows = []
    with tempfile.TemporaryDirectory(prefix="tk_verify_") as tmp:
        out = Path(tmp)
        ir = src.spline_ir()
        for fname, text in render(ir, "c", "travkan_spline").items():
            (out / fname).write_text(text)
        cm = parity.build_c_model(out / "travkan_spline.c", out / "travkan_spline.h", "travkan_spline", selftest=True)
        rows += parity.spline_parity(src.model, cm, ir, X)
        failures, _ = cm.selftest()
        rows.append(parity.ParityRow("spline C self-test (embedded goldens)", 8, failures, 0, "failures"))
        abi = parity.load_c_abi(out / "travkan_spline.c", out / "travkan_spline.h", "travkan_spline")
        same = float(np.max(np.abs(abi(X.astype(np.float32)) - cm(X.astype(np.float32))))) if len(X) else 0.0
        rows.append(parity.ParityRow("ABI dlopen of the shipped .c vs API build (f32)", len(X), same, 0.0, "abs"))
        foreign = [s for s in cffi_build.exported_symbols(abi.path) if not s.startswith("travkan_spline_")]
        rows.append(parity.ParityRow("exported symbols without the NAME_ prefix", 1, len(foreign), 0, "symbols"))
        if src.lite is not None:
            for fname, text in render(src.lite, "c", "travkan_lite").items():
                (out / fname).write_text(text)
            lm = parity.build_c_model(out / "travkan_lite.c", out / "travkan_lite.h", "travkan_lite")
            lite_numpy = parity.load_numpy_source(render(src.lite, "numpy", "travkan_lite")["travkan_lite.py"], "travkan_lite")
            rows += parity.lite_parity(lm, src.lite, lite_numpy, X)
    print(parity.format_table(rows))
    bad = [r for r in rows if not r.ok]
    print(f"verify: {'FAIL' if bad else 'PASS'} ({len(rows) - len(bad)}/{len(rows)} checks)")
    return 1 if bad else 0
