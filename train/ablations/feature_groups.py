"""Ablation: TravKAN on feature groups geom (d=22) / geom+remission (29) / full (36).

    python train/ablations/feature_groups.py --train tr.npz --val va.npz --test te.npz --out groups.md

The tables should hold the "full" set (an os128 / EastPark-style scan with reflectivity); every
group is a column slice of them (features.FEATURE_SETS), so all groups see the same cells. A
group the tables cannot provide gets a row saying so.
"""

from __future__ import annotations

import argparse
import sys

from travkan_codegen.data.table import load_table
from travkan_codegen.errors import InputError
from travkan_codegen.evaluation.ablations import GROUPS, feature_groups, feature_groups_markdown, write_rows
from travkan_codegen.model.training import PAPER_CONFIG, load_config


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", required=True)
    p.add_argument("--val", required=True)
    p.add_argument("--test", required=True)
    p.add_argument("--config", help="training recipe TOML")
    p.add_argument("--groups", default=",".join(GROUPS))
    p.add_argument("--out", required=True, help="Markdown table")
    p.add_argument("--json", help="rows as JSON")
    args = p.parse_args(argv)
    groups = [g for g in args.groups.split(",") if g]
    try:
        unknown = [g for g in groups if g not in GROUPS]
        if unknown:
            raise InputError(f"--groups: unknown group {unknown[0]!r} (choose {', '.join(GROUPS)})")
        tables = [load_table(getattr(args, a), f"--{a}") for a in ("train", "val", "test")]
        rows = feature_groups(*tables, load_config(args.config or PAPER_CONFIG), groups,
                              progress=lambda m: print(m, file=sys.stderr))
    except InputError as exc:
        print(f"feature_groups: error: {exc}", file=sys.stderr)
        return 2
    write_rows(rows, feature_groups_markdown(rows), args.out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
