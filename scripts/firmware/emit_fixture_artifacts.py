#!/usr/bin/env python3
"""Emit C artifacts from the IR test fixtures at the default model's widths, for firmware figures.

    .venv/bin/python scripts/firmware/emit_fixture_artifacts.py OUT_DIR [--widths 29,24,2] [--grid 8]

Writes fixture_spline.{c,h} (every edge a spline, no pruning) and fixture_lite.{c,h} (mostly symbolic
edges, a few spline fallbacks and pruned edges) from tests/irfixtures.py. Random weights: the sizes
and stack depths are those of a [d, 24, 2] KAN, not of the trained default model in generated/.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--widths", default="29,24,2", help="layer widths, comma-separated")
    ap.add_argument("--grid", type=int, default=8, help="spline grid size G")
    args = ap.parse_args(argv)
    sys.path[:0] = [str(REPO), str(REPO / "tests")]
    from irfixtures import lite_ir, spline_ir

    from travkan_codegen.atomic import write_text_atomic
    from travkan_codegen.emit.c import emit_c

    widths = tuple(int(w) for w in args.widths.split(","))
    irs = {"fixture_spline": spline_ir(widths=widths, G=args.grid, mask_frac=0.0),
           "fixture_lite": lite_ir(widths=widths, G=args.grid)}
    for name, ir in irs.items():
        for fname, text in emit_c(ir, name).items():
            write_text_atomic(args.out / fname, text)
    print(f"emitted {', '.join(sorted(irs))} into {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
