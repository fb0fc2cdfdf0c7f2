"""Ablation: TravKAN hidden width x initial grid size (paper grid {8,16,24,30} x {8,16,24,30}).

    python train/ablations/hidden_grid.py --train tr.npz --val va.npz --test te.npz --out hidden_grid.md
    python train/ablations/hidden_grid.py ... --config train/ablations/ci.toml --hidden 4,8 --grids 4,8   # CI size

Each run uses the recipe (--config, default train/configs/travkan.toml) with `hidden` and the
first stage's grid replaced; later grid refinements are kept when finer than the initial grid.
"""

from __future__ import annotations

import argparse
import sys

from travkan_codegen.data.table import load_table
from travkan_codegen.errors import InputError
from travkan_codegen.evaluation.ablations import GRIDS, HIDDEN, hidden_grid, hidden_grid_markdown, write_rows
from travkan_codegen.model.training import PAPER_CONFIG, load_config


def _ints(text: str, arg: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise InputError(f"{arg} {text}: expected comma-separated integers") from None
    if not values or min(values) < 1:
        raise InputError(f"{arg} {text}: expected positive integers")
    return values


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", required=True)
    p.add_argument("--val", required=True)
    p.add_argument("--test", required=True)
    p.add_argument("--config", help="training recipe TOML")
    p.add_argument("--hidden", default=",".join(map(str, HIDDEN)))
    p.add_argument("--grids", default=",".join(map(str, GRIDS)))
    p.add_argument("--out", required=True, help="Markdown table")
    p.add_argument("--json", help="rows as JSON")
    args = p.parse_args(argv)
    try:
        tables = [load_table(getattr(args, a), f"--{a}") for a in ("train", "val", "test")]
        rows = hidden_grid(*tables, load_config(args.config or PAPER_CONFIG), _ints(args.hidden, "--hidden"),
                           _ints(args.grids, "--grids"), progress=lambda m: print(m, file=sys.stderr))
    except InputError as exc:
        print(f"hidden_grid: error: {exc}", file=sys.stderr)
        return 2
    write_rows(rows, hidden_grid_markdown(rows), args.out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
