"""The Cortex-M check of scripts/firmware_check.sh (`--only cortex-m`): every artifact built bare
metal for the QEMU models of the Arm MPS2 boards and run there under `qemu-system-arm -icount
shift=0`, where each instruction takes 1 ns of virtual time, so the boards' SysTick (the 25 MHz core
clock) counts 40 instructions a tick: instruction counts, a proxy for cycles.

Per board and artifact: the artifact's self-test, then each timed run (a `Bench`) that applies to
it, built from scripts/firmware/probes/cortex_m/ and the board support of
examples/firmware/cortex-m/board/: a model's batch call over the cells of a real scan (its feature
table, embedded; a fixed-point model's as zq codes), the feature extractor's whole-scan path on the
real scan and its hostile scans.
Each run is also built for the host, and its result bits (hashes of every output) must equal the
emulated core's.  A new artifact kind adds a Bench to BENCHES (the fixed-point model's is "fixed"),
a new core a Board to BOARDS (the build-only Cortex-M0+ is fwcheck's m0plus check).

Standard library only, like fwcheck.py.
"""

from __future__ import annotations

import math
import re
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[2]
PROBES = Path(__file__).resolve().parent / "probes"
BENCH_C = PROBES / "cortex_m"
BOARD_C = REPO / "examples" / "firmware" / "cortex-m" / "board"
DEFAULT_SCAN = REPO.parent / "shared" / "data" / "semantickitti" / "sequences" / "00" / "velodyne" / "000000.bin"

ARM_CC, QEMU = "arm-none-eabi-gcc", "qemu-system-arm"
TARGET_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-ffunction-sections", "-fdata-sections")
LINK_FLAGS = ("-nostartfiles", "--specs=nosys.specs", "-Wl,--gc-sections")
QEMU_FLAGS = ("-nographic", "-monitor", "none", "-serial", "none",
              "-semihosting-config", "enable=on,target=native", "-icount", "shift=0")
INSTRUCTIONS_PER_TICK = 40  # -icount shift=0 (1 ns an instruction) and the MPS2's 25 MHz SysTick
CALIBRATION_INSTRUCTIONS = 2 * 100_000 + 1  # bench.h bench_calibration_cycles
TIMING_KEYS = frozenset({"cycles", "features_cycles", "frame_cycles", "calibration"})
# Result bits that may differ from the host's only through libm's last bits (a spline's expf):
# reported, not required; everything else (decisions, flags, counts, the extractor's features) must match.
LIBM_BITS = frozenset({("bench", "logits"), ("bench", "decisions_exact"), ("bench", "traversable"), ("bench", "prob"),
                       ("hostile_classify", "prob"), ("bench", "hostile_logits")})


@dataclass(frozen=True)
class Board:
    machine: str             # qemu-system-arm -M
    core: str
    cflags: tuple[str, ...]  # code generation for its core

    @property
    def key(self) -> str:
        return self.machine.removeprefix("mps2-")


BOARDS = (
    Board("mps2-an386", "Cortex-M4F", ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")),
    Board("mps2-an500", "Cortex-M7", ("-mcpu=cortex-m7", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv5-d16")),
    Board("mps2-an385", "Cortex-M3", ("-mcpu=cortex-m3", "-mthumb", "-mfloat-abi=soft")),
)


@dataclass
class Context:
    """What every artifact's runs share: the other artifacts (a model's extractor, an extractor's
    model), the scan, the work folder (data files are made once) and the helpers of fwcheck."""

    artifacts: list
    scan: Path | None
    root: Path
    fw: object                      # the fwcheck module: run, tail, Result, statuses, have
    boards: tuple[Board, ...] = BOARDS
    cache: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Bench:
    """A timed run on every board: which artifacts it applies to, the probe that runs it, and how
    to make its inputs (a data file to embed, -D flags, other artifacts to link) and read its output."""

    name: str
    probe: str
    applies: Callable[[object], bool]
    prepare: Callable[[object, Context, Path], "Prepared | str"]
    summarize: Callable[[dict, "Prepared", Board], tuple[bool, str, dict]]


@dataclass
class Prepared:
    data: Path                      # embedded as bench_data
    data_label: str
    defines: list[str]
    sources: list = field(default_factory=list)   # other artifacts compiled in (a model for the scan bench)
    notes: dict = field(default_factory=dict)


# ------------------------------------------------------------------ inputs


def _header_float(a, suffix: str) -> str | None:
    m = re.search(rf"#define\s+{a.upper}_{suffix}\s+(-?[0-9.eE+-]+f?)", a.h.read_text(errors="replace"))
    return m.group(1) if m else None


def is_extractor(a) -> bool:
    return f"{a.name}_classify_scan" in a.functions and a.header_int("DIM") is not None


def is_model(a) -> bool:
    return f"{a.name}_f32_batch" in a.functions


def is_fixed(a) -> bool:
    """A fixed-point model (export --precision fixed): NAME_q_batch on int16 codes."""
    return f"{a.name}_q_batch" in a.functions


def synthetic_scan(stride: int, path: Path) -> Path:
    """A deterministic street-like scan (64 beams x 1024 azimuths from 1.73 m: ground, two walls, a
    box), for a machine without the shared KITTI frames or for another point stride."""
    rng = 12345
    out = bytearray()
    for beam in range(64):
        elev = math.radians(-24.8 + 26.8 * beam / 63.0)
        for step in range(1024):
            az = 2.0 * math.pi * step / 1024.0
            c, s = math.cos(az), math.sin(az)
            hits = []
            if elev < 0:
                hits.append(1.73 / -math.tan(elev))
            for wall in (12.0, -9.0):  # walls y = 12 and y = -9, 4 m high
                if s * wall > 0:
                    r = wall / s
                    if -1.73 <= r * math.tan(elev) + 0.0 <= 2.3:
                        hits.append(r)
            if abs(c) > 1e-6 and c > 0:  # a box face at x = 20, |y| < 3, up to 1.5 m
                r = 20.0 / c
                if abs(r * s) < 3.0 and r * math.tan(elev) <= -0.2:
                    hits.append(r)
            if not hits:
                continue
            r = min(hits)
            if r > 80.0:
                continue
            rng = (rng * 1103515245 + 12345) & 0x7FFFFFFF
            r += (rng / 0x7FFFFFFF - 0.5) * 0.02
            xyz = (r * math.cos(elev) * c, r * math.cos(elev) * s, r * math.sin(elev))
            fields = list(xyz) + [((rng >> 8) & 0xFF) / 255.0] * (stride - 3)
            out += struct.pack(f"<{stride}f", *fields)
    path.write_bytes(bytes(out))
    return path


def scan_for(ctx: Context, stride: int) -> tuple[Path, str]:
    """The scan the runs embed: --scan (or the shared KITTI frame 0) for 4-field points, else synthetic."""
    if stride == 4 and ctx.scan is not None:
        return ctx.scan, ctx.scan.name
    key = ("scan", stride)
    if key not in ctx.cache:
        ctx.cache[key] = synthetic_scan(stride, ctx.root / f"synthetic_scan_{stride}.bin")
    return ctx.cache[key], f"synthetic ({stride} fields)"


def _extractor_for(ctx: Context, n_in: int):
    return next((e for e in ctx.artifacts if is_extractor(e) and e.header_int("DIM") == n_in), None)


def _model_for(ctx: Context, dim: int):
    models = [m for m in ctx.artifacts if is_model(m) and m.header_int("N_IN") == dim]
    return next((m for m in models if m.form == "lite"), models[0] if models else None)


def _probe_defines(a, extra: list[str] = ()) -> list[str]:
    return [f'-DPROBE_HEADER="{a.h.name}"', f"-DPROBE_NAME={a.name}", f"-DPROBE_UNAME={a.upper}", *extra]


def feature_table(ctx: Context, extractor, work: Path) -> tuple[Path, int, str] | str:
    """The float32 feature table of the scan by `extractor` (its float32 path, on the host: the
    same bits as on a board), cached per extractor; (path, rows)."""
    key = ("table", extractor.name)
    if key in ctx.cache:
        return ctx.cache[key]
    stride = extractor.header_int("POINT_STRIDE") or 4
    scan, label = scan_for(ctx, stride)
    exe = work / f"dump_table_{extractor.name}"
    table = ctx.root / f"table_{extractor.name}.bin"
    err = build_host(ctx, exe, "dump_table.c", _probe_defines(extractor, [f"-DBENCH_MAX_POINTS={_points(scan, stride)}"]),
                     [extractor], scan, work)
    if err:
        return f"feature table: {err}"
    proc = ctx.fw.run([str(exe), str(table)], cwd=work, timeout=300)
    if proc.returncode != 0:
        return f"feature table: exit {proc.returncode}"
    rows = table.stat().st_size // (4 * extractor.header_int("DIM"))
    ctx.cache[key] = (table, rows, label)
    return ctx.cache[key]


def synthetic_cells(ctx: Context, n_in: int) -> Path:
    """4,096 deterministic cells (uniform in [-3, 3]) for a model without a matching extractor."""
    key = ("cells", n_in)
    if key not in ctx.cache:
        rng, vals = 7, []
        for _ in range(4096 * n_in):
            rng = (rng * 1103515245 + 12345) & 0x7FFFFFFF
            vals.append(6.0 * rng / 0x7FFFFFFF - 3.0)
        path = ctx.root / f"synthetic_cells_{n_in}.bin"
        path.write_bytes(struct.pack(f"<{len(vals)}f", *vals))
        ctx.cache[key] = path
    return ctx.cache[key]


def _points(scan: Path, stride: int) -> int:
    return max(1, scan.stat().st_size // (4 * stride))


# ------------------------------------------------------------------ the two timed runs


def model_cells(ctx: Context, n_in: int, work: Path) -> tuple[Path, int, str] | str:
    """A model's cells: the float32 feature table of the scan from an extractor with the model's inputs
    among the artifacts, else 4096 synthetic cells; (table, rows, label), or an error text."""
    extractor = _extractor_for(ctx, n_in)
    if extractor is None:
        return synthetic_cells(ctx, n_in), 4096, "4096 synthetic cells"
    got = feature_table(ctx, extractor, work)
    if isinstance(got, str):
        return got
    table, rows, label = got
    return table, rows, f"{rows} cells of {label} ({extractor.name})"


def prepare_model(a, ctx: Context, work: Path) -> Prepared | str:
    n_in, n_out = a.header_int("N_IN"), a.header_int("N_OUT") or 2
    if n_in is None:
        return f"{a.h.name}: no #define {a.upper}_N_IN"
    threshold = _header_float(a, "THRESHOLD")
    defines = _probe_defines(a, [f"-DPROBE_N_IN={n_in}", f"-DPROBE_N_OUT={n_out}"]
                             + ([f"-DPROBE_THRESHOLD={threshold}"] if threshold else []))
    got = model_cells(ctx, n_in, work)
    if isinstance(got, str):
        return got
    table, rows, label = got
    return Prepared(table, label, defines + [f"-DBENCH_MAX_CELLS={rows}"], notes={"cells": rows})


def summarize_model(out: dict, prep: Prepared, board: Board) -> tuple[bool, str, dict]:
    b = out["bench"]
    cells = int(b["cells"])
    per_cell = int(b["cycles"]) * INSTRUCTIONS_PER_TICK / max(cells, 1)
    hostile_ok = int(b["hostile_flags"]) & 1 == 1  # the NaN row raised NAME_NONFINITE_INPUT
    figures = {"instructions_per_cell": round(per_cell, 1), "cells": cells, "cells_source": prep.data_label,
               "traversable": int(b["traversable"]), "ties": int(b["ties"]), "hostile": "pass" if hostile_ok else "fail"}
    return hostile_ok, f"{per_cell:,.0f} instructions a cell over {prep.data_label}", figures


def prepare_scan(a, ctx: Context, work: Path) -> Prepared | str:
    stride = a.header_int("POINT_STRIDE") or 4
    scan, label = scan_for(ctx, stride)
    model = _model_for(ctx, a.header_int("DIM"))
    defines = _probe_defines(a, [f"-DBENCH_MAX_POINTS={_points(scan, stride)}"])
    if model is not None:
        defines += [f"-DBENCH_MODEL={model.name}", f'-DBENCH_MODEL_HEADER="{model.h.name}"']
    return Prepared(scan, label, defines, [model] if model else [],
                    notes={"model": model.name if model else "probe model (constant logits)"})


def summarize_scan(out: dict, prep: Prepared, board: Board) -> tuple[bool, str, dict]:
    b, f = out["bench"], out["features"]
    points = int(b["points"])
    frame = int(b["frame_cycles"]) * INSTRUCTIONS_PER_TICK
    feats = int(b["features_cycles"]) * INSTRUCTIONS_PER_TICK
    hp, hc, one, zero, err = (out[k] for k in ("hostile_points", "hostile_classify", "one_cell", "zero_points", "errors"))
    checks = {
        "NaN/Inf/1e38 points skipped and counted": int(hp["nonfinite"]) == 5 and int(hp["rc"]) - 16 == 1 and hp["finite"] == "1",
        "classify_scan counts them too": int(hc["nonfinite"]) == 5 and int(hc["rc"]) - 16 >= 1,
        "all points in one cell: one valid, finite cell": int(one["valid_cells"]) == 1 and one["finite"] == "1",
        "zero points: no valid cell": int(zero["rc"]) - 16 == 2 and int(zero["valid_cells"]) == 0,
        "short, misaligned workspace and NULL points refused": (int(err["short"]), int(err["misaligned"]),
                                                                int(err["null"])) == (14, 13, 15),
        "the real scan's features finite": f["finite"] == "1",
    }
    failed = [k for k, ok in checks.items() if not ok]
    valid = int(b["valid_cells"])
    figures = {
        "frame_instructions": frame, "features_instructions": feats, "points": points, "valid_cells": valid,
        "instructions_per_point": round(feats / max(points, 1), 1), "instructions_per_cell": round(frame / max(valid, 1), 1),
        "scan": prep.data_label, "model": prep.notes["model"], "traversable": int(b["traversable"]),
        "ram_workspace": int(b["workspace_bytes"]), "ram_points": int(b["points_bytes"]),
        "hostile": "pass" if not failed else "fail: " + "; ".join(failed),
    }
    detail = (f"frame {frame / 1e6:,.1f} M instructions with {prep.notes['model']} (features {feats / 1e6:,.1f} M, "
              f"{feats / max(points, 1):,.0f} a point) on {prep.data_label}: {points:,} points, {valid:,} valid cells; "
              f"hostile scans {'pass' if not failed else 'FAIL (' + '; '.join(failed) + ')'}")
    return not failed, detail, figures


def prepare_fixed(a, ctx: Context, work: Path) -> Prepared | str:
    """The cells a float model of the same inputs would run (the extractor's table of the scan, else
    synthetic ones) as zq codes, by the model's own NAME_quantize_f32 on the host."""
    n_in = a.header_int("N_IN")
    if n_in is None:
        return f"{a.h.name}: no #define {a.upper}_N_IN"
    got = model_cells(ctx, n_in, work)
    if isinstance(got, str):
        return got
    table, rows, label = got
    exe, codes = work / "quantize_table", ctx.root / f"zq_{a.name}.bin"
    defines = _probe_defines(a, [f"-DPROBE_N_IN={n_in}"])
    err = build_host(ctx, exe, "quantize_table.c", [*defines, f"-D{a.upper}_WITH_FLOAT_HELPERS"], [a], None, work)
    if err:
        return f"zq codes: {err}"
    proc = ctx.fw.run([str(exe), str(table), str(codes)], cwd=work, timeout=300)
    if proc.returncode != 0:
        return f"zq codes: exit {proc.returncode}"
    return Prepared(codes, label, defines + [f"-DBENCH_MAX_CELLS={rows}"], notes={"cells": rows})


def summarize_fixed(out: dict, prep: Prepared, board: Board) -> tuple[bool, str, dict]:
    b = out["bench"]
    cells = int(b["cells"])
    per_cell = int(b["cycles"]) * INSTRUCTIONS_PER_TICK / max(cells, 1)
    hostile = int(b["hostile_flags"])
    hostile_ok = hostile & 1 == 1 and hostile & 4 == 4  # the ZQ_NONFINITE row, the codes beyond the clip
    figures = {"instructions_per_cell": round(per_cell, 1), "cells": cells, "cells_source": prep.data_label,
               "traversable": int(b["go"]), "ties": 0, "hostile": "pass" if hostile_ok else "fail"}
    return hostile_ok, f"{per_cell:,.0f} instructions a cell over {prep.data_label} (integer only)", figures


BENCHES = (
    Bench("model", "bench_model.c", is_model, prepare_model, summarize_model),
    Bench("fixed", "bench_fixed.c", is_fixed, prepare_fixed, summarize_fixed),
    Bench("scan", "bench_scan.c", is_extractor, prepare_scan, summarize_scan),
)


# ------------------------------------------------------------------ build and run


def _blob(path: Path, work: Path) -> Path:
    """An assembly file embedding `path` as bench_data (copied beside it: no quoting issues)."""
    data = work / "bench_data.bin"
    if data.resolve() != path.resolve():
        shutil.copyfile(path, data)
    asm = work / "bench_data.S"
    asm.write_text('    .section .rodata.bench_data, "a"\n    .balign 8\n    .global bench_data\nbench_data:\n'
                   '    .incbin "bench_data.bin"\n    .global bench_data_end\nbench_data_end:\n    .byte 0\n')
    return asm


def _sources(artifacts: list) -> list[str]:
    return [str(x.c) for x in artifacts]


def _includes(artifacts: list) -> list[str]:
    dirs = dict.fromkeys(str(x.h.parent) for x in artifacts)
    return [f for d in dirs for f in ("-I", d)]


def build_target(ctx: Context, board: Board, elf: Path, probe: str, defines: list[str], artifacts: list,
                 data: Path | None, work: Path) -> str | None:
    """A bare-metal image: each artifact compiled on its own with the strict warnings (NAME.o, so the
    link map tells its flash), the probe, the board support; an error text or None."""
    work.mkdir(parents=True, exist_ok=True)
    objs = []
    for x in artifacts:
        obj = work / f"{x.name}.o"
        proc = ctx.fw.run([ARM_CC, *board.cflags, *TARGET_FLAGS, *ctx.fw.STRICT_WARNINGS, *defines, "-I", str(x.h.parent),
                           *_includes(artifacts), "-c", str(x.c), "-o", str(obj)], cwd=work, timeout=300)
        if proc.returncode != 0:
            return f"{x.c.name} for {board.machine}: {ctx.fw.tail(proc)}"
        objs.append(str(obj))
    srcs = [str(BENCH_C / probe), *(str(BOARD_C / f) for f in ("startup.c", "semihost.c", "systick.c"))]
    if data is not None:
        srcs.append(str(_blob(data, work)))
    proc = ctx.fw.run([ARM_CC, *board.cflags, *TARGET_FLAGS, *LINK_FLAGS, "-T", str(BOARD_C / "mps2.ld"),
                       f"-Wl,-Map={elf.with_suffix('.map').name}", *defines, "-I", str(BOARD_C), "-I", str(BENCH_C),
                       "-I", str(PROBES), *_includes(artifacts), *srcs, *objs, "-lm", "-o", str(elf)], cwd=work, timeout=300)
    return None if proc.returncode == 0 else f"link for {board.machine}: {ctx.fw.tail(proc)}"


def build_host(ctx: Context, exe: Path, probe: str, defines: list[str], artifacts: list, data: Path | None,
               work: Path) -> str | None:
    work.mkdir(parents=True, exist_ok=True)
    srcs = [str(BENCH_C / probe), str(BENCH_C / "board_host.c"), *_sources(artifacts)]
    if data is not None:
        srcs.append(str(_blob(data, work)))
    proc = ctx.fw.run(["gcc", *TARGET_FLAGS, *defines, "-I", str(BOARD_C), "-I", str(BENCH_C), "-I", str(PROBES),
                       *_includes(artifacts), *srcs, "-lm", "-o", str(exe)], cwd=work, timeout=300)
    return None if proc.returncode == 0 else f"host build: {ctx.fw.tail(proc)}"


def parse(stdout: str) -> dict[str, dict[str, str]]:
    """Lines `what key=value ...` -> {what: {key: value}}."""
    out: dict[str, dict[str, str]] = {}
    for line in stdout.splitlines():
        words = line.split()
        if words and all("=" in w for w in words[1:]):
            out[words[0]] = dict(w.split("=", 1) for w in words[1:])
    return out


def run_qemu(ctx: Context, board: Board, elf: Path, work: Path, timeout: float = 600) -> tuple[int, str]:
    """(exit status, console text): QEMU prints the semihosting console on its stderr."""
    proc = ctx.fw.run([QEMU, "-M", board.machine, *QEMU_FLAGS, "-kernel", str(elf)], cwd=work, timeout=timeout)
    return proc.returncode, proc.stderr + proc.stdout


def flash_bytes(elf: Path, artifacts: list) -> int:
    """Flash of the artifacts' objects and the libraries they pull in (libm, libc, libgcc), from the
    link map: the probe, the board support and the embedded data are not counted."""
    body = elf.with_suffix(".map").read_text().split("Linker script and memory map", 1)[-1]
    names = {f"{x.name}.o" for x in artifacts}
    total = 0
    for sect, size, src in re.findall(r"^ (\.\S+)\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+(\S+)$", body, re.MULTILINE):
        base = Path(src.split("(", 1)[0]).name
        if sect.startswith((".text", ".rodata", ".data")) and (base in names or base.endswith(".a")):
            total += int(size, 16)
    return total


def _results(out: dict, libm_bits: bool) -> dict:
    """The output without its timing keys (and, unless `libm_bits`, without LIBM_BITS): what must
    equal the host build's."""
    return {k: {kk: vv for kk, vv in v.items() if kk not in TIMING_KEYS and (libm_bits or (k, kk) not in LIBM_BITS)}
            for k, v in out.items()}


# ------------------------------------------------------------------ the check


def check(a, work: Path, ctx: Context) -> tuple[list, list[dict]]:
    """Every board: self-test, then each applicable Bench (equal to the host's bits).  Returns
    (fwcheck Results, one figures dict per board and run)."""
    fw = ctx.fw
    label = "cortex-m"
    if (r := fw.missing(label, ARM_CC, QEMU, "gcc")):
        return [r], []
    results, figures = [], []
    benches = [b for b in BENCHES if b.applies(a)]
    prepared = {}
    for b in benches:
        prepared[b.name] = b.prepare(a, ctx, work / f"cm_{b.name}_host")
    host_out = {}
    for b in benches:
        p = prepared[b.name]
        if isinstance(p, str):
            continue
        hdir = work / f"cm_{b.name}_host"
        exe = hdir / "bench"
        err = build_host(ctx, exe, b.probe, p.defines, [a, *p.sources], p.data, hdir)
        proc = None if err else fw.run([str(exe)], cwd=hdir, timeout=600)
        host_out[b.name] = err or (parse(proc.stdout) if proc.returncode == 0 else f"host run exit {proc.returncode}")
    for board in ctx.boards:
        name = f"{label} {board.machine} ({board.core})"
        bdir = work / f"cm_{board.key}"
        # self-test
        elf = bdir / "selftest.elf"
        err = build_target(ctx, board, elf, "selftest.c", _probe_defines(a, [f"-D{a.upper}_WITH_SELFTEST"]), [a], None, bdir)
        if err:
            results.append(fw.Result(f"{name} self-test", fw.FAIL, err))
            continue
        status, text = run_qemu(ctx, board, elf, bdir)
        st = parse(text).get("selftest", {})
        selftest_ok = status == 0 and st.get("fails") == "0"
        results.append(fw.Result(f"{name} self-test", fw.PASS if selftest_ok else fw.FAIL,
                                 f"{a.name}_selftest: 0 failures" if selftest_ok else
                                 f"exit {status}: {' | '.join(text.strip().splitlines()[-3:])}"))
        for b in benches:
            p = prepared[b.name]
            rec = {"board": board.machine, "core": board.core, "artifact": a.name, "bench": b.name,
                   "selftest": "pass" if selftest_ok else "fail"}
            if isinstance(p, str):
                results.append(fw.Result(f"{name} {b.name}", fw.FAIL, p))
                continue
            rdir = bdir / b.name
            elf = rdir / "bench.elf"
            err = build_target(ctx, board, elf, b.probe, p.defines, [a, *p.sources], p.data, rdir)
            if err:
                results.append(fw.Result(f"{name} {b.name}", fw.FAIL, err))
                continue
            status, text = run_qemu(ctx, board, elf, rdir)
            out = parse(text)
            if status != 0 or "bench" not in out:
                results.append(fw.Result(f"{name} {b.name}", fw.FAIL, f"exit {status}: {' | '.join(text.strip().splitlines()[-3:])}"))
                continue
            calib = int(out["bench"]["calibration"])
            if not calib or abs(CALIBRATION_INSTRUCTIONS / calib - INSTRUCTIONS_PER_TICK) > 0.5:
                results.append(fw.Result(f"{name} {b.name}", fw.FAIL, f"SysTick ticks {calib} for "
                                         f"{CALIBRATION_INSTRUCTIONS} instructions: not {INSTRUCTIONS_PER_TICK} a tick"))
                continue
            ok, detail, figs = b.summarize(out, p, board)
            host = host_out.get(b.name)
            same = isinstance(host, dict) and _results(host, False) == _results(out, False)
            bits = same and _results(host, True) == _results(out, True)
            figs.update(rec, equal_host=same, bits_equal_host=bits, flash=flash_bytes(elf, [a, *p.sources]))
            figures.append(figs)
            status = fw.PASS if ok and same and selftest_ok else fw.FAIL
            results.append(fw.Result(f"{name} {b.name}", status, detail + (
                "; every result bit = host build" if bits else
                "; decisions = host build (outputs differ in libm's last bits)" if same else
                f"; results DIFFER from the host build ({host if isinstance(host, str) else 'decisions'})")))
    return results, figures


def summary_lines(figures: list[dict]) -> list[str]:
    """One line per board and artifact run (firmware_check.sh prints them after the table)."""
    lines = []
    for f in figures:
        if f["bench"] == "scan":
            what = (f"frame {f['frame_instructions']:>13,} instr, features {f['features_instructions']:>12,} "
                    f"({f['instructions_per_point']:,.0f}/point), {f['valid_cells']:,} cells, model {f['model']}, "
                    f"RAM {f['ram_workspace']:,} ws + {f['ram_points']:,} points")
        else:
            what = f"{f['instructions_per_cell']:>9,.1f} instr/cell over {f['cells']:,} cells"
        lines.append(f"{f['artifact']:<18} {f['board']:<11} {f['core']:<10} selftest {f['selftest']:<4} {what}, "
                     f"flash {f['flash']:,} B, hostile {f['hostile']}, "
                     f"{'bits = host' if f['bits_equal_host'] else 'decisions = host' if f['equal_host'] else '!= HOST'}")
    return lines
