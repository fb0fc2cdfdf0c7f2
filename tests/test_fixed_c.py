"""The fixed C under templates/ (runtime/, features/): each file compiles on its own, strict, with gcc
and clang in both precisions; every fragment is used; placeholders expand as contract.h says."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from irfixtures import spline_ir

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.emit import render
from travkan_codegen.emit.env import FIXED_BODY_MARK, expand, fixed_c
from travkan_codegen.emit.features import known_features, render_features
from travkan_codegen.verify.cffi_build import WARN_FLAGS

TEMPLATES = Path(__file__).resolve().parents[1] / "templates"
FIXED = sorted(p for d in ("runtime", "features") for p in (TEMPLATES / d).iterdir() if p.suffix in (".c", ".h"))
LINT_ONLY = {"runtime/contract.h", "features/contract.h", "features/formulas.h"}  # never copied verbatim


def rel(p: Path) -> str:
    return p.relative_to(TEMPLATES).as_posix()


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("path", FIXED, ids=rel)
def test_fixed_file_compiles_alone_strict(tmp_path, cc, path):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    for precision in ([], ["-DLINT_F64"]):
        cmd = [cc, "-std=c99", "-O2", *WARN_FLAGS, *precision, "-x", "c", "-c", str(path), "-o", str(tmp_path / "o.o")]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, f"{' '.join(cmd)}\n{res.stderr}"


def test_every_fragment_is_included_and_lint_files_are_not():
    used = set()
    for template in TEMPLATES.rglob("*.j2"):
        used |= set(re.findall(r'fixed_c\("([^"]+)"', template.read_text()))
    fragments = {rel(p) for p in FIXED if FIXED_BODY_MARK in p.read_text()}
    assert used == fragments
    assert {rel(p) for p in FIXED} - fragments == LINT_ONLY


def test_placeholders_expand_by_identifier():
    text = "tk_a_fp(TK_N, tk) fp_real REAL_ONE x_fp tk_fp_batch fpx_fp_y atk_b"
    out = expand(text, "t", "my_fp", {"@fp": "f32", "fp_real": "float", "REAL_ONE": "1.0f"})
    assert out == "my_fp_a_f32(MY_FP_N, my_fp) float 1.0f x_f32 my_fp_f32_batch fpx_f32_y atk_b"
    with pytest.raises(KeyError, match="GEN_NOPE"):
        expand("x = GEN_NOPE;", "t", "tk")
    with pytest.raises(KeyError, match="needs a precision"):
        expand("tk_cell_fp", "t", "tk")
    assert "travkan_silu_f64" in fixed_c("runtime/silu.c", "travkan", {"@fp": "f64", "fp_real": "double",
                                                                        "fp_exp": "exp", "REAL_ONE": "1.0"})


def test_a_name_containing_fp_keeps_its_own_letters():
    c = render(spline_ir(), "c", "my_fp")["my_fp.c"]
    assert "my_fp_cell_f32(" in c and "int my_fp_f64_batch(" in c and "my_f32" not in c and "my_f64" not in c
    h = render_features("nn_fp", PolarGrid(), "geom")["nn_fp_features.c"]
    assert "int nn_fp_features_classify_scan(" in h and "nn_fp_feat_bin_f64(" in h and "nn_f32" not in h


def test_formulas_cover_every_feature_column():
    columns = {n for fs in F.FEATURE_SETS for eigen in F.EIGEN_CONVENTIONS for n in F.feature_names(fs, eigen)}
    assert columns <= known_features()
    assert known_features() - columns == set(), "a formula no feature set uses"
