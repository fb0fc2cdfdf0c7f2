"""The fixed C under templates/ (runtime/, features/): each file compiles on its own, strict, with gcc
and clang in both precisions; every fragment is used; placeholders expand as contract.h says; and no
Python source holds C in a string."""

from __future__ import annotations

import io
import re
import shutil
import subprocess
import tokenize
from pathlib import Path

import pytest

from irfixtures import spline_ir

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.emit import render
from travkan_codegen.emit.env import FIXED_BODY_MARK, expand, fixed_c
from travkan_codegen.emit.features import known_features, render_features
from travkan_codegen.verify.cffi_build import WARN_FLAGS

REPO = Path(__file__).resolve().parents[1]
TEMPLATES = REPO / "templates"
FIXED = sorted(p for d in ("runtime", "features") for p in (TEMPLATES / d).rglob("*") if p.suffix in (".c", ".h"))
LINT_ONLY = {"runtime/contract.h", "runtime/contract_q.h", "features/contract.h", "features/formulas.h"}  # never copied verbatim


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
    assert "my_fp_block_f32(" in c and "int my_fp_f64_batch(" in c and "my_f32" not in c and "my_f64" not in c
    h = render_features("nn_fp", PolarGrid(), "geom")["nn_fp_features.c"]
    assert "int nn_fp_features_classify_scan(" in h and "nn_fp_feat_bin_f64(" in h and "nn_f32" not in h


def test_formulas_cover_every_feature_column():
    columns = {n for fs in F.FEATURE_SETS for eigen in F.EIGEN_CONVENTIONS for n in F.feature_names(fs, eigen)}
    assert columns <= known_features()
    assert known_features() - columns == set(), "a formula no feature set uses"


# A preprocessor line, a main, a C prototype or definition, or a return statement.
C_CODE = re.compile(r"(^|\n)\s*#\s*(include|define|if|ifdef|ifndef|endif|error|pragma)\b|\bint\s+main\s*\("
                    r"|\b(void|int|float|double|size_t|char|uint32_t|uint64_t)\s*\**\s*\w+\s*\([^()]*\)\s*[;{]"
                    r"|\breturn\s[^;\n]*;")
REGEX_ESCAPE = re.compile(r"\\[sdwSDW(]")  # a raw string with these is a pattern that reads C, not C


def c_in_strings(source: str) -> list[tuple[int, str]]:
    """(line, text) of the string literals in Python source that hold C."""
    kinds = {tokenize.STRING, getattr(tokenize, "FSTRING_MIDDLE", tokenize.STRING)}
    found = []
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in kinds:
            continue
        m = re.match(r"([A-Za-z]*)(\"\"\"|\'\'\'|\"|\')", tok.string)
        prefix, body = (m.group(1), tok.string[m.end():]) if m else ("", tok.string)
        if "r" in prefix.lower() and REGEX_ESCAPE.search(body):
            continue
        if C_CODE.search(body.replace("\\n", "\n")):
            found.append((tok.start[0], body[:60]))
    return found


def test_the_detector_finds_c_in_strings():
    c_files = REPO / "tests" / "c"
    assert c_in_strings("DRIVER = r\"\"\"\n" + (c_files / "empty_main.c").read_text() + "\"\"\"\n")
    assert c_in_strings("wrapper = " + repr((c_files / "prenormalized_batch.c").read_text()) + "\n")
    assert c_in_strings("line = " + repr((c_files / "wide.h").read_text().splitlines()[1]) + "\n")
    assert not c_in_strings('pat = r"#define\\s+(\\w+)_N_IN\\s+(\\d+)"\nmsg = f"edge ({i}->{j}) {why}"\n')


def test_no_python_source_holds_c_in_a_string():
    sources = [p for d in ("travkan_codegen", "tests", "scripts", "train", "examples") for p in (REPO / d).rglob("*.py")]
    hits = [f"{p.relative_to(REPO)}:{line}: {text!r}" for p in sources for line, text in c_in_strings(p.read_text())]
    assert not hits, "C belongs in .c/.h files (templates/, tests/c/, scripts/firmware/probes/):\n" + "\n".join(hits)
