"""``travkan-codegen verify``: compile the generated C through cffi and prove parity with torch.

The parity module is imported when the verb runs: it pulls in the IR reference's scipy and the
C emitter's sympy, a second or more of start-up that ``--help`` does without.
"""

from __future__ import annotations

import argparse

from .. import api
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


def run(args: argparse.Namespace) -> int:
    report = api.verify(args.model, args.lite, args.data, args.max_cells)
    print(report.table())
    print(f"verify: {'FAIL' if not report.ok else 'PASS'} ({len(report.rows) - len(report.failures)}/{len(report.rows)} "
          "checks)")
    return 0 if report.ok else 1
