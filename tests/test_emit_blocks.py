"""The generated C runs cells in blocks of NAME_BLOCK (8 for a formula that fits the M4F stack, 4 with
spline edges): a batch equals one single-cell call per row, bit for bit, whatever the row's place in
its block (full or partial, beside NaN, Inf and clipped rows), and the flags are the rows' own."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from irfixtures import lite_ir, spline_ir

from travkan_codegen.emit import render
from travkan_codegen.emit.c import M4F_STACK, block_size
from travkan_codegen.emit.env import FLAGS_PARITY
from travkan_codegen.emit.plan import plan
from travkan_codegen.ir import reference
from travkan_codegen.verify import model_parity as parity

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

CASES = {"tk_blk_formula": (lambda: lite_ir(seed=9, widths=(4, 6, 2), n_spline=0), 8),
         "tk_blk_margin": (lambda: lite_ir(seed=4, margin=True, ppoly=0.4, n_spline=0), 8),
         "tk_blk_spline": (lambda: spline_ir(seed=3, widths=(9, 7, 2)), 4)}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request, tmp_path_factory):
    make, block = CASES[request.param]
    ir = make()
    files = render(ir, "c", request.param)
    assert re.search(rf"{request.param.upper()}_BLOCK {block}u\n", files[f"{request.param}.c"])  # the macro
    tmp = tmp_path_factory.mktemp(request.param)
    for fname, text in files.items():
        (tmp / fname).write_text(text)
    return ir, block, parity.build_c_model(tmp / f"{request.param}.c", tmp / f"{request.param}.h", request.param)


def hostile_rows(ir, n: int, seed: int = 0) -> np.ndarray:
    """Mostly in-range rows; some with a NaN, +-Inf or a far value, in every position of a block."""
    mean, std = np.asarray(ir.normalization.mean), np.asarray(ir.normalization.std)
    rng = np.random.default_rng(seed)
    X = mean + std * rng.normal(0, 1.5, (n, ir.n_in))
    for r, value in zip(rng.choice(n, size=n // 3, replace=False), [np.nan, np.inf, -np.inf, 1e6, -1e6] * n):
        X[r, rng.integers(ir.n_in)] = value
    return X


@pytest.mark.parametrize("precision", ["f32", "f64"])
def test_batch_is_one_single_cell_call_per_row(case, precision):
    ir, block, cm = case
    X = hostile_rows(ir, 5 * block + 3)
    rows_y, rows_flags = getattr(cm, f"{precision}_rows")(X)
    for n in (1, block - 1, block, block + 1, len(X)):  # partial, exact and several blocks
        y, flags = getattr(cm, precision)(X[:n])
        np.testing.assert_array_equal(y, rows_y[:n])
        assert flags == int(np.bitwise_or.reduce(rows_flags[:n]))
    _, ref_flags = reference.forward(ir, X)
    np.testing.assert_array_equal(rows_flags, ref_flags)


def test_classify_batch_matches_the_rows(case):
    ir, block, cm = case
    X = hostile_rows(ir, 3 * block + 5, seed=1)
    decisions, flags = cm.classify(X)
    y, row_flags = cm.f32_rows(X)
    expected = reference.traversable(y[:, 1].astype(np.float32) - y[:, 0], row_flags, np.float32(ir.threshold))
    np.testing.assert_array_equal(decisions, expected.astype(np.uint8))
    assert flags == int(np.bitwise_or.reduce(row_flags))


def test_block_of_eight_only_where_its_buffers_fit_the_m4f_stack():
    ir = lite_ir(seed=9, widths=(4, 6, 2), n_spline=0)
    assert block_size(ir, plan(ir)) == 8
    wide = lite_ir(seed=9, widths=(M4F_STACK // 32, 6, 2), n_spline=0)  # the inputs alone fill the stack
    assert block_size(wide, plan(wide)) == 4


def test_gcc_vectorises_the_default_lites_formula_loops(tmp_path):
    """The speed of generated/travkan_lite.c rests on gcc -O2 vectorising each layer's formula loop
    across the block: a libm call or a branch in it would silently make it scalar again."""
    major = int(subprocess.run(["gcc", "-dumpversion"], capture_output=True, text=True).stdout.split(".")[0])
    if major < 12:
        pytest.skip(f"gcc {major} does not vectorise at -O2 (gcc 12 added its very-cheap cost model there)")
    root = Path(__file__).resolve().parents[1] / "generated"
    res = subprocess.run(["gcc", *FLAGS_PARITY, "-fopt-info-vec-optimized", "-I", str(root), "-c", "-o",
                          str(tmp_path / "lite.o"), str(root / "travkan_lite.c")], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    vectorised = {int(m) for m in re.findall(r"travkan_lite\.c:(\d+):\d+: optimized: loop vectorized", res.stderr)}
    lines = (root / "travkan_lite.c").read_text().splitlines()
    loops = [n + 1 for n, (line, after) in enumerate(zip(lines, lines[1:]))
             if line == "    for (c = 0; c < TRAVKAN_LITE_BLOCK; ++c) {" and after.startswith("        const float x")]
    assert len(loops) == 2  # one per layer of the [29, 24, 2] default, float32
    assert set(loops) <= vectorised, (loops, sorted(vectorised))


SCALAR_CASES = {**{n: (n, None) for n in CASES}, "travkan_lite": ("travkan_lite", Path(__file__).resolve().parents[1] / "generated")}


@pytest.mark.parametrize("which", sorted(SCALAR_CASES))
def test_scalar_core_form_gives_the_same_bits(tmp_path, which):
    """NAME_SCALAR_CORE=1, what a Cortex-M build picks (templates/runtime/scalar_core.h): e^x's clamps,
    the normalisation pass's row test, the model-domain test and the fitted-range test and clamp as
    branches; every logit and flag is the branch-free form's, bit for bit, one row at a time and in
    full blocks, on rows in and far outside the model's domain (NaN, +-Inf, 1e6)."""
    name, folder = SCALAR_CASES[which]
    if folder is None:
        ir = CASES[name][0]()
        folder = tmp_path / "src"
        folder.mkdir()
        for fname, text in render(ir, "c", name).items():
            (folder / fname).write_text(text)
    else:
        from travkan_codegen.emit.inputs import resolve

        ir = resolve(None, None, "lite").lite_ir()
    X = hostile_rows(ir, 203, seed=5)
    X[::7] *= 40.0  # far outside the symbolic edges' fit domains
    forms = [parity.build_c_model(folder / f"{name}.c", folder / f"{name}.h", name,
                                  extra_flags=(f"-D{name.upper()}_SCALAR_CORE={v}",)) for v in (0, 1)]
    for precision in ("f32", "f64"):
        for call in (f"{precision}_rows", precision):  # the per-row policy, then full blocks' fast pass
            (ya, fa), (yb, fb) = (getattr(m, call)(X) for m in forms)
            np.testing.assert_array_equal(ya.view(np.uint8), yb.view(np.uint8))
            np.testing.assert_array_equal(fa, fb)
    _, flags = forms[0].f32_rows(X)
    # outside the fitted ranges and clipped (and outside the model's domain where it states one):
    # both sides of every test ran
    want = 6 | (8 if f"{name}_dom_lo_f32" in (folder / f"{name}.c").read_text() else 0)
    assert np.bitwise_or.reduce(flags) & want == want
