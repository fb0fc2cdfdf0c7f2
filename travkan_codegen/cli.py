"""Command-line entry point ``travkan-codegen``: one sub-command per module in ``commands``."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Sequence

from . import __version__, commands
from .commands import Parser, flag_spelling
from .errors import InputError, one_line, spelled


def build_parser() -> argparse.ArgumentParser:
    """Collect every verb module in ``travkan_codegen.commands`` (sorted, so --help is stable)."""
    parser = Parser(
        prog="travkan-codegen",
        description="TravKAN LiDAR traversability: simulate, extract features, train, "
        "fit symbolic forms, export C/NumPy, verify parity, benchmark.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one verb; user errors become one line on stderr and exit code 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with spelled(flag_spelling(parser, args.command)):  # the verbs' messages name their flags
            return int(args.func(args) or 0)
    except InputError as exc:
        print(f"travkan-codegen: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("travkan-codegen: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
