#!/usr/bin/env python3
"""The module table of docs/architecture.md, from the package tree.

One row per module of travkan_codegen/, in pipeline order of its stage (its subpackage), with the
first sentence of its docstring. tests/test_layout.py checks that every module is listed there
under its stage.

    python scripts/module_table.py            # print it
    python scripts/module_table.py --write    # replace the table between the markers in the doc
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "travkan_codegen"
DOC = REPO / "docs" / "architecture.md"
# pipeline order; "(top)" is the package's own folder: entry points and shared plumbing
STAGES = ("data", "sim", "model", "symbolic", "ir", "quant", "emit", "verify", "evaluation", "maps", "api", "commands",
          "(top)")
BEGIN, END = "<!-- module table: begin -->", "<!-- module table: end -->"


def stage_of(path: Path) -> str:
    """The stage a module belongs to: its first folder under the package."""
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else "(top)"


def first_sentence(doc: str, width: int = 110) -> str:
    """The docstring's first sentence on one line, cut at a word before ``width`` characters."""
    para = " ".join(doc.strip().split("\n\n")[0].split())
    end = para.find(". ")
    sentence = para if end < 0 else para[: end + 1]
    return sentence if len(sentence) <= width else sentence[: sentence.rfind(" ", 0, width)] + " …"


def modules() -> list[tuple[str, str, str]]:
    """(stage, path relative to the package, first docstring line) for every module, pipeline order."""
    rows = []
    for path in PACKAGE.rglob("*.py"):
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        rows.append((stage_of(path), path.relative_to(PACKAGE).as_posix(), first_sentence(doc)))
    order = {s: i for i, s in enumerate(STAGES)}
    return sorted(rows, key=lambda r: (order.get(r[0], len(order)), r[1]))


def table() -> str:
    lines = [BEGIN, "| stage | module | what it holds |", "|---|---|---|"]
    lines += [f"| {stage} | `{path}` | {doc.replace('|', '/')} |" for stage, path, doc in modules()]
    return "\n".join(lines + [END]) + "\n"


def write_doc() -> None:
    text = DOC.read_text()
    start, end = text.index(BEGIN), text.index(END) + len(END) + 1
    DOC.write_text(text[:start] + table() + text[end:])


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        write_doc()
    else:
        sys.stdout.write(table())
