"""The Cortex-M figures of the firmware check (``FIRMWARE_CHECK``) as
the per-board table of docs/firmware.md and RESULTS.md: the whole frame, the extractor, the Lite per
cell, flash and RAM, per QEMU board.

The JSON is read like any other input: size-capped, its structure checked, one InputError naming
the file for anything else.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import InputError, given

FORMAT = "travkan-codegen/firmware-check/1"
FIRMWARE_CHECK = "bash scripts/firmware_check.sh --only cortex-m --json"  # the command that writes the JSON
MAX_BYTES = 16 * 2**20
_SCAN_KEYS = ("frame_instructions", "features_instructions", "points", "valid_cells", "flash", "ram_workspace",
              "ram_points")


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0


def read_json_dict(path: str | Path, where: str, max_bytes: int, what: str) -> dict:
    """A JSON object from a file of at most `max_bytes`; anything else one InputError: "WHERE: not WHAT"."""
    p = Path(path)
    try:
        if not p.is_file() or p.stat().st_size > max_bytes:
            raise ValueError
        data = json.loads(p.read_text())
        if not isinstance(data, dict):
            raise TypeError
    except (OSError, ValueError, TypeError, RecursionError):
        raise InputError(f"{where}: not {what}") from None
    return data


def read_firmware_json(path: str | Path) -> list[dict]:
    """The `cortex_m` runs of a firmware-check JSON (one dict per board and artifact run)."""
    where, what = given("firmware_json", path), f"the JSON of {FIRMWARE_CHECK}"
    data = read_json_dict(path, where, MAX_BYTES, what)
    runs = data.get("cortex_m")
    if data.get("format") != FORMAT or not isinstance(runs, list):
        raise InputError(f"{where}: not {what}")
    for n, r in enumerate(runs):
        need = _SCAN_KEYS if isinstance(r, dict) and r.get("bench") == "scan" else ("instructions_per_cell", "flash")
        if not (isinstance(r, dict) and all(isinstance(r.get(k), str) for k in ("board", "core", "artifact", "bench"))
                and all(_number(r.get(k)) for k in need) and isinstance(r.get("equal_host"), bool)):
            raise InputError(f"{where}: cortex_m[{n}] is not a Cortex-M run (board, core, artifact, figures)")
    return runs


def board_table(runs: list[dict], extractor: str = "travkan_features", model: str = "travkan_lite",
                fixed: str = "travkan_lite_fixed") -> str:
    """Markdown: one row per board with a whole-frame run of `extractor` (and the `model` bench); a column
    for the `fixed` (integer-only) model's bench where the JSON has one, its cells the same scan's."""
    fixed_cell = {r["board"]: r["instructions_per_cell"] for r in runs if r["artifact"] == fixed and r["bench"] == "fixed"}
    fixed_head = f" `{fixed}` per cell (integer only) |" if fixed_cell else ""
    lines = ["| board (core) | frame: points -> P(traversable) | features (`NAME_features_f32`) | "
             f"`{model}` per cell |{fixed_head} flash: extractor + {model} | RAM: workspace + points | results vs host |",
             "|---|---:|---:|---:|" + ("---:|" if fixed_cell else "") + "---:|---:|---|"]
    per_cell = {r["board"]: r["instructions_per_cell"] for r in runs if r["artifact"] == model and r["bench"] == "model"}

    def count(v: float | None) -> str:
        return "-" if v is None else f"{v:,.0f}"

    for r in runs:
        if r["artifact"] != extractor or r["bench"] != "scan":
            continue
        host = "every bit" if r.get("bits_equal_host") else "decisions" if r["equal_host"] else "**differ**"
        fixed_col = f" {count(fixed_cell.get(r['board']))} |" if fixed_cell else ""
        lines.append(
            f"| {r['board']} ({r['core']}) | {r['frame_instructions'] / 1e6:,.1f} M | "
            f"{r['features_instructions'] / 1e6:,.1f} M ({r['features_instructions'] / r['points']:,.0f} a point) | "
            f"{count(per_cell.get(r['board']))} |{fixed_col} {r['flash']:,} B | "
            f"{r['ram_workspace']:,} + {r['ram_points']:,} B | {host} |")
    scan = next((r for r in runs if r["artifact"] == extractor and r["bench"] == "scan"), None)
    if scan is not None:
        lines += ["", f"Instructions under `qemu-system-arm -icount shift=0` (a proxy for cycles); the frame: "
                  f"{scan.get('scan', '?')}, {scan['points']:,} points, {scan['valid_cells']:,} valid cells, classified by "
                  f"`{scan.get('model', model)}` through `NAME_features_classify_scan`. Flash: the artifacts' code and "
                  "tables with the libm/libc code they pull in (-O2); RAM besides: `prob` and `valid` (5 bytes a cell) "
                  "and the stack."]
    return "\n".join(lines) + "\n"
