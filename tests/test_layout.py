"""The package's shape: few loose modules beside the entry points (import cycles: test_import_graph.py)."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "travkan_codegen"
TOP_LEVEL = {"__init__", "__main__", "cli", "errors", "atomic"}  # the entry points and shared plumbing
MAX_LOOSE = 2


def test_at_most_two_loose_top_level_modules():
    loose = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem not in TOP_LEVEL)
    assert len(loose) <= MAX_LOOSE, f"loose modules beside {sorted(TOP_LEVEL)}: {loose}; move them into a stage"
