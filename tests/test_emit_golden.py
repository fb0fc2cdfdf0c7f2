"""Golden text: tiny committed IRs must render to the committed .c/.h/.py byte for byte.

A template or emitter change that alters generated text shows up here as a diff to review.
After an intended change, regenerate with:  TRAVKAN_UPDATE_GOLDEN=1 pytest tests/test_emit_golden.py
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from travkan_codegen.emit import render
from travkan_codegen.ir.manifest import IR

GOLDEN = Path(__file__).resolve().parent / "golden"
# tiny_lite.json is a format-1 manifest (it must keep loading); tiny_margin.json is format 2 (margin
# output, piecewise cubics, no grids), written by irfixtures.lite_ir(widths=(3, 3, 2), G=4, seed=2,
# margin=True, ppoly=0.5, n_spline=0).save(...)
CASES = [("tiny_spline.json", "tk_gold_spline", "c"), ("tiny_lite.json", "tk_gold_lite", "c"),
         ("tiny_lite.json", "tk_gold_lite", "numpy"), ("tiny_margin.json", "tk_gold_margin", "c"),
         ("tiny_margin.json", "tk_gold_margin", "numpy")]


@pytest.mark.parametrize("ir_file, name, target", CASES)
def test_golden_text(ir_file, name, target):
    files = render(IR.from_json(GOLDEN / ir_file), target, name, selftest_vectors=4)
    for fname, text in sorted(files.items()):
        path = GOLDEN / fname
        if os.environ.get("TRAVKAN_UPDATE_GOLDEN") == "1":
            path.write_text(text)
        assert path.is_file(), f"{path} missing (TRAVKAN_UPDATE_GOLDEN=1 to create)"
        assert path.read_text() == text, f"{fname} differs from the golden text; review, then regenerate"
