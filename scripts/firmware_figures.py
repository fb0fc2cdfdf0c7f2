"""The per-board Cortex-M table of docs/firmware.md (and RESULTS.md) from a firmware-check JSON:

    bash scripts/firmware_check.sh --only cortex-m --json fw.json
    .venv/bin/python scripts/firmware_figures.py fw.json
"""

from __future__ import annotations

import sys

from travkan_codegen.errors import InputError
from travkan_codegen.evaluation.firmware import board_table, read_firmware_json

if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: firmware_figures.py FW.json", file=sys.stderr)
        sys.exit(2)
    try:
        print(board_table(read_firmware_json(sys.argv[1])), end="")
    except InputError as exc:
        print(f"firmware_figures: error: {exc}", file=sys.stderr)
        sys.exit(2)
