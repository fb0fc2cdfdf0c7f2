"""Generated C: strict compile, self-test, hygiene (prefixes, no heap, no writable data), stack, determinism."""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from irfixtures import lite_ir, spline_ir

from travkan_codegen.emit import render
from travkan_codegen.errors import InputError
from travkan_codegen.verify.cffi_build import FLAGS_PARITY, WARN_FLAGS

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

FIXTURES = {
    "tk_nonuni": lambda: spline_ir(seed=3),
    "tk_uniform": lambda: spline_ir(seed=4, uniform=True),
    "tk_k1": lambda: spline_ir(seed=5, k=1, G=4),
    "tk_k2deep": lambda: spline_ir(seed=6, k=2, widths=(3, 4, 3, 2)),
    "tk_lite": lambda: lite_ir(seed=1),
    "tk_margin": lambda: lite_ir(seed=4, margin=True, ppoly=0.4, n_spline=1),
}


def write(tmp_path: Path, name: str, files: dict[str, str]) -> Path:
    for fname, text in files.items():
        (tmp_path / fname).write_text(text)
    return tmp_path / f"{name}.c"


def gcc(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["gcc", *args], cwd=cwd, capture_output=True, text=True)


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_strict_compile_and_selftest(tmp_path, name):
    c = write(tmp_path, name, render(FIXTURES[name](), "c", name))
    P = name.upper()
    exe = tmp_path / name
    res = gcc([*FLAGS_PARITY, *WARN_FLAGS, f"-D{P}_WITH_SELFTEST", f"-D{P}_SELFTEST_MAIN", "-o", str(exe), str(c), "-lm"],
              tmp_path)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0 and "PASS" in run.stdout, run.stdout
    # and the library part alone, also at -O0, without the self-test
    res = gcc(["-std=c99", "-O0", *WARN_FLAGS, "-c", "-o", str(tmp_path / "a.o"), str(c)], tmp_path)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("spline_eval", ["basis", "ppoly"])
def test_strict_compile_both_spline_evaluations(tmp_path, spline_eval):
    name = f"tk_{spline_eval}"
    c = write(tmp_path, name, render(spline_ir(seed=7, k=2, widths=(4, 5, 3)), "c", name, spline_eval=spline_eval))
    assert ("_ppoly_f32" in c.read_text()) == (spline_eval == "ppoly")
    P, exe = name.upper(), tmp_path / name
    res = gcc([*FLAGS_PARITY, *WARN_FLAGS, f"-D{P}_WITH_SELFTEST", f"-D{P}_SELFTEST_MAIN", "-o", str(exe), str(c), "-lm"],
              tmp_path)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 0 and "PASS" in run.stdout, run.stdout


def test_selftest_catches_a_wrong_table(tmp_path):
    """The self-test is not vacuous: changing one normalisation constant of the f64 path makes it fail."""
    name = "tk_perturb"
    files = render(spline_ir(seed=3), "c", name)
    src = files[f"{name}.c"]
    m = re.search(r"(tk_perturb_inv_std_f64\[\d+\] = \{\n\s+)([-0-9.e]+)", src)
    assert m
    files[f"{name}.c"] = src[:m.start(2)] + repr(float(m.group(2)) * 1.001) + src[m.end(2):]
    c = write(tmp_path, name, files)
    exe = tmp_path / name
    res = gcc([*FLAGS_PARITY, "-DTK_PERTURB_WITH_SELFTEST", "-DTK_PERTURB_SELFTEST_MAIN", "-o", str(exe), str(c), "-lm"],
              tmp_path)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == 1 and "FAIL" in run.stdout


def test_eval_main_prints_logits_and_flags(tmp_path):
    name = "tk_eval"
    c = write(tmp_path, name, render(spline_ir(seed=3), "c", name))
    exe = tmp_path / name
    assert gcc([*FLAGS_PARITY, "-DTK_EVAL_WITH_SELFTEST", "-DTK_EVAL_SELFTEST_MAIN", "-o", str(exe), str(c), "-lm"],
               tmp_path).returncode == 0
    out = subprocess.run([str(exe), "--eval"], input="0 0 0 0 0\nnan 1 1 1 1\n", capture_output=True, text=True).stdout
    lines = [ln.split() for ln in out.splitlines()]
    assert len(lines) == 2 and len(lines[0]) == 3
    assert lines[1] == ["0", "0", "1"]


@pytest.mark.parametrize("name", ["tk_nonuni", "tk_lite"])
def test_symbols_prefixed_no_heap_no_writable_data(tmp_path, name):
    c = write(tmp_path, name, render(FIXTURES[name](), "c", name))
    obj = tmp_path / "m.o"
    assert gcc([*FLAGS_PARITY, "-c", "-o", str(obj), str(c)], tmp_path).returncode == 0
    nm = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout.splitlines()
    defined_global = [ln.split()[-1] for ln in nm if re.match(r"^[0-9a-f]+ [TDBR] ", ln)]
    undefined = [ln.split()[-1] for ln in nm if ln.strip().startswith("U ")]
    local_data = [ln.split()[-1] for ln in nm if re.match(r"^[0-9a-f]+ [dbDB] ", ln)]
    assert defined_global and all(s.startswith(name + "_") for s in defined_global), defined_global
    assert not {"malloc", "calloc", "realloc", "free"} & set(undefined), undefined
    assert local_data == [], f"mutable data: {local_data}"
    assert set(undefined) <= {"exp", "expf", "sin", "sinf", "cos", "cosf", "tanh", "tanhf", "sqrt", "sqrtf", "log",
                              "logf", "fabs", "fabsf", "pow", "powf"}, undefined


def test_header_is_valid_cpp(tmp_path):
    if shutil.which("g++") is None:
        pytest.skip("g++ not installed")
    write(tmp_path, "tk_cpp", render(spline_ir(), "c", "tk_cpp"))
    use = Path(__file__).parent / "c" / "use_model.cpp"
    res = subprocess.run(["g++", "-std=c++11", "-Wall", "-Wextra", "-Werror", "-fsyntax-only", "-I", str(tmp_path), str(use)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"])
def test_stack_bytes_bounds_gcc_stack_usage(tmp_path, opt):
    name = "tk_stack"
    ir = spline_ir(seed=3, widths=(9, 7, 2))
    files = render(ir, "c", name)
    c = write(tmp_path, name, files)
    assert gcc([*FLAGS_PARITY[:1], opt, "-ffp-contract=off", "-fstack-usage", "-c", "-o", "m.o", str(c)],
               tmp_path).returncode == 0
    frames = {}
    for line in (tmp_path / "m.su").read_text().splitlines():
        fn, size = line.split("\t")[:2]
        frames[fn.rsplit(":", 1)[-1]] = int(size)
    # the chain below sums these frames; a function it does not know would escape the bound
    known = {f"{name}_{fn}" for fn in ("info", "silu_f32", "silu_f64", "exp_f32", "classify_f32_batch")} | {
        f"{name}_{part}_{p}" for p in ("f32", "f64") for part in ("block", "row", "forward", "l0", "l1")} | {
        f"{name}_{p}{s}" for p in ("f32", "f64") for s in ("", "_batch", "_prenormalized")}
    assert set(frames) <= known, sorted(set(frames) - known)
    assert {f"{name}_f32_batch", f"{name}_f64_batch"} <= set(frames)  # external: never inlined away
    chains = []
    for p in ("f32", "f64"):  # entry -> block -> (row | forward -> one layer at a time -> silu or exp),
        # or prenormalized -> forward
        entry = max(frames.get(f"{name}_{p}{s}", 0) for s in ("", "_batch"))
        if p == "f32":  # classify_f32_batch -> block
            entry = max(entry, frames.get(f"{name}_classify_f32_batch", 0))
        layer = max(frames.get(f"{name}_l{li}_{p}", 0) for li in range(2)) + max(
            frames.get(f"{name}_{fn}_{p}", 0) for fn in ("silu", "exp"))
        forward = frames.get(f"{name}_forward_{p}", 0) + layer
        below = max(forward, frames.get(f"{name}_row_{p}", 0))
        chains.append(max(entry + frames.get(f"{name}_block_{p}", 0) + below,
                          frames.get(f"{name}_{p}_prenormalized", 0) + forward))
    total = max(chains)
    declared = int(re.search(r"#define TK_STACK_STACK_BYTES (\d+)", files[f"{name}.h"]).group(1))
    assert total <= declared, f"deepest call chain {total} > TK_STACK_STACK_BYTES {declared}"


@pytest.mark.parametrize("target", ["c", "numpy"])
def test_render_is_byte_deterministic(target):
    a = render(lite_ir(seed=2), target, "tk_det")
    b = render(lite_ir(seed=2), target, "tk_det")
    assert a == b
    assert all("\t" not in t and "\r" not in t for t in a.values())


def test_header_carries_provenance_and_cdef_block():
    ir = spline_ir()
    h = render(ir, "c", "tk_prov")["tk_prov.h"]
    assert ir.sha256() in h and ir.model.sha256 in h and "-ffp-contract=off" in h
    assert "TK_PROV_CDEF_BEGIN" in h and "TK_PROV_CDEF_END" in h
    for fn in ("tk_prov_f32(", "tk_prov_f64(", "tk_prov_f32_batch(", "tk_prov_f64_batch(", "tk_prov_info("):
        assert fn in h


def test_degenerate_lite_layers_compile(tmp_path):
    """A layer whose edges are all pruned (node = bias) and nodes whose only edge is the '0' family."""
    from dataclasses import replace

    from travkan_codegen.ir.manifest import Layer, PrunedEdge, SymbolicEdge

    ir = lite_ir(seed=2)
    l0 = ir.layers[0]
    zero_edges = tuple(SymbolicEdge(e.i, e.j, "zero", "0", {}, (-3.0, 3.0), {}) if e.j == 0 else e for e in l0.edges)
    l1 = ir.layers[1]
    pruned = tuple(PrunedEdge(e.i, e.j, "test", 0.0) for e in l1.edges)
    ir = replace(ir, layers=(Layer(l0.in_dim, l0.out_dim, l0.grids, l0.bias, zero_edges),
                             Layer(l1.in_dim, l1.out_dim, l1.grids, l1.bias, pruned)))
    name = "tk_degen"
    c = write(tmp_path, name, render(ir, "c", name))
    exe = tmp_path / name
    res = gcc([*FLAGS_PARITY, *WARN_FLAGS, "-DTK_DEGEN_WITH_SELFTEST", "-DTK_DEGEN_SELFTEST_MAIN", "-o", str(exe), str(c),
               "-lm"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert subprocess.run([str(exe)], capture_output=True, text=True).returncode == 0


def test_a_threshold_that_is_not_a_float32_value_is_refused():
    """0.1 has no float32 value: the C's float comparison and a double one could then disagree."""
    ir = dataclasses.replace(spline_ir(), threshold=0.1)
    with pytest.raises(InputError, match="threshold 0.1 is not a float32 value"):
        render(ir, "c", "tk_thr")
