"""The emitted feature extractor as firmware gets it: strict compiles, symbols, determinism,
sanitizers, a cross-architecture run, Cortex-M4F size and stack."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from travkan_codegen.data import features as F
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.emit.features import emit_features, render_features
from travkan_codegen.errors import InputError
from travkan_codegen.verify.cffi_build import FLAGS_PARITY

STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-Wdouble-promotion",
          "-Wfloat-conversion", "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes", "-Wvla", "-Wcast-qual"]
VARIANTS = {
    "tkdef": F.DEFAULT_FEATURE_SET,
    "tkgeom": "geom",
    "tkfullref": F.feature_names("full", "reference"),
}
DRIVER = Path(__file__).parent / "c" / "features_driver.c"  # for an extractor named tkdrv


def emit(tmp_path: Path, name: str, feature_set) -> Path:
    emit_features(tmp_path, name, PolarGrid(), feature_set)
    return tmp_path / f"{name}_features.c"


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, **kw)


@pytest.mark.parametrize("cc", ["gcc", "clang"])
@pytest.mark.parametrize("name", list(VARIANTS))
def test_cfeatures_strict_compile(tmp_path, cc, name):
    if shutil.which(cc) is None:
        pytest.skip(f"{cc} not installed")
    src = emit(tmp_path, name, VARIANTS[name])
    for opt in ("-O0", "-O2"):
        r = run([cc, *STRICT, opt, "-c", str(src), "-o", str(tmp_path / f"{name}{opt}.o")])
        assert r.returncode == 0, r.stderr


def test_cfeatures_header_is_cxx_clean(tmp_path):
    if shutil.which("g++") is None:
        pytest.skip("g++ not installed")
    emit(tmp_path, "tkdef", F.DEFAULT_FEATURE_SET)
    r = run(["g++", "-x", "c++", "-std=c++11", "-Wall", "-Wextra", "-Werror", "-fsyntax-only", str(tmp_path / "tkdef_features.h")])
    assert r.returncode == 0, r.stderr


def test_cfeatures_symbols_no_heap_no_mutable_data(tmp_path):
    if shutil.which("nm") is None or shutil.which("gcc") is None:
        pytest.skip("nm/gcc not installed")
    src = emit(tmp_path, "tkdef", F.DEFAULT_FEATURE_SET)
    obj = tmp_path / "tkdef.o"
    assert run(["gcc", *FLAGS_PARITY, "-c", str(src), "-o", str(obj)]).returncode == 0
    lines = [ln.split() for ln in run(["nm", str(obj)]).stdout.splitlines()]
    defined = {ln[-1]: ln[-2] for ln in lines if len(ln) == 3}
    undefined = {ln[-1] for ln in lines if len(ln) == 2 and ln[0] == "U"}
    exported = {s for s, t in defined.items() if t.isupper()}
    assert exported and all(s.startswith("tkdef_") for s in exported), exported
    assert not undefined & {"malloc", "calloc", "realloc", "free", "alloca"}
    # libm's double functions for the float64 path; the float32 path calls sqrtf only
    assert undefined <= {"sqrt", "atan2", "floor", "log", "acos", "cbrt", "exp", "sqrtf", "__stack_chk_fail",
                         "memset", "memcpy"}, undefined  # the compiler may call memset/memcpy for loops
    assert not {s for s, t in defined.items() if t in "DdBbGgSs"}, "writable data in the object"


def test_cfeatures_emission_is_deterministic_and_checked(tmp_path):
    a = render_features("travkan", PolarGrid(), F.DEFAULT_FEATURE_SET)
    b = render_features("travkan", PolarGrid(), F.DEFAULT_FEATURE_SET)
    assert a == b and set(a) == {"travkan_features.h", "travkan_features.c"}
    paths = emit_features(tmp_path, "travkan", PolarGrid(), F.DEFAULT_FEATURE_SET)
    assert [p.read_text() for p in paths] == [a[p.name] for p in paths]
    assert "TRAVKAN_FEATURES_WORKSPACE_BYTES(n_points)" in a["travkan_features.h"]
    with pytest.raises(InputError, match="^name "):
        render_features("9lives", PolarGrid(), "geom")
    with pytest.raises(InputError, match="^features"):
        render_features("tk", PolarGrid(), ["z_ave", "no_such_feature"])

    class FakeIR:
        def to_dict(self):
            return {"model": {"feature_names": F.feature_names("geom"), "sha256": "ab"},
                    "normalization": {"mean": [0.0] * 22, "std": [1.0] * 22, "clip": 5.0}}

    with pytest.raises(InputError, match="trained on 22 features"):
        render_features("tk", PolarGrid(), F.DEFAULT_FEATURE_SET, FakeIR())
    text = render_features("tk", PolarGrid(), None, FakeIR())["tk_features.c"]
    assert "tk_feat_norm_mean_f64[22]" in text and "tk_feat_norm_mean_f32[22]" in text and "model-sha256 ab" in text


def _sanitizer_supported(tmp_path: Path) -> bool:
    probe = Path(__file__).parent / "c" / "empty_main.c"
    r = run(["gcc", "-fsanitize=address,undefined", str(probe), "-o", str(tmp_path / "probe")])
    return r.returncode == 0 and run([str(tmp_path / "probe")]).returncode == 0


def _driver_output(tmp_path: Path, cc: list[str], runner: list[str], extra: list[str]) -> str:
    src = emit(tmp_path, "tkdrv", F.DEFAULT_FEATURE_SET)
    exe = tmp_path / f"tkdrv_{Path(cc[0]).name}"
    r = run([*cc, "-std=c99", "-O1", "-g", "-ffp-contract=off", *extra, "-I", str(tmp_path), str(src),
             str(DRIVER), "-o", str(exe), "-lm"])
    assert r.returncode == 0, r.stderr
    r = run([*runner, str(exe)])
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def test_cfeatures_asan_ubsan_driver(tmp_path):
    if shutil.which("gcc") is None or not _sanitizer_supported(tmp_path):
        pytest.skip("gcc with -fsanitize=address,undefined not available")
    out = _driver_output(tmp_path, ["gcc"], [],
                         ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"])
    assert re.search(r"full rc=0 valid=[1-9]", out), out
    assert "zero rc=2" in out and "nonfinite rc=1 skipped=2" in out
    assert "small rc=-2" in out and "outside rc=2 outside=20000" in out
    assert re.search(r"classify rc=0 valid=[1-9]\d* psum=[1-9]", out), out


@pytest.mark.firmware
def test_cfeatures_aarch64_qemu_matches_native(tmp_path):
    """Cross-compiled (static, aarch64) under qemu: the same features to the last printed digit."""
    if not (shutil.which("aarch64-linux-gnu-gcc") and shutil.which("qemu-aarch64")):
        pytest.skip("aarch64-linux-gnu-gcc / qemu-aarch64 not installed")
    native = _driver_output(tmp_path, ["gcc"], [], [])
    cross = _driver_output(tmp_path, ["aarch64-linux-gnu-gcc", "-static"], ["qemu-aarch64"], [])
    assert native.splitlines()[:2] == cross.splitlines()[:2]


@pytest.mark.firmware
def test_cfeatures_cortex_m4f_size_and_stack(tmp_path):
    """arm-none-eabi -mcpu=cortex-m4 hard-float: builds strict; flash and worst frame stay small."""
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc not installed")
    src = emit(tmp_path, "tkm4", F.DEFAULT_FEATURE_SET)
    obj = tmp_path / "tkm4.o"
    r = run(["arm-none-eabi-gcc", *STRICT, "-Os", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
             "-ffunction-sections", "-fstack-usage", "-c", str(src), "-o", str(obj)], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    size = run(["arm-none-eabi-size", str(obj)]).stdout.splitlines()[1].split()
    text, data, bss = (int(v) for v in size[:3])
    assert data == 0 and bss == 0
    assert text < 24 * 1024  # both paths, every entry point, the float32 binning tables
    frames = [int(ln.split("\t")[1]) for ln in (tmp_path / "tkm4.su").read_text().splitlines()]
    assert max(frames) < 1024


M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Os", "-ffunction-sections",
       "-fdata-sections", *FLAGS_PARITY[:1], "-ffp-contract=off"]
# soft-float double helpers and double libm functions (scripts/firmware/fwcheck.py SOFT_DOUBLE spells the same)
SOFT_DOUBLE = re.compile(r"^(__aeabi_(d\w+|cd\w+|f2d|[iu]?l?2d)|__\w+df\d?|exp|expm1|log|log1p|sqrt|cbrt|pow|"
                         r"acos|asin|atan|atan2|sin|cos|tan|tanh|floor|ceil|fmod|__ieee754_\w*[^f])$")


@pytest.mark.firmware
def test_cfeatures_m4f_classify_scan_image_is_single_precision(tmp_path):
    """A Cortex-M4F image that calls only NAME_features_classify_scan with the Lite's float32 batch,
    linked with --gc-sections, holds no soft-float double helper and no double libm function (the
    float64 extractor's linked 51 by this pattern); of float libm, the extractor adds only sqrtf (on
    the FPU) to what the Lite alone links (an image calling only its batch)."""
    if shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc not installed")
    gen = Path(__file__).resolve().parents[1] / "generated"

    def linked_by(*defines: str) -> set[str]:
        elf = tmp_path / f"scan{len(defines)}.elf"
        r = run(["arm-none-eabi-gcc", *M4F, *STRICT, *defines, "-I", str(gen), str(DRIVER.parent / "m4_classify_scan.c"),
                 str(gen / "travkan_features.c"), str(gen / "travkan_lite.c"), "--specs=nosys.specs",
                 "-Wl,--gc-sections", "-lm", "-o", str(elf)])
        assert r.returncode == 0, r.stderr
        return {ln.split()[-1] for ln in run(["arm-none-eabi-nm", str(elf)]).stdout.splitlines()
                if ln.split()[-2:-1] != ["U"]}

    linked, lite = linked_by(), linked_by("-DLITE_ONLY")
    assert {"travkan_features_classify_scan", "travkan_feat_run_f32"} <= linked
    assert not {"travkan_feat_run_f64", "travkan_features_classify_scan_f64", "travkan_features_f64"} & linked
    assert not sorted(s for s in linked if SOFT_DOUBLE.match(s)), "soft-float double code linked"
    assert "travkan_features_classify_scan" not in lite and "travkan_lite_f32_batch" in lite
    float_libm = re.compile(r"[a-z]+f")
    assert {s for s in linked if float_libm.fullmatch(s)} <= {"sqrtf"} | {s for s in lite if float_libm.fullmatch(s)}


@pytest.mark.parametrize("name", ["tkdef", "tkfullref"])
def test_cfeatures_embedded_selftest_passes(tmp_path, name):
    """-DNAME_FEATURES_WITH_SELFTEST: features.py's values for a fixed cloud, checked in C."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    src = emit(tmp_path, name, VARIANTS[name])
    up = name.upper()
    exe = tmp_path / f"{name}_selftest"
    r = run(["gcc", *FLAGS_PARITY, *STRICT, f"-D{up}_FEATURES_WITH_SELFTEST", f"-D{up}_FEATURES_SELFTEST_MAIN",
             str(src), "-lm", "-o", str(exe)])
    assert r.returncode == 0, r.stderr
    r = run([str(exe)])
    assert r.returncode == 0 and f"{name}_features selftest: ok, 6 cells" in r.stdout, r.stdout
    assert float(r.stdout.split()[-1]) < 1e-6
