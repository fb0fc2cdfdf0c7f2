"""Firmware checks (scripts/firmware_check.sh, scripts/firmware/fwcheck.py) on the C artifacts.

Artifacts: the hand-written stand-ins tests/firmware_fixtures/fwstub.{c,h} and library/fwlib.{c,h},
and every generated/*.c with a header. Checks that need only gcc/g++/clang run always;
cross-compilers, sanitizers and qemu are marked `firmware` and skip (with the tool named) where the
tool is absent. Each artifact's checks run once per session.
"""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FIXTURES = REPO / "tests" / "firmware_fixtures"
STUB_C, STUB_H = FIXTURES / "fwstub.c", FIXTURES / "fwstub.h"
LIB_C = FIXTURES / "library" / "fwlib.c"
MUTATIONS = FIXTURES / "mutations"
SCRIPT = REPO / "scripts" / "firmware_check.sh"


def _load_fwcheck():
    spec = importlib.util.spec_from_file_location("fwcheck", REPO / "scripts" / "firmware" / "fwcheck.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["fwcheck"] = mod
    spec.loader.exec_module(mod)
    return mod


fw = _load_fwcheck()

HOST = ("strict", "cxx", "symbols", "stack", "selftest")
DEVICE = ("sanitizers", "m4", "m0plus", "aarch64")


def _artifact_ids() -> list[str]:
    names = sorted(c.stem for c in (REPO / "generated").glob("*.c") if c.with_suffix(".h").is_file())
    return ["fixture:fwstub", "fixture:fwlib"] + [f"generated:{n}" for n in names]


def test_every_generated_c_artifact_is_checked():
    assert [a for a in ARTS if a.startswith("generated:")] == [
        "generated:travkan_features", "generated:travkan_lite", "generated:travkan_lite_fixed", "generated:travkan_spline"]


@pytest.fixture(scope="session")
def artifacts() -> dict:
    """id -> Artifact."""
    cache: dict = {}

    def get(aid: str):
        if aid not in cache:
            kind, name = aid.split(":")
            c = (STUB_C if name == "fwstub" else LIB_C) if kind == "fixture" else REPO / "generated" / f"{name}.c"
            cache[aid] = fw.Artifact(c, c.with_suffix(".h"))
        return cache[aid]

    return get


@pytest.fixture(scope="session")
def reports(artifacts, tmp_path_factory):
    """(artifact id, host|device) -> fwcheck.Report, computed once."""
    cache: dict = {}

    def get(aid: str, group: str):
        key = (aid, group)
        if key not in cache:
            work = tmp_path_factory.mktemp(f"fw_{group}")
            cache[key] = fw.check_artifact(artifacts(aid), work, HOST if group == "host" else DEVICE)
        return cache[key]

    return get


def result(rep, check: str):
    """The named result; a SKIP (tool missing) skips the test with the script's reason."""
    matches = [r for r in rep.results if r.check == check]
    assert matches, f"no check named {check!r} in {[r.check for r in rep.results]}"
    res = matches[0]
    if res.status == fw.SKIP:
        pytest.skip(f"{check}: {res.detail}")
    return res


def need(*tools: str) -> None:
    absent = [t for t in tools if shutil.which(t) is None]
    if absent:
        pytest.skip(f"{', '.join(absent)} not installed (scripts/firmware_check.sh --install)")


ARTS = _artifact_ids()


# ---------------------------------------------------------------- host checks, every artifact

@pytest.mark.parametrize("aid", ARTS)
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
def test_strict_warnings_gcc(reports, aid, opt):
    res = result(reports(aid, "host"), f"strict gcc {opt}")
    assert res.status == fw.PASS, res.detail


@pytest.mark.parametrize("aid", ARTS)
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
def test_strict_warnings_clang(reports, aid, opt):
    need("clang")
    res = result(reports(aid, "host"), f"strict clang {opt}")
    assert res.status == fw.PASS, res.detail


@pytest.mark.parametrize("aid", ARTS)
def test_header_compiles_as_cxx_and_links(reports, aid):
    need("g++")
    res = result(reports(aid, "host"), "header as C++ (g++)")
    assert res.status == fw.PASS, res.detail


@pytest.mark.parametrize("aid", ARTS)
@pytest.mark.parametrize("check", ["no heap (nm)", "symbols prefixed by NAME_", "no mutable globals (nm)"])
def test_nm_hygiene(reports, aid, check):
    res = result(reports(aid, "host"), check)
    assert res.status == fw.PASS, res.detail


@pytest.mark.parametrize("aid", ARTS)
def test_declared_stack_bytes_bound_the_host_stack(reports, aid):
    res = result(reports(aid, "host"), "stack <= NAME_STACK_BYTES (host)")
    assert res.status == fw.PASS, res.detail


@pytest.mark.parametrize("aid", ARTS)
def test_selftest_native(reports, aid):
    res = result(reports(aid, "host"), "self-test native -O2")
    assert res.status == fw.PASS, res.detail


# ---------------------------------------------------------------- device checks, every artifact

@pytest.mark.firmware
@pytest.mark.parametrize("aid", ARTS)
def test_selftest_under_asan_ubsan(reports, aid):
    need("gcc")
    res = result(reports(aid, "device"), "ASan+UBSan self-test (gcc)")
    assert res.status == fw.PASS, res.detail


@pytest.mark.firmware
@pytest.mark.parametrize("aid", ARTS)
def test_cortex_m4f_build_sizes_stack(reports, aid):
    need("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-objdump")
    rep = reports(aid, "device")
    assert result(rep, "Cortex-M4F build + link").status == fw.PASS, result(rep, "Cortex-M4F build + link").detail
    a = rep.artifact
    single = result(rep, "M4F f32 path single precision")
    if a.kind in ("model", "fixed") or a.name == "travkan_features":  # the extractor's non-_f64 functions are float32
        assert single.status == fw.PASS, single.detail
    else:  # a float64 library (the fwlib stand-in) links soft-double code: flagged, by design
        assert single.status == fw.FLAG and "soft-double code linked" in single.detail, single.detail
    # size and stack targets: the verdict follows the figures (FLAG when missed, no FAIL without --strict-size)
    f = rep.figures
    flash_target, stack_target = f["targets"]["flash"], f["targets"]["stack"]
    flash_ok = a.kind != "model" or f["model_linked"]["flash"] <= flash_target
    stack_ok = f["stack"]["total"] <= stack_target and not f["stack"]["dynamic"]
    for check, ok in (("M4F flash target", flash_ok), ("M4F stack target", stack_ok)):
        res = result(rep, check)
        assert res.status == (fw.PASS if ok else fw.FLAG), f"{check}: {res.status} {res.detail}"
    own = f["model_linked"]["by_origin"]["model"]
    assert 0 < own <= f["model_linked"]["flash"] <= f["linked"]["flash"]
    assert f["object"]["ram"] == 0, "the artifact's own object has writable data"
    assert f["object"]["flash"] >= own  # gc-sections only ever drops code
    assert 0 < f["stack"]["own"] <= f["stack"]["total"]
    roots = [a.entry] if a.entry else a.declared(selftest=False)
    assert f["stack"]["chain"][0] == f["stack"]["root"] in roots


@pytest.mark.firmware
@pytest.mark.parametrize("aid", ARTS)
def test_cortex_m0plus_build_of_a_fixed_point_model(reports, aid):
    """Only a fixed-point model gets the Cortex-M0+ checks: flash <= 8 KB, no float code, stack within
    NAME_STACK_BYTES (the default Lite's meet all three)."""
    need("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-objdump", "arm-none-eabi-nm")
    rep = reports(aid, "device")
    checks = [r for r in rep.results if r.check in fw.M0_CHECKS]
    if rep.artifact.kind != "fixed":
        assert checks == [] and rep.m0plus == {}
        return
    assert [r.check for r in checks] == list(fw.M0_CHECKS)
    assert all(r.status == fw.PASS for r in checks), [(r.check, r.status, r.detail) for r in checks]
    f = rep.m0plus
    assert 0 < f["model_linked"]["flash"] <= fw.M0_FLASH_TARGET and f["float_symbols"] == []
    assert f"-D{rep.artifact.upper}_COMPACT" in f["flags"] and "__aeabi_lmul" in f["helpers"]  # Armv6-M: no SMULL
    assert 0 < f["stack"]["total"] <= f["stack"]["declared"] == rep.artifact.header_int("STACK_BYTES")
    assert f["stack"]["root"] == f"{rep.artifact.name}_q_batch"


@pytest.mark.firmware
def test_m0plus_catches_float_code_in_a_fixed_point_model(tmp_path):
    need("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-objdump", "arm-none-eabi-nm")
    for ext in (".c", ".h"):
        shutil.copy(REPO / "generated" / f"travkan_lite_fixed{ext}", tmp_path / f"travkan_lite_fixed{ext}")
    c = tmp_path / "travkan_lite_fixed.c"
    text = c.read_text()
    line = re.search(r"\*margin_q = \(int32_t\)\(m >> (\d+)\);", text)
    c.write_text(text.replace(line.group(0), f"*margin_q = (int32_t)((float)m * {2.0 ** -int(line.group(1))}f);"))
    results, figures = fw.measure_m0plus(fw.Artifact(c, c.with_suffix(".h")), tmp_path)
    got = by_check(results)["M0+ integer only (nm)"]
    assert got.status == fw.FAIL and "__aeabi_l2f" in got.detail and "__aeabi_fmul" in figures["float_symbols"]


@pytest.mark.firmware
@pytest.mark.parametrize("aid", ARTS)
def test_aarch64_selftest_under_qemu(reports, aid):
    res = result(reports(aid, "device"), "aarch64 self-test (qemu)")
    assert res.status == fw.PASS, res.detail


# ---------------------------------------------------------------- the checks catch what they claim to

def patched(files: dict[str, str], patch: str) -> dict[str, str]:
    """{name: text} with a unified diff applied; each hunk's old lines must stand where its header says."""
    lines = {name: text.splitlines(keepends=True) for name, text in files.items()}
    hunks = []  # (file, first line index, old lines, new lines)
    for line in patch.splitlines(keepends=True):
        if line.startswith("+++ b/"):
            target = line[len("+++ b/"):].strip()
        elif line.startswith("@@"):
            hunks.append((target, int(re.match(r"@@ -(\d+)", line).group(1)) - 1, [], []))
        elif hunks and not line.startswith("--- ") and line[:1] in (" ", "-", "+"):
            if line[0] in " -":
                hunks[-1][2].append(line[1:])
            if line[0] in " +":
                hunks[-1][3].append(line[1:])
    for target, start, old, new in sorted(hunks, key=lambda h: (h[0], -h[1])):
        assert lines[target][start:start + len(old)] == old, (target, start, old)
        lines[target][start:start + len(old)] = new
    return {name: "".join(text) for name, text in lines.items()}


def variant(tmp_path: Path, mutation: str) -> "fw.Artifact":
    """A copy of the stand-in with tests/firmware_fixtures/mutations/<mutation>.patch applied: a defect
    the checks must catch."""
    files = patched({"fwstub.c": STUB_C.read_text(), "fwstub.h": STUB_H.read_text()},
                    (MUTATIONS / f"{mutation}.patch").read_text())
    d = tmp_path / "variant"
    d.mkdir(parents=True)
    for fname, text in files.items():
        (d / fname).write_text(text)
    return fw.Artifact(d / "fwstub.c", d / "fwstub.h")


def by_check(results) -> dict:
    return {r.check: r for r in results}


def test_nm_catches_heap_use(tmp_path):
    a = variant(tmp_path, "heap_malloc")
    res = by_check(fw.check_symbols(a, tmp_path))
    assert res["no heap (nm)"].status == fw.FAIL and "malloc" in res["no heap (nm)"].detail
    assert res["symbols prefixed by NAME_"].status == fw.PASS


def test_nm_catches_mutable_globals(tmp_path):
    a = variant(tmp_path, "mutable_globals")
    res = by_check(fw.check_symbols(a, tmp_path))
    assert res["no mutable globals (nm)"].status == fw.FAIL
    assert "fwstub_calls" in res["no mutable globals (nm)"].detail and "memo" in res["no mutable globals (nm)"].detail


def test_nm_catches_unprefixed_symbols_and_macros(tmp_path):
    a = variant(tmp_path, "unprefixed_names")
    res = by_check(fw.check_symbols(a, tmp_path))["symbols prefixed by NAME_"]
    assert res.status == fw.FAIL and "helper_count" in res.detail and "N_CELLS" in res.detail


def test_strict_catches_conversion_warning(tmp_path):
    a = variant(tmp_path, "conversion_warning")
    res = fw.check_strict(a, tmp_path, "gcc", "-O2")
    assert res.status == fw.FAIL and "conversion" in res.detail.lower()


def test_cxx_check_catches_missing_extern_c(tmp_path):
    need("g++")
    a = variant(tmp_path, "no_extern_c")
    res = fw.check_cxx_header(a, tmp_path)
    assert res.status == fw.FAIL and "link" in res.detail


def test_selftest_catches_wrong_golden(tmp_path):
    a = variant(tmp_path, "golden_1e-14_off")
    assert fw.check_selftest_native(a, tmp_path).status == fw.PASS  # 1e-14 off: inside the f64 bound
    b = variant(tmp_path / "b", "golden_wrong")
    res = fw.check_selftest_native(b, tmp_path / "b")
    assert res.status == fw.FAIL and "exit 1" in res.detail


@pytest.mark.firmware
def test_sanitizers_catch_stack_overflow_read(tmp_path):
    need("gcc")
    a = variant(tmp_path, "stack_overread")
    assert fw.check_selftest_native(a, tmp_path).status == fw.PASS  # undetected without sanitizers
    res = fw.check_sanitizers(a, tmp_path)
    assert res.status == fw.FAIL and "fwstub.c:" in res.detail
    assert "runtime error" in res.detail or "AddressSanitizer" in res.detail


@pytest.mark.firmware
def test_m4_flags_big_stack_and_soft_double(tmp_path):
    need("arm-none-eabi-gcc", "arm-none-eabi-size", "arm-none-eabi-objdump")
    a = variant(tmp_path, "big_stack_soft_double")
    results, figures = fw.measure_m4(a, tmp_path)
    res = by_check(results)
    assert res["Cortex-M4F build + link"].status == fw.PASS
    assert figures["stack"]["own"] > 4096
    assert res["M4F stack target"].status == fw.FLAG and "exceeds FWSTUB_STACK_BYTES" in res["M4F stack target"].detail
    assert fw.check_stack_declared(a, tmp_path).status == fw.FLAG  # the host frame is as large
    soft = res["M4F f32 path single precision"]
    assert soft.status == fw.FLAG and "tanh" in soft.detail
    (tmp_path / "strict").mkdir()
    strict = by_check(fw.measure_m4(a, tmp_path / "strict", strict_size=True)[0])
    assert strict["M4F stack target"].status == fw.FAIL


# ---------------------------------------------------------------- parsers

def test_parse_nm_and_size():
    nm = "a.o:\ntk_f32 T 0000000000000000 0000000000000010\nexpf U\ntk_tab r 0000000000000000 0000000000000040\n"
    assert fw.parse_nm(nm) == [("tk_f32", "T"), ("expf", "U"), ("tk_tab", "r")]
    size = "tk.o  :\nsection            size   addr\n.text.tk_f32        16      0\n.rodata.tk_tab      64      0\nTotal 80\n"
    assert fw.parse_size_sections(size) == {".text.tk_f32": 16, ".rodata.tk_tab": 64}


def test_parse_stack_usage():
    su = "a.c:3:5:tk_f32_batch\t112\tstatic\na.c:9:12:tk_cell\t40\tdynamic,bounded\nnoise\n"
    assert fw.parse_stack_usage(su) == {"tk_f32_batch": (112, "static"), "tk_cell": (40, "dynamic,bounded")}


def test_callgraph_deepest_chain_and_recursion():
    ci = """graph: { title: "a.c"
node: { title: "root" label: "root\\na.c:1:1\\n16 bytes (static)" }
node: { title: "/src/a.c:small" label: "small\\na.c:2:1\\n8 bytes (static)" }
node: { title: "big" label: "big\\na.c:3:1\\n100 bytes (static)" }
node: { title: "expf" label: "expf\\nmath.h:1:1" shape : ellipse }
edge: { sourcename: "root" targetname: "/src/a.c:small" label: "a.c:1:9" }
edge: { sourcename: "root" targetname: "big" label: "a.c:1:9" }
edge: { sourcename: "/src/a.c:small" targetname: "expf" label: "a.c:2:9" }
}"""
    nodes, edges = fw.parse_callgraph(ci)
    assert nodes == {"root": 16, "small": 8, "big": 100, "expf": None}
    total, chain, external = fw.deepest_chain("root", nodes, edges)
    assert (total, chain) == (116, ["root", "big"]) and external == {"expf"}
    edges["big"] = ["root"]
    with pytest.raises(ValueError, match="recursion"):
        fw.deepest_chain("root", nodes, edges)


def test_objdump_frames():
    dis = """
00008000 <tk_f32_batch>:
    8000:\tstmdb\tsp!, {r4, r5, r6, r7, r8, r9, sl, fp, lr}
    8004:\tvpush\t{d8-d10}
    8008:\tsub\tsp, #52\t@ 0x34
    800a:\tbl\t8100 <sinf>
    800e:\tbne.n\t8000 <tk_f32_batch+0x0>

00008100 <sinf>:
    8100:\tpush\t{r4, lr}
    8102:\tsub.w\tsp, sp, #360
    8106:\tb.w\t8200 <__kernel>
"""
    frames, edges = fw.objdump_frames(dis)
    assert frames == {"tk_f32_batch": 36 + 24 + 52, "sinf": 8 + 360}
    assert edges == {"tk_f32_batch": ["sinf"], "sinf": ["__kernel"]}


def test_memory_figures_and_map_origins():
    mem = fw.memory_figures({".text": 100, ".rodata.tab": 40, ".data": 8, ".bss": 4, ".init": 12, ".comment": 99})
    assert mem == {"text": 112, "rodata": 40, "data": 8, "bss": 4, "flash": 160, "ram": 12}
    text = ("Discarded input sections\n .text.gone\n                0x0 0x400 tk.o\n"
            "Linker script and memory map\n .text.tk_f32_batch\n                0x00008000      0x1a8 tk.o\n"
            " .text          0x00009000       0xb8 /x/libm.a(lib_a-sf_tanh.o)\n"
            " .rodata.tk_coef\n                0x0000a000       0x30 tk.o\n"
            " .comment       0x00000000       0x27 tk.o\n")
    assert fw.link_map_origins(text, "tk") == {"libm.a": 0xB8, "model": 0x1A8 + 0x30}


def test_artifact_kind_and_declared_functions():
    stub, lib = fw.Artifact(STUB_C, STUB_H), fw.Artifact(LIB_C, LIB_C.with_suffix(".h"))
    assert stub.kind == "model" and lib.kind == "library"
    fixed = fw.Artifact(REPO / "generated" / "travkan_lite_fixed.c", REPO / "generated" / "travkan_lite_fixed.h")
    assert fixed.kind == "fixed" and fixed.entry == "travkan_lite_fixed_q_batch" and lib.entry is None
    assert stub.declared(selftest=False) == ["fwstub_f32", "fwstub_f32_batch", "fwstub_f64", "fwstub_f64_batch",
                                             "fwstub_info"]
    assert lib.functions == ["fwlib_moments", "fwlib_info", "fwlib_selftest"]


def test_find_artifacts(tmp_path):
    assert [a.name for a in fw.find_artifacts([str(FIXTURES)])] == ["fwstub"]
    (tmp_path / "lonely.c").write_text("")
    with pytest.raises(fw.CheckError, match="no matching header"):
        fw.find_artifacts([str(tmp_path / "lonely.c")])
    with pytest.raises(fw.CheckError, match="no NAME.c"):
        fw.find_artifacts([str(tmp_path)])
    (tmp_path / "bad-name.c").write_text("")
    (tmp_path / "bad-name.h").write_text("")
    with pytest.raises(fw.CheckError, match="not a C identifier"):
        fw.find_artifacts([str(tmp_path)])
    assert fw.Artifact(STUB_C, STUB_H).form == "lite"


# ---------------------------------------------------------------- the script end to end

def run_script(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), *args], cwd=REPO, capture_output=True, text=True, timeout=300)


def test_script_bad_path_exits_2(tmp_path):
    proc = run_script(str(tmp_path / "nothing_here"))
    assert proc.returncode == 2 and "nothing_here" in proc.stderr and "Traceback" not in proc.stderr


def test_script_host_checks_fail_on_heap(tmp_path):
    a = variant(tmp_path, "heap_free")
    proc = run_script("--only", "symbols", "--allow-missing", str(a.c))
    assert proc.returncode == 1 and "free" in proc.stdout and "FAILED" in proc.stdout


@pytest.mark.firmware
def test_script_full_run_json(tmp_path):
    need("gcc", "clang", "g++", "arm-none-eabi-gcc", "aarch64-linux-gnu-gcc", "qemu-aarch64", "qemu-system-arm")
    out = tmp_path / "fw.json"
    proc = run_script("--json", str(out), str(FIXTURES))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads(out.read_text())
    assert data["ok"] is True and data["format"] == "travkan-codegen/firmware-check/1"
    (art,) = data["artifacts"]
    assert art["name"] == "fwstub" and art["form"] == "lite"
    assert {c["status"] for c in art["checks"]} == {"PASS"}
    assert len(art["checks"]) == 16 + 2 * len(fw.cortexm.BOARDS)  # + self-test and model run per board
    head = art["summary"]
    assert head["flash_fw"] == art["m4"]["model_linked"]["flash"] > head["flash_own"] > 0
    assert head["stack_fw"] >= head["stack_own"] > 0 and head["ram_object"] == 0
    assert head["flash_target"] == 8192 and head["flash_target_met"] and head["stack_target_met"]
    table = proc.stdout.split("\nartifact ", 1)[1]  # the figures table
    assert table.splitlines()[1].split()[:2] == ["fwstub", "lite"]


# ---------------------------------------------------------------- the Cortex-M boards (qemu-system-arm)

CORTEX_M = ("arm-none-eabi-gcc", "qemu-system-arm", "gcc")


def float32_libm_calls(c_file: Path) -> set[str]:
    """The libm functions a generated model's float32 part calls, but the exactly rounded fabsf/sqrtf."""
    text = c_file.read_text()
    f32, sep, _ = text.partition("/* ---- f64 (double) tables")
    assert sep, f"{c_file.name}: no f64 section marker"
    return set(re.findall(r"\b([a-z]+f)\(", f32)) - {"fabsf", "sqrtf"}


@pytest.fixture(scope="session")
def cortex_m_generated(tmp_path_factory):
    """`--only cortex-m --json` on generated/, every board, as firmware_check.sh runs it."""
    need(*CORTEX_M)
    out = tmp_path_factory.mktemp("cortex_m") / "cm.json"
    rc = fw.main(["--only", "cortex-m", "--json", str(out), str(REPO / "generated")])
    return rc, json.loads(out.read_text())


@pytest.mark.firmware
def test_cortex_m_runs_every_generated_artifact_on_every_board(cortex_m_generated):
    rc, data = cortex_m_generated
    assert rc == 0 and data["ok"]
    runs = {(f["artifact"], f["board"]): f for f in data["cortex_m"]}
    assert set(runs) == {(a, b.machine) for a in ("travkan_features", "travkan_lite", "travkan_lite_fixed",
                                                  "travkan_spline") for b in fw.cortexm.BOARDS}
    for f in runs.values():
        assert f["selftest"] == "pass" and f["hostile"] == "pass" and f["equal_host"], f
        assert f["flash"] > 0 and f["instructions_per_cell"] > 0
    # equal_host covers the extractor's feature bits (its libm is sqrtf, correctly rounded); a model
    # whose float32 path calls no libm function (e^x is inline) gives the same raw outputs too
    for model in ("travkan_lite", "travkan_spline"):
        if not float32_libm_calls(REPO / "generated" / f"{model}.c"):
            assert all(runs[(model, b.machine)]["bits_equal_host"] for b in fw.cortexm.BOARDS), model
    for b in fw.cortexm.BOARDS:
        scan = runs[("travkan_features", b.machine)]
        assert scan["model"] == "travkan_lite" and scan["valid_cells"] > 1000
        assert scan["frame_instructions"] > scan["features_instructions"] * 0.5 > 0
        assert scan["ram_workspace"] > scan["points"] * 6 and scan["ram_points"] == scan["points"] * 16
    # the fixed-point Lite: integer only, so every bit equals the host's on every core; its counts are
    # deterministic (not timings): issue targets, at most 3,000 a cell on the M3, fewer than the float
    # Lite's on the M4F
    fixed = {b.core: runs[("travkan_lite_fixed", b.machine)] for b in fw.cortexm.BOARDS}
    assert all(f["bits_equal_host"] for f in fixed.values())
    assert fixed["Cortex-M3"]["instructions_per_cell"] <= 3000
    assert fixed["Cortex-M4F"]["instructions_per_cell"] < runs[("travkan_lite", "mps2-an386")]["instructions_per_cell"]
    assert fixed["Cortex-M4F"]["cells"] == runs[("travkan_lite", "mps2-an386")]["cells"]
    m4 = runs[("travkan_features", "mps2-an386")]
    # a deterministic count (not a timing): the float64 extractor took 1,689 M on this frame
    assert m4["frame_instructions"] < 60e6 and runs[("travkan_lite", "mps2-an386")]["cells"] == m4["valid_cells"]


@pytest.mark.firmware
def test_cortex_m_stand_in_gets_synthetic_cells(tmp_path):
    need(*CORTEX_M)
    a = fw.Artifact(STUB_C, STUB_H)
    ctx = fw.cortexm.Context([a], None, tmp_path, fw, fw.cortexm.BOARDS[:1])
    results, figures = fw.cortexm.check(a, tmp_path, ctx)
    assert [r.status for r in results] == [fw.PASS, fw.PASS], [r.detail for r in results]
    (f,) = figures
    assert f["cells_source"] == "4096 synthetic cells" and f["equal_host"] and f["hostile"] == "pass"


@pytest.mark.firmware
def test_cortex_m_catches_a_defect_only_the_core_shows(tmp_path):
    need(*CORTEX_M)
    a = variant(tmp_path, "arm_only_decisions")
    assert fw.check_selftest_native(a, tmp_path).status == fw.PASS  # the host sees nothing
    ctx = fw.cortexm.Context([a], None, tmp_path, fw, fw.cortexm.BOARDS[:1])
    results = by_check(fw.cortexm.check(a, tmp_path, ctx)[0])
    model = results["cortex-m mps2-an386 (Cortex-M4F) model"]
    assert model.status == fw.FAIL and "DIFFER from the host build" in model.detail


def test_cortex_m_bad_arguments_exit_2(tmp_path):
    assert fw.main(["--only", "cortex-m", "--boards", "an999", str(STUB_C)]) == 2
    odd = tmp_path / "odd.bin"
    odd.write_bytes(b"12345")
    assert fw.main(["--only", "cortex-m", "--scan", str(odd), str(STUB_C)]) == 2
    assert fw.main(["--only", "cortex-m", "--scan", str(tmp_path / "missing.bin"), str(STUB_C)]) == 2
