"""Parsers for what the toolchain prints: nm, size -A, gcc .su/.ci files, objdump, ld link maps.

Pure text -> data functions, so each one is unit-tested on a literal sample.
"""

from __future__ import annotations

import re
from pathlib import Path


def parse_nm(text: str) -> list[tuple[str, str]]:
    """`nm -P` lines `name type [value size]` -> (name, type) pairs."""
    pairs = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 2 and not line.endswith(":"):
            pairs.append((parts[0], parts[1]))
    return pairs


def parse_size_sections(text: str) -> dict[str, int]:
    """`size -A` -> {section: bytes}."""
    sizes: dict[str, int] = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sizes[parts[0]] = sizes.get(parts[0], 0) + int(parts[1])
    return sizes


def memory_figures(sizes: dict[str, int]) -> dict[str, int]:
    """flash = code + read-only data + .data's load image; RAM = .data + .bss (stack/heap not included)."""
    def total(*prefixes: str) -> int:
        return sum(v for k, v in sizes.items() if k.startswith(prefixes))

    text = total(".text", ".init", ".fini", ".ARM.exidx", ".ARM.extab", ".eh_frame", ".init_array",
                 ".fini_array", ".preinit_array")
    rodata, data, bss = total(".rodata"), total(".data"), total(".bss", ".noinit")
    return {"text": text, "rodata": rodata, "data": data, "bss": bss, "flash": text + rodata + data, "ram": data + bss}


def parse_stack_usage(su_text: str) -> dict[str, tuple[int, str]]:
    """.su lines `file:line:col:function<TAB>bytes<TAB>static|dynamic[,bounded]` -> {function: (bytes, kind)}."""
    out = {}
    for line in su_text.splitlines():
        parts = line.split("\t")
        if len(parts) == 3 and parts[1].isdigit():
            out[parts[0].rsplit(":", 1)[-1]] = (int(parts[1]), parts[2].strip())
    return out


def parse_callgraph(ci_text: str) -> tuple[dict[str, int | None], dict[str, list[str]]]:
    """gcc -fcallgraph-info=su (VCG): ({function: stack bytes or None for external}, {caller: [callees]})."""
    def bare(title: str) -> str:  # static functions are titled "path/file.c:function"
        return title.rsplit(":", 1)[-1]

    nodes: dict[str, int | None] = {}
    for title, label in re.findall(r'node:\s*\{\s*title:\s*"([^"]+)"\s*label:\s*"([^"]*)"', ci_text):
        m = re.search(r"(\d+) bytes", label)
        nodes[bare(title)] = int(m.group(1)) if m else None
    edges: dict[str, list[str]] = {}
    for src, dst in re.findall(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"', ci_text):
        edges.setdefault(bare(src), []).append(bare(dst))
    return nodes, edges


def deepest_chain(root: str, nodes: dict[str, int | None], edges: dict[str, list[str]]) -> tuple[int, list[str], set[str]]:
    """Worst-case stack from `root`: max over call paths of the summed frames.

    Returns (bytes, chain, external callees whose frames are not measured). Raises on recursion,
    which has no static bound.
    """
    memo: dict[str, tuple[int, list[str]]] = {}
    external: set[str] = set()

    def visit(fn: str, active: tuple[str, ...]) -> tuple[int, list[str]]:
        if fn in active:
            raise ValueError(f"recursion: {' -> '.join(active + (fn,))}")
        if fn in memo:
            return memo[fn]
        own = nodes.get(fn)
        if own is None:
            external.add(fn)
            own = 0
        best = (0, [])
        for callee in edges.get(fn, []):
            cand = visit(callee, active + (fn,))
            if cand[0] > best[0] or (cand[0] == best[0] and not best[1]):
                best = cand
        memo[fn] = (own + best[0], [fn] + best[1])
        return memo[fn]

    total, chain = visit(root, ())
    return total, chain, external


def link_map_origins(map_text: str, name: str) -> dict[str, int]:
    """Flash bytes (code, read-only data, .data image) of a linked ELF by origin, from `ld -Map`."""
    body = map_text.split("Linker script and memory map", 1)[-1]
    out: dict[str, int] = {}
    for sect, size, src in re.findall(r"^ (\.\S+)\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+(\S+)$", body, re.MULTILINE):
        if not sect.startswith((".text", ".rodata", ".data")):
            continue
        base = Path(src.split("(", 1)[0]).name
        origin = "model" if base == f"{name}.o" else base if base.endswith(".a") else "startup"
        out[origin] = out.get(origin, 0) + int(size, 16)
    return dict(sorted(out.items()))


_FN = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
_BL = re.compile(r"^(?:bl|blx|b|b\.n|b\.w)\s+[0-9a-f]+ <([^>+]+)>$")


def _reg_count(regs: str) -> int:
    n = 0
    for item in regs.split(","):
        item = item.strip()
        m = re.match(r"^[a-z]+(\d+)-[a-z]+(\d+)$", item)
        n += int(m.group(2)) - int(m.group(1)) + 1 if m else 1
    return n


def objdump_frames(disasm: str) -> tuple[dict[str, int], dict[str, list[str]]]:
    """Per-function stack frames and call edges of a whole Thumb ELF, from its prologues.

    Counts push/stmdb sp! (4 B a register), vpush (8 B a d-register, 4 B an s-register) and
    `sub sp` in the first 16 instructions; edges are bl/blx and tail-call branches to other
    functions (a tail call is counted as a nested call, which over-estimates). This covers the
    prebuilt newlib code that -fstack-usage never sees.
    """
    frames: dict[str, int] = {}
    edges: dict[str, list[str]] = {}
    fn, seen = None, 0
    for line in disasm.splitlines():
        m = _FN.match(line)
        if m:
            fn, seen = m.group(1), 0
            frames[fn], edges[fn] = 0, []
            continue
        if fn is None or ":\t" not in line:
            continue
        insn = line.split(":\t", 1)[1].split("@", 1)[0].strip()
        seen += 1
        if seen <= 16:
            if (m := re.match(r"^(?:push(?:\.w)?|stmdb(?:\.w)?\s+sp!,)\s*\{([^}]*)\}", insn)):
                frames[fn] += 4 * _reg_count(m.group(1))
            elif (m := re.match(r"^vpush\s*\{([^}]*)\}", insn)):
                frames[fn] += (8 if m.group(1).strip().startswith("d") else 4) * _reg_count(m.group(1))
            elif (m := re.match(r"^sub(?:\.w|w)?\s+sp,\s*(?:sp,\s*)?#(\d+)", insn)):
                frames[fn] += int(m.group(1))
        if (m := _BL.search(insn)) and m.group(1) != fn:
            edges[fn].append(m.group(1))
    return frames, edges
