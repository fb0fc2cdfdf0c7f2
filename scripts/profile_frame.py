"""Where one frame's instructions go: generated/travkan_features.c + travkan_lite.c on a scan, by
stage of the C (binning, the cell passes, the eigen-solver, ln, the Lite, ...).

    .venv/bin/python scripts/profile_frame.py [--scan 000000.bin] [--machine x86,m4f] [--c DIR] [--lines N]

x86-64: the Cortex-M example's main (examples/firmware/cortex-m/src/main.c, the host board of
scripts/firmware/probes/cortex_m) built with gcc -O2 -ffp-contract=off and run under valgrind
--tool=callgrind; Cortex-M4F: the same program for mps2-an386 under qemu-system-arm -icount shift=0
with a translation-block trace (-d in_asm,exec,nochain).  Both counts are deterministic.  A stage
is the generated function a source line belongs to (static functions are inlined, so counts are
taken by line); the cell function's passes are split at their comments.  Prints Markdown; --lines N
adds the N source lines of the generated C that run the most instructions.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "firmware" / "cortex-m"
BOARD, PROBES = EXAMPLE / "board", REPO / "scripts" / "firmware" / "probes" / "cortex_m"
FLAGS = ["-std=c99", "-O2", "-g", "-ffp-contract=off"]
M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
DEF = re.compile(r"^(?:static (?:inline )?|int |void |const |double |float )[\w\s\*]*?\b(\w+)\(")
PASSES = (("pass A", "for (i = 0; i < cnt;)"), ("moments", "moments about the mean"), ("pass C", "pass C:"),
          ("formulas", "f[0] ="))


def regions(c_file: Path) -> list[tuple[int, str]]:
    """(first line, stage) of every function definition of a generated C file; the float32 cell
    function split into its passes."""
    src = c_file.read_text().splitlines()
    out = [(i + 1, m.group(1)) for i, ln in enumerate(src) if (m := DEF.match(ln)) and not ln.rstrip().endswith(";")]
    cell = next((a for a, name in out if name.endswith("_feat_cell_f32")), None)
    if cell is not None:
        end = next(a for a, _ in out if a > cell)
        for label, mark in PASSES:
            line = next((cell + k for k, ln in enumerate(src[cell - 1:end - 1]) if mark in ln), None)
            if line is not None:
                out.append((line, f"cell_f32: {label}"))
    return sorted(out)


def attribute(counts: dict[tuple[str, int], int], c_files: list[Path]) -> collections.Counter:
    """Counts by (file name, line) -> by stage (libraries by their own name)."""
    spans = {c.name: regions(c) for c in c_files}
    out: collections.Counter = collections.Counter()
    for (fname, line), n in counts.items():
        table = spans.get(fname)
        if table is None:
            out[f"({fname})"] += n
            continue
        i = bisect.bisect_right([a for a, _ in table], line) - 1
        out[table[i][1] if i >= 0 else f"({fname})"] += n
    return out


def hot_lines(counts: dict[tuple[str, int], int], c_files: list[Path], n: int) -> str:
    """The n lines of the generated C with the most instructions, with their text."""
    text = {c.name: c.read_text().splitlines() for c in c_files}
    total = sum(counts.values())
    top = sorted(((k, v) for k, v in counts.items() if k[0] in text), key=lambda kv: -kv[1])[:n]
    lines = ["| line | instructions | share | source |", "|---|---:|---:|---|"]
    for (fname, line), v in top:
        src = text[fname][line - 1].strip() if 0 < line <= len(text[fname]) else ""
        src = (src[:70] + " ...") if len(src) > 70 else src
        lines.append(f"| {fname}:{line} | {v:,} | {100 * v / total:.1f} % | `{src.replace('|', '/')}` |")
    return "\n".join(lines) + "\n"


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        sys.exit(f"profile_frame: {' '.join(cmd[:3])} ...: exit {proc.returncode}: {(proc.stderr or proc.stdout)[-800:]}")
    return proc


def sources(c_dir: Path, scan: Path, work: Path) -> list[str]:
    (work / "scan.bin").write_bytes(scan.read_bytes())
    return [str(EXAMPLE / "src" / "main.c"), str(EXAMPLE / "src" / "scan.S"), str(c_dir / "travkan_features.c"),
            str(c_dir / "travkan_lite.c"), "-I", str(BOARD), "-I", str(c_dir), '-DSCAN_FILE="scan.bin"']


def profile_x86(c_dir: Path, scan: Path, work: Path) -> dict[tuple[str, int], int]:
    exe = work / "frame_x86"
    run(["gcc", *FLAGS, *sources(c_dir, scan, work), str(PROBES / "board_host.c"), "-lm", "-o", str(exe)], cwd=work)
    out = work / "callgrind.out"
    run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(exe)], cwd=work)
    text = run(["callgrind_annotate", "--auto=yes", "--show-percs=no", str(out)], cwd=work).stdout
    counts: dict[tuple[str, int], int] = collections.Counter()
    total = int(re.search(r"^([\d,]+)\s+PROGRAM TOTALS", text, re.MULTILINE).group(1).replace(",", ""))
    fname = line = None
    for ln in text.splitlines():
        if ln.startswith("-- Auto-annotated source:"):
            fname, line = Path(ln.split(":", 1)[1].strip()).name, None
        elif "events annotated" in ln:  # the totals after the last section
            break
        elif (m := re.match(r"^-- line (\d+) -+", ln)):
            line = int(m.group(1))
        elif fname and line is not None and (m := re.match(r"^\s*([\d,]+|\.)\s{1,2}(.*)$", ln)) \
                and not m.group(2).lstrip().startswith("=>"):
            if m.group(1) != ".":
                counts[(fname, line)] += int(m.group(1).replace(",", ""))
            line += 1
    counts[("libm, libc, start-up", 0)] += total - sum(counts.values())
    return counts


def profile_m4f(c_dir: Path, scan: Path, work: Path) -> dict[tuple[str, int], int]:
    elf = work / "frame_m4f.elf"
    run(["arm-none-eabi-gcc", *M4F, *FLAGS, "-nostartfiles", "--specs=nosys.specs", "-T", str(BOARD / "mps2.ld"),
         *sources(c_dir, scan, work), *(str(BOARD / f) for f in ("startup.c", "semihost.c", "systick.c")), "-lm",
         "-o", str(elf)], cwd=work)
    log = work / "qemu.fifo"  # the trace is read as QEMU writes it: tens of bytes an executed block
    os.mkfifo(log)
    qemu = subprocess.Popen(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
                             "-semihosting-config", "enable=on,target=native", "-icount", "shift=0", "-d",
                             "in_asm,exec,nochain", "-D", str(log), "-kernel", str(elf)], cwd=work,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    blocks: dict[int, list[int]] = {}
    runs: collections.Counter = collections.Counter()
    cur: list[int] | None = None
    with open(log, errors="replace") as fh:
        for ln in fh:
            if ln.startswith("IN:"):
                cur = []
            elif cur is not None and (m := re.match(r"^0x([0-9a-f]{8}):\s", ln)):
                cur.append(int(m.group(1), 16))
            elif cur is not None and not ln.strip():
                if cur:
                    blocks[cur[0]] = cur
                cur = None
            elif (m := re.search(r"Trace \d+: 0x[0-9a-f]+ \[[0-9a-f]+/([0-9a-f]+)/", ln)):
                runs[int(m.group(1), 16)] += 1
    if qemu.wait() != 0:
        sys.exit(f"profile_frame: qemu-system-arm exit {qemu.returncode}")
    rows = []
    for ln in run(["arm-none-eabi-objdump", "--dwarf=decodedline", str(elf)]).stdout.splitlines():
        p = ln.split()
        if len(p) >= 3 and p[0].endswith((".c", ".S")) and p[1].isdigit() and p[2].startswith("0x"):
            rows.append((int(p[2], 16), p[0], int(p[1])))
    rows.sort()
    addrs = [r[0] for r in rows]
    # the function of each address: the generated C's by source line, anything else (newlib, libgcc's
    # soft-float helpers, the board) by its symbol
    syms = sorted((int(p[0], 16), int(p[1], 16), p[3]) for p in (ln.split() for ln in run(
        ["arm-none-eabi-nm", "-S", "-n", str(elf)]).stdout.splitlines()) if len(p) == 4 and p[2] in "tTwW")
    starts = [x[0] for x in syms]
    counts: dict[tuple[str, int], int] = collections.Counter()
    for start, n in runs.items():
        for pc in blocks.get(start, [start]):
            k = bisect.bisect_right(starts, pc) - 1
            sym = syms[k][2] if k >= 0 and pc < syms[k][0] + syms[k][1] else "?"
            i = bisect.bisect_right(addrs, pc) - 1
            if sym.startswith("travkan") and i >= 0:
                counts[(rows[i][1], rows[i][2])] += n
            else:
                counts[(sym, 0)] += n
    return counts


def markdown(title: str, by_stage: collections.Counter) -> str:
    total = sum(by_stage.values())
    lines = [f"{title}: {total:,} instructions", "", "| stage | instructions | share |", "|---|---:|---:|"]
    for stage, n in by_stage.most_common():
        if n >= total * 0.002:
            lines.append(f"| `{stage}` | {n:,} | {100 * n / total:.1f} % |")
    rest = sum(n for n in by_stage.values() if n < total * 0.002)
    if rest:
        lines.append(f"| (the rest) | {rest:,} | {100 * rest / total:.1f} % |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scan", type=Path, default=REPO.parent / "shared" / "data" / "semantickitti" / "sequences" / "00"
                    / "velodyne" / "000000.bin", help="a SemanticKITTI .bin (default: the shared frame 0)")
    ap.add_argument("--machine", default="x86,m4f", help="x86, m4f or both (default)")
    ap.add_argument("--c", type=Path, default=REPO / "generated", help="folder of travkan_features.c and travkan_lite.c")
    ap.add_argument("--lines", type=int, default=0, metavar="N", help="also the N hottest source lines")
    args = ap.parse_args()
    if not args.scan.is_file():
        print(f"profile_frame: error: --scan {args.scan}: no such file", file=sys.stderr)
        return 2
    c_files = [args.c / "travkan_features.c", args.c / "travkan_lite.c"]
    with tempfile.TemporaryDirectory(prefix="tk-profile-") as tmp:
        for machine in args.machine.split(","):
            if machine == "x86":
                title = "x86-64, gcc -O2 -ffp-contract=off, callgrind"
                counts = profile_x86(args.c, args.scan, Path(tmp))
            elif machine == "m4f":
                title = "Cortex-M4F (mps2-an386), arm-none-eabi-gcc -O2 -ffp-contract=off, qemu -icount shift=0"
                counts = profile_m4f(args.c, args.scan, Path(tmp))
            else:
                print(f"profile_frame: error: --machine: unknown {machine!r} (x86, m4f)", file=sys.stderr)
                return 2
            print(markdown(f"{title}, {args.scan.name}", attribute(counts, c_files)))
            if args.lines > 0:
                print(hot_lines(counts, c_files, args.lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
