#!/usr/bin/env python3
"""The README's grouped-formula block: `travkan-codegen explain` of a Lite manifest.

`train/make_default.sh` rewrites the block from `train/default/lite.json` after every rebuild, so the
README shows the default model's formula.

    python scripts/readme_formula.py [--lite PATH]            # print the block
    python scripts/readme_formula.py --write [--lite PATH]    # replace the block between the markers
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from travkan_codegen.atomic import write_text_atomic  # noqa: E402
from travkan_codegen.ir.manifest import IR  # noqa: E402
from travkan_codegen.symbolic.explain import grouped_formula  # noqa: E402

README = REPO / "README.md"
DEFAULT_LITE = "train/default/lite.json"
BEGIN, END = "<!-- default formula: begin -->", "<!-- default formula: end -->"


def block(lite: str) -> str:
    """The markers around the formula of ``lite`` (a path relative to the repository), as text."""
    ir = IR.from_json(REPO / lite, "--lite")
    head = f"`travkan-codegen explain --lite {lite}` ({ir.report['n_params']['total']} parameters):"
    return f"{BEGIN}\n{head}\n\n```\n{grouped_formula(ir)}```\n{END}\n"


def replaced(text: str, new_block: str) -> str:
    """``text`` with its block (markers included, and the newline after the end marker) replaced."""
    start, end = text.index(BEGIN), text.index(END) + len(END) + 1
    return text[:start] + new_block + text[end:]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lite", default=DEFAULT_LITE, help="manifest, relative to the repository root")
    p.add_argument("--write", action="store_true", help="replace the block in README.md")
    args = p.parse_args()
    new_block = block(args.lite)
    if args.write:
        write_text_atomic(README, replaced(README.read_text(), new_block))
    else:
        sys.stdout.write(new_block)


if __name__ == "__main__":
    main()
