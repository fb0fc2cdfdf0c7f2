#!/usr/bin/env python3
"""Firmware checks for travkan-codegen C artifacts (NAME.c + NAME.h).

Standard library only, so CI can run it on a bare machine before any venv exists.
Each check is one function returning `Result`s; `check_artifact` runs them all and
`main` prints a summary table, optionally writes the measured figures as JSON, and
exits non-zero on any failure. scripts/firmware_check.sh is the user entry point.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PROBES = Path(__file__).resolve().parent / "probes"  # the C programs the checks build around an artifact
sys.path.insert(0, str(Path(__file__).resolve().parent))
import cortexm  # noqa: E402
from toolparse import (  # noqa: E402
    deepest_chain,
    link_map_origins,
    memory_figures,
    objdump_frames,
    parse_callgraph,
    parse_nm,
    parse_size_sections,
    parse_stack_usage,
)

STRICT_WARNINGS = (
    "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-Wdouble-promotion",
    "-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes", "-Wvla",
)
PARITY_FLAGS = ("-ffp-contract=off",)  # never -ffast-math: it voids parity and the NaN policy
CXX_WARNINGS = ("-Wall", "-Wextra", "-Werror")
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g", "-O1")
M4_FLAGS = (
    "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Os",
    "-ffunction-sections", "-fdata-sections",
)
M4_LINK = ("--specs=nosys.specs", "-Wl,--gc-sections")

HEAP_FUNCTIONS = frozenset({
    "malloc", "calloc", "realloc", "free", "reallocarray", "aligned_alloc", "posix_memalign",
    "memalign", "valloc", "pvalloc", "strdup", "strndup",
})
# nm types of symbols that live in writable data: .data (D/d), .bss (B/b), common (C),
# small-data (G/g, S/s). Any of them is a mutable global (or a function-local static).
MUTABLE_NM_TYPES = frozenset("DdBbCGgSs")
# Code on Cortex-M4F's single-precision FPU must not pull in soft-float double helpers.
SOFT_DOUBLE = re.compile(
    r"^(__aeabi_(dadd|dsub|drsub|dmul|ddiv|dneg|dcmp\w+|cdcmp\w+|cdrcmp\w+|d2\w+|f2d|i2d|ui2d|l2d|ul2d)"
    r"|__(add|sub|mul|div|neg|extendsf|truncdf)\w*df\d?"
    r"|exp|expm1|tanh|sinh|cosh|sin|cos|tan|log|log1p|sqrt|pow|atan|atan2|floor|ceil|fmod)$"
)

FLASH_TARGETS = {"lite": 8 * 1024, "spline": 64 * 1024}
STACK_TARGET = 2 * 1024

PASS, FAIL, FLAG, SKIP = "PASS", "FAIL", "FLAG", "SKIP"
C_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class Result:
    check: str
    status: str
    detail: str = ""


@dataclass(frozen=True)
class Artifact:
    c: Path
    h: Path

    @property
    def name(self) -> str:
        return self.c.stem

    @property
    def upper(self) -> str:
        return self.name.upper()

    @property
    def form(self) -> str:
        """lite | spline | unknown: from a NAME_FORM macro or the provenance text, else the name."""
        text = self.h.read_text(errors="replace") + self.c.read_text(errors="replace")
        m = re.search(rf'#define\s+{self.upper}_FORM\s+"(lite|spline)"', text)
        m = m or re.search(r'\bform\s*[:=]\s*"?(lite|spline)\b', text, re.IGNORECASE)
        if m:
            return m.group(1).lower()
        for form in ("lite", "spline"):
            if form in self.name:
                return form
        return "unknown"

    @property
    def functions(self) -> list[str]:
        """Functions the header declares (self-test ones included), in order."""
        return self.declared(selftest=True)

    def declared(self, selftest: bool) -> list[str]:
        """Declared function names, comments and macros stripped; without the NAME_WITH_SELFTEST block unless asked."""
        text = re.sub(r"/\*.*?\*/", " ", self.h.read_text(errors="replace"), flags=re.DOTALL)
        if not selftest:
            text = re.sub(rf"#\s*ifdef\s+{self.upper}_WITH_SELFTEST\b.*?#\s*endif", " ", text, flags=re.DOTALL)
        text = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith("#"))
        return list(dict.fromkeys(re.findall(rf"\b({self.name}_\w+)\s*\(", text)))

    def single_precision(self) -> list[str]:
        """The declared functions a single-precision firmware links: all but the float64 ones (_f64)."""
        return [f for f in self.declared(selftest=False) if not re.search(r"_f64(_|$)", f)]

    @property
    def kind(self) -> str:
        """model (the NAME_f32_batch API: probed through it), fixed (a fixed-point model, export --precision
        fixed: probed through NAME_q_batch) or library (e.g. the feature extractor)."""
        if f"{self.name}_f32_batch" in self.functions:
            return "model"
        return "fixed" if f"{self.name}_q_batch" in self.functions else "library"

    @property
    def entry(self) -> str | None:
        """The one function a firmware links: NAME_f32_batch of a model, NAME_q_batch of a fixed one."""
        return {"model": f"{self.name}_f32_batch", "fixed": f"{self.name}_q_batch"}.get(self.kind)

    def header_int(self, suffix: str) -> int | None:
        m = re.search(rf"#define\s+{self.upper}_{suffix}\s+\(?(\d+)u?\)?", self.h.read_text(errors="replace"))
        return int(m.group(1)) if m else None


@dataclass
class Report:
    artifact: Artifact
    results: list[Result] = field(default_factory=list)
    figures: dict = field(default_factory=dict)
    cortex_m: list[dict] = field(default_factory=list)  # one dict per board and run (cortexm.check)
    m0plus: dict = field(default_factory=dict)  # a fixed-point model's Cortex-M0+ build (measure_m0plus)

    @property
    def ok(self) -> bool:
        return all(r.status != FAIL for r in self.results)


class CheckError(Exception):
    """A usage problem (bad path, no artifacts): one line, exit 2."""


# ---------------------------------------------------------------- discovery

def find_artifacts(paths: list[str]) -> list[Artifact]:
    """Every NAME.c with a NAME.h beside it, in the given dirs/files (default: generated/)."""
    if not paths:
        paths = [str(REPO / "generated")]
    found: list[Artifact] = []
    for raw in paths:
        p = Path(raw).resolve()
        if p.is_dir():
            found += [Artifact(c, c.with_suffix(".h")) for c in sorted(p.glob("*.c")) if c.with_suffix(".h").is_file()]
        elif p.suffix == ".c" and p.is_file():
            if not p.with_suffix(".h").is_file():
                raise CheckError(f"{p}: no matching header {p.with_suffix('.h').name} beside it")
            found.append(Artifact(p, p.with_suffix(".h")))
        else:
            raise CheckError(f"{p}: not a directory or an existing .c file")
    for a in found:
        if not C_IDENT.match(a.name):
            raise CheckError(f"{a.c}: file name {a.name!r} is not a C identifier, so it cannot be the artifact NAME")
    if not found:
        raise CheckError(f"{', '.join(paths)}: no NAME.c with a matching NAME.h found")
    return found


# ---------------------------------------------------------------- helpers

def have(tool: str) -> bool:
    return shutil.which(tool) is not None


def run(cmd: list[str], cwd: Path, timeout: float = 120, stdin: str = "",
        env: dict | None = None) -> subprocess.CompletedProcess:
    """Run to completion; a hang becomes exit 124 with a message instead of an exception."""
    try:
        return subprocess.run(cmd, cwd=cwd, input=stdin, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired as exc:
        return subprocess.CompletedProcess(cmd, 124, exc.stdout or "", f"timed out after {timeout:.0f} s")


def tail(proc: subprocess.CompletedProcess, lines: int = 6) -> str:
    text = (proc.stderr or "") + (proc.stdout or "")
    return " | ".join(text.strip().splitlines()[-lines:])


def missing(check: str, *tools: str) -> Result | None:
    absent = [t for t in tools if not have(t)]
    if absent:
        return Result(check, SKIP, f"{', '.join(absent)} not found (scripts/firmware_check.sh --install)")
    return None


def selftest_defines(a: Artifact, main: bool = True) -> list[str]:
    flags = [f"-D{a.upper}_WITH_SELFTEST"]
    return flags + [f"-D{a.upper}_SELFTEST_MAIN"] if main else flags


def probe_defines(a: Artifact, functions: list[str]) -> list[str] | str:
    """-D flags pointing a probe (probes/probe.h) at the artifact; an error text when a model has no N_IN."""
    flags = [f'-DPROBE_HEADER="{a.h.name}"', f"-DPROBE_NAME={a.name}"]
    if a.kind == "library":
        return flags + ["-DPROBE_FUNCTIONS=" + " ".join(f"PROBE_REF({f})" for f in functions)]
    n_in, n_out = a.header_int("N_IN"), a.header_int("N_OUT") or 2
    if n_in is None:
        return f"{a.h.name}: no #define {a.upper}_N_IN"
    return flags + [f"-DPROBE_N_IN={n_in}", f"-DPROBE_N_OUT={n_out}"] + (["-DPROBE_FIXED"] if a.kind == "fixed" else [])


def compile_obj(cc: str, a: Artifact, out: Path, flags: list[str] | tuple[str, ...]) -> subprocess.CompletedProcess:
    return run([cc, *flags, "-I", str(a.h.parent), "-c", str(a.c), "-o", str(out)], cwd=out.parent)


def nm_symbols(obj: Path, nm: str = "nm") -> list[tuple[str, str]]:
    """(name, type) pairs of `nm -P obj`."""
    proc = run([nm, "-P", str(obj)], cwd=obj.parent)
    if proc.returncode != 0:
        raise RuntimeError(f"{nm} {obj}: {tail(proc)}")
    return parse_nm(proc.stdout)


# ---------------------------------------------------------------- host checks

def check_strict(a: Artifact, work: Path, cc: str, opt: str) -> Result:
    """Strict warnings, library build and self-test build (with its main), both -Werror."""
    name = f"strict {cc} {opt}"
    if (r := missing(name, cc)):
        return r
    for label, extra in (("lib", []), ("selftest", selftest_defines(a))):
        out = work / f"strict_{cc}_{opt.lstrip('-')}_{label}.o"
        proc = compile_obj(cc, a, out, [*STRICT_WARNINGS, *PARITY_FLAGS, opt, *extra])
        if proc.returncode != 0:
            return Result(name, FAIL, f"{label} build: {tail(proc)}")
    return Result(name, PASS, "lib + selftest builds, -Werror")


def check_cxx_header(a: Artifact, work: Path, cxx: str = "g++", cc: str = "gcc") -> Result:
    """The header parses as C++ and its extern "C" guards let a C++ caller link the C object."""
    name = f"header as C++ ({cxx})"
    if (r := missing(name, cxx, cc)):
        return r
    for extra in ([], selftest_defines(a, main=False)):
        proc = run([cxx, "-x", "c++", "-fsyntax-only", *CXX_WARNINGS, *extra, str(a.h)], cwd=work)
        if proc.returncode != 0:
            return Result(name, FAIL, f"-fsyntax-only {' '.join(extra)}: {tail(proc)}")
    obj = work / "cxx_link_c.o"
    proc = compile_obj(cc, a, obj, ["-std=c99", "-O2", *PARITY_FLAGS, *selftest_defines(a, main=False)])
    if proc.returncode != 0:
        return Result(name, FAIL, f"C object: {tail(proc)}")
    defines = probe_defines(a, a.functions)
    if isinstance(defines, str):
        return Result(name, FAIL, defines)
    exe = work / "cxx_link"
    proc = run([cxx, *CXX_WARNINGS, *selftest_defines(a, main=False), *defines, "-I", str(a.h.parent),
                str(PROBES / "cxx_caller.cpp"), str(obj), "-lm", "-o", str(exe)], cwd=work)
    if proc.returncode != 0:
        return Result(name, FAIL, f"C++ caller does not link (extern \"C\" guards?): {tail(proc)}")
    proc = run([str(exe)], cwd=work)
    if proc.returncode != 0:
        return Result(name, FAIL, f"C++ caller exited {proc.returncode}: {tail(proc)}")
    return Result(name, PASS, f"-fsyntax-only -Wall -Wextra -Werror; C++ caller of {len(a.functions)} declared"
                              " functions links and runs")


def check_symbols(a: Artifact, work: Path, cc: str = "gcc") -> list[Result]:
    """nm on -O0/-O2 library and self-test objects: no heap, only NAME_ symbols, no writable data."""
    names = ("no heap (nm)", "symbols prefixed by NAME_", "no mutable globals (nm)")
    if (r := missing(names[0], cc, "nm")):
        return [Result(n, SKIP, r.detail) for n in names]
    heap, unprefixed, mutable, imports = set(), set(), set(), set()
    for opt in ("-O0", "-O2"):
        for label, extra in (("lib", []), ("selftest", selftest_defines(a, main=False))):
            obj = work / f"nm_{opt.lstrip('-')}_{label}.o"
            proc = compile_obj(cc, a, obj, ["-std=c99", opt, *PARITY_FLAGS, *extra])
            if proc.returncode != 0:
                return [Result(n, FAIL, f"{label} {opt} build: {tail(proc)}") for n in names]
            for sym, typ in nm_symbols(obj):
                if typ in "Uw":
                    imports.add(sym)
                    if sym in HEAP_FUNCTIONS:
                        heap.add(sym)
                elif typ.isupper() and not sym.startswith(a.name + "_"):
                    unprefixed.add(f"{sym} ({typ})")
                if typ in MUTABLE_NM_TYPES:
                    mutable.add(f"{sym} ({typ})")
    macros = set(re.findall(r"^\s*#\s*define\s+([A-Za-z_]\w*)", a.h.read_text(errors="replace"), re.MULTILINE))
    bad_macros = sorted(m for m in macros if not m.startswith((a.upper + "_", a.name + "_")))
    results = [
        Result(names[0], FAIL if heap else PASS, f"imports {', '.join(sorted(heap))}" if heap
               else f"imports: {', '.join(sorted(imports)) or 'none'}"),
        Result(names[1], FAIL if unprefixed or bad_macros else PASS,
               "; ".join(filter(None, [
                   f"unprefixed symbols: {', '.join(sorted(unprefixed))}" if unprefixed else "",
                   f"unprefixed header macros: {', '.join(bad_macros)}" if bad_macros else "",
               ])) or f"all external symbols and header macros start with {a.name}_/{a.upper}_"),
        Result(names[2], FAIL if mutable else PASS,
               f"writable data: {', '.join(sorted(mutable))}" if mutable else "no D/d/B/b/C/G/S symbols"),
    ]
    return results


def eval_cells(a: Artifact) -> str | None:
    """stdin for `selftest --eval` (edge rows: zeros, NaN, +-Inf, +-huge, denormal), if the main has it."""
    if "--eval" not in a.c.read_text(errors="replace"):
        return None
    n = a.header_int("N_IN") or 1
    specials = ["nan", "inf", "-inf", "1e30", "-1e30", "4.9e-324", "-0.0"]
    rows = [["0"] * n, ["nan"] * n, [specials[i % len(specials)] for i in range(n)], ["1e300", "-1e300"] * (n // 2) + ["3"] * (n % 2)]
    return "\n".join(" ".join(r) for r in rows) + "\n"


def run_selftest(cmd: list[str], a: Artifact, work: Path, env: dict | None = None) -> tuple[subprocess.CompletedProcess, str]:
    """The self-test main, then (when it offers it) `--eval` on edge rows: (failing or last proc, summary line)."""
    proc = run(cmd, work, env=env)
    first = (proc.stdout.strip().splitlines() or [""])[0]
    cells = eval_cells(a)
    if proc.returncode != 0 or cells is None:
        return proc, first
    ev = run(cmd + ["--eval"], work, stdin=cells, env=env)
    n_lines = len(ev.stdout.strip().splitlines())
    if ev.returncode == 0 and n_lines != cells.count("\n"):
        ev = subprocess.CompletedProcess(ev.args, 1, ev.stdout, f"--eval printed {n_lines} lines for {cells.count(chr(10))} cells")
    return ev, first + ("; --eval on NaN/Inf/huge rows ok" if ev.returncode == 0 else "")


def check_selftest_native(a: Artifact, work: Path, cc: str = "gcc") -> Result:
    name = "self-test native -O2"
    if (r := missing(name, cc)):
        return r
    exe = work / "selftest_native"
    proc = run([cc, "-std=c99", "-O2", *PARITY_FLAGS, *selftest_defines(a), "-I", str(a.h.parent), str(a.c),
                "-lm", "-o", str(exe)], cwd=work)
    if proc.returncode != 0:
        return Result(name, FAIL, f"build: {tail(proc)}")
    proc, first = run_selftest([str(exe)], a, work)
    return Result(name, PASS if proc.returncode == 0 else FAIL, first if proc.returncode == 0 else
                  f"exit {proc.returncode}: {tail(proc)}")


def check_sanitizers(a: Artifact, work: Path, cc: str = "gcc") -> Result:
    """ASan + UBSan, no recovery: any memory or UB error aborts the self-test main."""
    name = f"ASan+UBSan self-test ({cc})"
    if (r := missing(name, cc)):
        return r
    exe = work / "selftest_asan"
    proc = run([cc, "-std=c99", *SANITIZE, *PARITY_FLAGS, *selftest_defines(a), "-I", str(a.h.parent),
                str(a.c), "-lm", "-o", str(exe)], cwd=work)
    if proc.returncode != 0:
        return Result(name, FAIL, f"build: {tail(proc)}")
    env = dict(os.environ, UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    proc, first = run_selftest([str(exe)], a, work, env)
    note = ""
    if proc.returncode != 0 and "LeakSanitizer has encountered a fatal error" in proc.stderr:
        # LSan cannot run under some ptrace-restricted containers; the heap is checked by nm anyway.
        env["ASAN_OPTIONS"] = "detect_leaks=0"
        proc, first = run_selftest([str(exe)], a, work, env)
        note = " (LeakSanitizer unavailable here: detect_leaks=0)"
    if proc.returncode != 0:
        report = [ln.strip() for ln in proc.stderr.splitlines()
                  if re.search(r"runtime error|ERROR: AddressSanitizer|SUMMARY:", ln)]
        return Result(name, FAIL, f"exit {proc.returncode}: {' | '.join(report[:3]) or tail(proc)}")
    return Result(name, PASS, first + note)


def check_aarch64(a: Artifact, work: Path) -> Result:
    """Static aarch64 build of the self-test main, run under qemu-aarch64."""
    name = "aarch64 self-test (qemu)"
    cc = "aarch64-linux-gnu-gcc"
    if (r := missing(name, cc, "qemu-aarch64")):
        return r
    exe = work / "selftest_aarch64"
    proc = run([cc, *STRICT_WARNINGS, "-O2", *PARITY_FLAGS, "-static", *selftest_defines(a), "-I",
                str(a.h.parent), str(a.c), "-lm", "-o", str(exe)], cwd=work)
    if proc.returncode != 0:
        return Result(name, FAIL, f"build: {tail(proc)}")
    proc, first = run_selftest(["qemu-aarch64", str(exe)], a, work)
    if proc.returncode != 0:
        return Result(name, FAIL, f"exit {proc.returncode}: {tail(proc)}")
    return Result(name, PASS, first)


# ---------------------------------------------------------------- Cortex-M4F

def section_sizes(elf_or_obj: Path, size_tool: str = "arm-none-eabi-size") -> dict[str, int]:
    proc = run([size_tool, "-A", str(elf_or_obj)], cwd=elf_or_obj.parent)
    if proc.returncode != 0:
        raise RuntimeError(f"{size_tool} {elf_or_obj}: {tail(proc)}")
    return parse_size_sections(proc.stdout)


def entry_stacks(obj: Path, nm_tool: str = "nm") -> dict[str, int]:
    """Own-code worst-case stack of every exported function of `obj` (needs its .su and .ci beside it)."""
    ci = obj.with_suffix(".ci")
    if not ci.is_file():
        su = parse_stack_usage(obj.with_suffix(".su").read_text()) if obj.with_suffix(".su").is_file() else {}
        return {f: b for f, (b, _) in su.items()}
    nodes, edges = parse_callgraph(ci.read_text())
    entries = [sym for sym, typ in nm_symbols(obj, nm_tool) if typ == "T" and sym in nodes]
    return {e: deepest_chain(e, nodes, edges)[0] for e in sorted(entries)}


def check_stack_declared(a: Artifact, work: Path, cc: str = "gcc") -> Result:
    """The header's NAME_STACK_BYTES bounds every entry point's stack on the host (gcc -O2)."""
    name = "stack <= NAME_STACK_BYTES (host)"
    if (r := missing(name, cc, "nm")):
        return r
    d = work / "host_stack"
    d.mkdir(exist_ok=True)
    obj = d / f"{a.name}.o"
    callgraph = ["-fcallgraph-info=su"] if _supports(cc, "-fcallgraph-info=su", d) else []
    proc = compile_obj(cc, a, obj, ["-std=c99", "-O2", *PARITY_FLAGS, "-fstack-usage", *callgraph])
    if proc.returncode != 0:
        return Result(name, FAIL, f"build: {tail(proc)}")
    try:
        stacks = entry_stacks(obj)
    except ValueError as exc:
        return Result(name, FAIL, str(exc))
    worst = max(stacks, key=lambda f: stacks[f], default=None)
    if worst is None:
        return Result(name, FAIL, "no exported functions found")
    declared = a.header_int("STACK_BYTES")
    text = f"deepest entry {worst}: {stacks[worst]} B"
    if declared is None:
        return Result(name, FLAG, f"{a.h.name} has no {a.upper}_STACK_BYTES; {text}")
    ok = stacks[worst] <= declared
    return Result(name, PASS if ok else FLAG, f"{text} {'<=' if ok else '>'} {a.upper}_STACK_BYTES={declared}")


M4_CHECKS = ("Cortex-M4F build + link", "M4F flash target", "M4F stack target", "M4F f32 path single precision")
ARM = {"cc": "arm-none-eabi-gcc", "size": "arm-none-eabi-size", "nm": "arm-none-eabi-nm", "objdump": "arm-none-eabi-objdump"}


PROBE_MAINS = {"model": "link_model.c", "fixed": "link_fixed.c", "library": "link_library.c"}


def m4_build(a: Artifact, m4: Path, cflags: tuple[str, ...] = M4_FLAGS) -> tuple[Path, dict[str, Path]] | str:
    """Strict cross-compile of NAME.o (.su/.ci beside it) and the two probe links; an error text on failure.
    ``cflags``: the core's code generation (the Cortex-M4F's by default)."""
    obj = m4 / f"{a.name}.o"
    callgraph = ["-fcallgraph-info=su"] if _supports(ARM["cc"], "-fcallgraph-info=su", m4) else []
    proc = compile_obj(ARM["cc"], a, obj, [*STRICT_WARNINGS, *PARITY_FLAGS, *cflags, "-fstack-usage", *callgraph])
    if proc.returncode != 0:
        return f"cross-compile: {tail(proc)}"
    defines = probe_defines(a, a.single_precision())
    if isinstance(defines, str):
        return defines
    main_c = PROBES / PROBE_MAINS[a.kind]
    elves = {}
    for label, extra in (("baseline", []), ("model", ["-DPROBE_CALL"])):
        elf = m4 / f"{label}.elf"
        proc = run([ARM["cc"], *cflags, *M4_LINK, f"-Wl,-Map={label}.map", *extra, *defines, "-I", str(a.h.parent),
                    str(main_c), str(obj), "-lm", "-o", str(elf)], cwd=m4)
        if proc.returncode != 0:
            return f"link ({label}): {tail(proc)}"
        elves[label] = elf
    return obj, elves


def m4_sizes(a: Artifact, obj: Path, elves: dict[str, Path]) -> dict:
    """Object, linked, baseline and model (= linked - baseline) memory figures, the model split by origin."""
    obj_mem = memory_figures(section_sizes(obj, ARM["size"]))
    linked = memory_figures(section_sizes(elves["model"], ARM["size"]))
    base = memory_figures(section_sizes(elves["baseline"], ARM["size"]))
    model: dict = {k: linked[k] - base[k] for k in linked}
    model["by_origin"] = link_map_origins(elves["model"].with_suffix(".map").read_text(), a.name)
    return {"object": obj_mem, "linked": linked, "baseline": base, "model_linked": model}


def m4_stack(a: Artifact, obj: Path, elf: Path) -> dict:
    """Own-code chain from .su/.ci, libm-inclusive chain from the linked ELF's disassembly; raises on recursion."""
    su_path, ci_path = obj.with_suffix(".su"), obj.with_suffix(".ci")
    su = parse_stack_usage(su_path.read_text()) if su_path.is_file() else {}
    roots = [a.entry] if a.entry else a.single_precision()
    stack: dict = {"per_function": {f: b for f, (b, _) in sorted(su.items())},
                   "dynamic": sorted(f for f, (_, kind) in su.items() if not kind.startswith("static")),
                   "declared": a.header_int("STACK_BYTES")}
    if ci_path.is_file():
        graph = parse_callgraph(ci_path.read_text())
        own, chain, external = max((deepest_chain(r, *graph) for r in roots), key=lambda c: c[0])
        stack.update(root=chain[0], own=own, chain=chain, unmeasured_callees=sorted(external),
                     method="sum of -fstack-usage frames along the deepest -fcallgraph-info chain")
    else:
        own = max((b for b, _ in su.values()), default=0)
        stack.update(root=roots[0], own=own, chain=[], unmeasured_callees=[],
                     method="largest single -fstack-usage frame (no -fcallgraph-info: chains not summed)")
    stack["entries"] = entry_stacks(obj, ARM["nm"])
    dis = run([ARM["objdump"], "-d", "--no-show-raw-insn", str(elf)], cwd=elf.parent)
    if dis.returncode == 0:
        frames = objdump_frames(dis.stdout)
        whole, whole_chain, _ = max((deepest_chain(r, *frames) for r in roots), key=lambda c: c[0])
        stack.update(linked_total=whole, linked_chain=whole_chain,
                     linked_method="objdump prologues (push/vpush/sub sp) along bl edges of the linked ELF, libm included")
    stack["total"] = max(own, stack.get("linked_total", own))
    return stack


def arm_measure(a: Artifact, out: Path, names: tuple[str, ...], cflags: tuple[str, ...]):
    """Build (m4_build), sizes and stack of one Arm core's build in ``out``: (elves, figures, stack), or
    (results, figures) to return at once -- every check SKIP for a missing tool, its build FAIL."""
    if (r := missing(names[0], *ARM.values())):
        return [Result(n, SKIP, r.detail) for n in names], {}
    out.mkdir(exist_ok=True)
    built = m4_build(a, out, cflags)
    if isinstance(built, str):
        return [Result(names[0], FAIL, built)], {}
    obj, elves = built
    figures = m4_sizes(a, obj, elves)
    try:
        stack = m4_stack(a, obj, elves["model"])
    except ValueError as exc:  # recursion: no static bound
        return [Result(names[0], FAIL, str(exc))], figures
    return elves, figures, stack


def measure_m4(a: Artifact, work: Path, strict_size: bool = False) -> tuple[list[Result], dict]:
    """Cortex-M4F: strict cross-compile, object and linked flash/RAM, worst-case stack of the f32 path."""
    names = M4_CHECKS
    measured = arm_measure(a, work / "m4", names, M4_FLAGS)
    if isinstance(measured[0], list):
        return measured
    elves, figures, stack = measured
    new_syms = ({s for s, _ in nm_symbols(elves["model"], ARM["nm"])}
                - {s for s, _ in nm_symbols(elves["baseline"], ARM["nm"])})
    soft_double = sorted((s for s in new_syms if SOFT_DOUBLE.match(s)), key=lambda s: (s.startswith("_"), s))
    target = FLASH_TARGETS.get(a.form) if a.kind == "model" else None
    figures.update(kind=a.kind, stack=stack, targets={"flash": target, "stack": STACK_TARGET}, form=a.form,
                   libm_linked=sorted(s for s in new_syms if re.match(r"^[a-z]\w*f$", s) and not s.startswith(a.name)))
    model, flag = figures["model_linked"], FAIL if strict_size else FLAG
    probe = a.entry.removeprefix(a.name + "_") if a.entry else "every declared function but the _f64 ones"
    results = [Result(names[0], PASS, f"obj flash {figures['object']['flash']} B (all entry points); linked {probe}:"
                      f" +{model['flash']} B flash, +{model['ram']} B RAM over an empty main"
                      f" ({figures['linked']['flash']} B total)")]
    if a.kind == "fixed":
        results.append(Result(names[1], PASS, f"fixed-point: {model['flash']} B, its flash target is the Cortex-M0+"
                                              " compact build's (m0plus)"))
    elif a.kind != "model":
        results.append(Result(names[1], PASS, f"library artifact, no flash target; {model['flash']} B"))
    elif target is None:
        results.append(Result(names[1], FLAG, f"form unknown, no target; model flash {model['flash']} B"))
    else:
        ok = model["flash"] <= target
        results.append(Result(names[1], PASS if ok else flag,
                              f"{a.form}: {model['flash']} B {'<=' if ok else '>'} target {target} B"))
    results.append(_m4_stack_result(a, stack, flag))
    results.append(Result(names[3], flag if soft_double else PASS,
                          f"soft-double code linked ({len(soft_double)}): {', '.join(soft_double[:8])}"
                          f"{', ...' if len(soft_double) > 8 else ''}" if soft_double
                          else "no double-precision helpers or double libm linked"))
    return results, figures


# ---------------------------------------------------------------- Cortex-M0+ (a fixed-point model)

M0_CHECKS = ("Cortex-M0+ build + link", "M0+ flash target", "M0+ integer only (nm)", "M0+ stack <= NAME_STACK_BYTES")
M0_FLAGS = ("-mcpu=cortex-m0plus", "-mthumb", "-Os", "-ffunction-sections", "-fdata-sections")
M0_FLASH_TARGET = 8 * 1024
# single- or double-precision soft-float helpers, or a libm function in either precision
FLOAT_CODE = re.compile(r"^(__aeabi_([fd]\w+|[ilu]+2[fd])|__\w*[sd]f\w*|"
                        r"(exp|expm1|tanh|sinh|cosh|sin|cos|tan|log|log1p|sqrt|pow|atan|atan2|floor|ceil|fmod"
                        r"|round|trunc|fabs|ldexp|frexp)f?)$")


def measure_m0plus(a: Artifact, work: Path, strict_size: bool = False) -> tuple[list[Result], dict]:
    """A fixed-point model on the Cortex-M0+ (Armv6-M: no FPU, no 32 x 32 -> 64 multiply): its compact
    build (-DNAME_COMPACT -Os) linked through NAME_q_batch alone; flash against M0_FLASH_TARGET, no
    floating-point code at all (nm of what the link adds), the deepest stack against NAME_STACK_BYTES."""
    if a.kind != "fixed":
        return [], {}
    names = M0_CHECKS
    measured = arm_measure(a, work / "m0plus", names, (*M0_FLAGS, f"-D{a.upper}_COMPACT"))
    if isinstance(measured[0], list):
        return measured
    elves, figures, stack = measured
    added = ({s for s, _ in nm_symbols(elves["model"], ARM["nm"])} - {s for s, _ in nm_symbols(elves["baseline"], ARM["nm"])})
    floats = sorted(s for s in added if FLOAT_CODE.match(s))
    helpers = sorted(s for s in added if not s.startswith((a.name + "_", ".")))
    model, flag = figures["model_linked"], FAIL if strict_size else FLAG
    figures.update(stack=stack, float_symbols=floats, helpers=helpers, flags=[*M0_FLAGS, f"-D{a.upper}_COMPACT"],
                   targets={"flash": M0_FLASH_TARGET, "stack": stack["declared"]})
    ok_flash = model["flash"] <= M0_FLASH_TARGET
    declared = stack["declared"]
    ok_stack = declared is not None and 0 <= stack["total"] <= declared and not stack["dynamic"]
    results = [
        Result(names[0], PASS, f"-DNAME_COMPACT -Os; linked q_batch: +{model['flash']} B flash, +{model['ram']} B RAM"
                               f" over an empty main (library helpers: {', '.join(helpers) or 'none'})"),
        Result(names[1], PASS if ok_flash else flag,
               f"{model['flash']} B {'<=' if ok_flash else '>'} target {M0_FLASH_TARGET} B"),
        Result(names[2], FAIL if floats else PASS, f"float code linked: {', '.join(floats)}" if floats
               else "no __aeabi_f*/__aeabi_d*, soft-float or libm symbol linked"),
        Result(names[3], PASS if ok_stack else flag,
               f"{stack['root']}: {stack['total']} B ({' > '.join(stack.get('linked_chain') or stack['chain'])}) "
               f"{'<=' if ok_stack else '>'} {a.upper}_STACK_BYTES={declared}"),
    ]
    return results, figures


def _m4_stack_result(a: Artifact, stack: dict, flag: str) -> Result:
    own, total = stack["own"], stack["total"]
    notes = [f"own code {own} B (-fstack-usage chain)"]
    if "linked_total" in stack:
        notes.append(f"with libm {stack['linked_total']} B (objdump, {' > '.join(stack['linked_chain'])})")
    elif stack["unmeasured_callees"]:
        notes.append(f"+ unmeasured callees: {', '.join(stack['unmeasured_callees'])}")
    if stack["dynamic"]:
        notes.append(f"dynamic frames: {', '.join(stack['dynamic'])}")
    deepest_entry = max([own, *stack["entries"].values()])
    if stack["declared"] is not None and deepest_entry > stack["declared"]:
        notes.append(f"own chain of an entry point ({deepest_entry} B) exceeds {a.upper}_STACK_BYTES={stack['declared']}")
    ok = 0 <= total <= STACK_TARGET and not stack["dynamic"]  # NAME_STACK_BYTES itself: the host "stack" check
    return Result(M4_CHECKS[2], PASS if ok else flag,
                  f"{stack['root']}: {total} B ({'<=' if ok else '>'} {STACK_TARGET} B); " + "; ".join(notes))


def _supports(cc: str, flag: str, work: Path) -> bool:
    return run([cc, flag, "-c", str(PROBES / "flag.c"), "-o", str(work / "probe_flag.o")], cwd=work).returncode == 0


# ---------------------------------------------------------------- driver

CHECKS = ("strict", "cxx", "symbols", "stack", "selftest", "sanitizers", "m4", "m0plus", "aarch64", "cortex-m")


def check_artifact(a: Artifact, work: Path, only: tuple[str, ...] = CHECKS, strict_size: bool = False,
                   cm: "cortexm.Context | None" = None) -> Report:
    """Every check in `only`; `cm` (the other artifacts, the scan) for the Cortex-M runs."""
    rep = Report(a)
    if "strict" in only:
        rep.results += [check_strict(a, work, cc, opt) for cc in ("gcc", "clang") for opt in ("-O0", "-O2")]
    if "cxx" in only:
        rep.results.append(check_cxx_header(a, work))
    if "symbols" in only:
        rep.results += check_symbols(a, work)
    if "stack" in only:
        rep.results.append(check_stack_declared(a, work))
    if "selftest" in only:
        rep.results.append(check_selftest_native(a, work))
    if "sanitizers" in only:
        rep.results.append(check_sanitizers(a, work))
    if "m4" in only:
        results, rep.figures = measure_m4(a, work, strict_size)
        rep.results += results
    if "m0plus" in only:
        results, rep.m0plus = measure_m0plus(a, work, strict_size)
        rep.results += results
    if "aarch64" in only:
        rep.results.append(check_aarch64(a, work))
    if "cortex-m" in only:
        results, rep.cortex_m = cortexm.check(a, work, cm or cortexm.Context([a], None, work, sys.modules[__name__]))
        rep.results += results
    return rep


def tool_versions() -> dict[str, str]:
    out = {}
    for tool in ("gcc", "clang", "g++", "arm-none-eabi-gcc", "aarch64-linux-gnu-gcc", "qemu-aarch64"):
        if have(tool):
            proc = subprocess.run([tool, "--version"], capture_output=True, text=True)
            out[tool] = (proc.stdout.splitlines() or [""])[0].strip()
    return out


def summary(reports: list[Report]) -> str:
    lines = []
    w = max(len("artifact"), *(len(r.artifact.name) for r in reports))
    for rep in reports:
        for res in rep.results:
            lines.append(f"{rep.artifact.name:<{w}}  {res.check:<30} {res.status:<4}  {res.detail}")
    lines.append("")
    lines.append(f"{'artifact':<{w}}  {'form':<7} {'obj flash':>9} {'fw flash':>8} {'own':>7} {'libm':>6} {'fw RAM':>6}"
                 f" {'stack':>6}  targets")
    for rep in reports:
        f = rep.figures
        if not f:
            lines.append(f"{rep.artifact.name:<{w}}  (no Cortex-M4F figures)")
            continue
        m, s = f["model_linked"], f["stack"]
        tgt = f["targets"]["flash"]
        origin = m.get("by_origin", {})
        form = f["form"] if f["kind"] == "model" else f["kind"]
        lines.append(f"{rep.artifact.name:<{w}}  {form:<7} {f['object']['flash']:>9} {m['flash']:>8}"
                     f" {origin.get('model', 0):>7} {origin.get('libm.a', 0):>6} {m['ram']:>6}"
                     f" {s['total']:>6}  {f'flash <= {tgt} B' if tgt else 'no flash target'}, stack <= {STACK_TARGET} B")
    lines.append("(bytes. obj: the whole object, f64 too. fw: a linked main calling only NAME_f32_batch (a library: all its"
                 " functions\n but the _f64 ones) minus an empty main, -Os --gc-sections; own/libm: its flash from NAME.o /"
                 " libm.a (link map);\n stack: deepest call chain from NAME_f32_batch (a library: from any of those), libm"
                 " included)")
    cm = [f for rep in reports for f in rep.cortex_m]
    if cm:
        lines.append("")
        lines.append("Cortex-M boards under qemu-system-arm -icount shift=0 (instruction counts, a proxy for cycles;"
                     " flash: the artifacts' code and data with the libraries they pull in):")
        lines += cortexm.summary_lines(cm)
    return "\n".join(lines)


def headline(rep: Report) -> dict:
    """The figures RESULTS.md quotes (bytes), flat; empty when the Cortex-M4F check did not run."""
    f = rep.figures
    if not f:
        return {}
    m, st = f["model_linked"], f["stack"]
    tgt = f["targets"]["flash"]
    return {
        "form": f["form"], "flash_object": f["object"]["flash"], "ram_object": f["object"]["ram"],
        "flash_fw": m["flash"], "flash_own": m.get("by_origin", {}).get("model", 0),
        "flash_libm": m.get("by_origin", {}).get("libm.a", 0), "ram_fw": m["ram"],
        "stack_fw": st["total"], "stack_own": st["own"], "stack_root": st["root"], "stack_declared": st.get("declared"),
        "flash_target": tgt, "stack_target": STACK_TARGET,
        "flash_target_met": tgt is not None and m["flash"] <= tgt, "stack_target_met": 0 <= st["total"] <= STACK_TARGET,
    }


def to_json(reports: list[Report], ok: bool) -> dict:
    return {
        "format": "travkan-codegen/firmware-check/1",
        "ok": ok,
        "tools": tool_versions(),
        "flags": {"strict": list(STRICT_WARNINGS), "parity": list(PARITY_FLAGS), "m4": list(M4_FLAGS),
                  "m4_link": list(M4_LINK)},
        "artifacts": [{
            "name": r.artifact.name,
            "c": os.path.relpath(r.artifact.c, REPO) if r.artifact.c.is_relative_to(REPO) else str(r.artifact.c),
            "form": r.artifact.form,
            "ok": r.ok,
            "checks": [asdict(x) for x in r.results],
            "summary": headline(r),
            "m4": r.figures,
            "cortex_m": r.cortex_m,
            "m0plus": r.m0plus,
        } for r in reports],
        "cortex_m": [f for r in reports for f in r.cortex_m],
    }


def write_json_atomic(path: Path, obj: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(obj, fh, indent=1, sort_keys=True)
            fh.write("\n")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="firmware_check.sh", description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="*", help="artifact dirs or NAME.c files (default: generated/)")
    ap.add_argument("--json", type=Path, help="write the measured figures here (for RESULTS.md)")
    ap.add_argument("--strict-size", action="store_true", help="missed flash/stack targets and flags are failures")
    ap.add_argument("--allow-missing", action="store_true", help="a missing tool skips its check instead of failing")
    ap.add_argument("--only", default=",".join(CHECKS), help=f"comma-separated subset of {','.join(CHECKS)}")
    ap.add_argument("--keep", type=Path, help="keep build products under this directory")
    ap.add_argument("--scan", type=Path, help="cortex-m: the scan its runs embed (KITTI .bin, x y z remission "
                    "float32; default: the shared KITTI frame 0 where present, else a synthetic scan)")
    ap.add_argument("--boards", default=",".join(b.key for b in cortexm.BOARDS),
                    help=f"cortex-m: comma-separated subset of {','.join(b.key for b in cortexm.BOARDS)}")
    args = ap.parse_args(argv)
    only = tuple(s for s in args.only.split(",") if s)
    if bad := [s for s in only if s not in CHECKS]:
        print(f"firmware_check: error: --only: unknown check(s) {', '.join(bad)}", file=sys.stderr)
        return 2
    boards = tuple(b for b in cortexm.BOARDS if b.key in args.boards.split(","))
    if bad := [k for k in args.boards.split(",") if k not in {b.key for b in cortexm.BOARDS}]:
        print(f"firmware_check: error: --boards: unknown board(s) {', '.join(bad)}", file=sys.stderr)
        return 2
    scan = args.scan if args.scan is not None else (cortexm.DEFAULT_SCAN if cortexm.DEFAULT_SCAN.is_file() else None)
    if scan is not None and (not scan.is_file() or scan.stat().st_size == 0 or scan.stat().st_size % 16):
        print(f"firmware_check: error: --scan {scan}: not a file of float32 x, y, z, remission records", file=sys.stderr)
        return 2
    try:
        artifacts = find_artifacts(args.paths)
    except CheckError as exc:
        print(f"firmware_check: error: {exc}", file=sys.stderr)
        return 2
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="tk-firmware-"))
    try:
        reports = []
        cm = cortexm.Context(artifacts, scan, root, sys.modules[__name__], boards)
        for a in artifacts:
            work = root / a.name
            work.mkdir(parents=True, exist_ok=True)
            reports.append(check_artifact(a, work, only, args.strict_size, cm))
    finally:
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    print(summary(reports))
    skipped = any(r.status == SKIP for rep in reports for r in rep.results)
    ok = all(rep.ok for rep in reports) and (args.allow_missing or not skipped)
    if args.json:
        write_json_atomic(args.json, to_json(reports, ok))
    if skipped and not args.allow_missing:
        print("firmware_check: tools missing (SKIP above): run with --install, or --allow-missing", file=sys.stderr)
    print(f"firmware_check: {'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
