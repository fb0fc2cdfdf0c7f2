#!/usr/bin/env python3
"""Write the cells of a feature table (.npz) as a TKC1 binary file for examples/firmware.

    python scripts/cells_to_bin.py TABLE.npz OUT.bin [--rows N] [--frame ID] [--header generated/travkan_lite.h]

TKC1 (little-endian): b"TKC1", uint32 n_in, uint32 n_cells, uint32 0, then float32 x[n_cells][n_in]
row-major: the raw features in the table's column order, which is the model's input order.
--header checks the column count against the artifact's <NAME>_N_IN before anything is written.
"""

from __future__ import annotations

import argparse
import re
import struct
import sys
from pathlib import Path

import numpy as np

MAGIC = b"TKC1"
HEADER = struct.Struct("<4sIII")


def encode_cells(X: np.ndarray) -> bytes:
    """TKC1 bytes for a [n, d] array (cast to little-endian float32)."""
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f"cells must be 2-D [n, d], got shape {X.shape}")
    rows = np.ascontiguousarray(X, dtype="<f4")
    return HEADER.pack(MAGIC, rows.shape[1], rows.shape[0], 0) + rows.tobytes()


def decode_cells(data: bytes) -> np.ndarray:
    """Inverse of encode_cells; raises ValueError on a malformed file."""
    if len(data) < HEADER.size:
        raise ValueError("shorter than the 16-byte TKC1 header")
    magic, n_in, n_cells, reserved = HEADER.unpack_from(data)
    if magic != MAGIC or reserved != 0:
        raise ValueError("not a TKC1 cells file")
    if len(data) != HEADER.size + 4 * n_in * n_cells:
        raise ValueError(f"{len(data)} bytes, header promises {n_cells} cells x {n_in} features")
    return np.frombuffer(data, dtype="<f4", offset=HEADER.size).reshape(n_cells, n_in).astype(np.float32)


def header_n_in(header: Path) -> int:
    """<NAME>_N_IN of a generated header, NAME being the file stem."""
    text = header.read_text(errors="replace")
    m = re.search(rf"#define\s+{re.escape(header.stem.upper())}_N_IN\s+(\d+)", text)
    if not m:
        raise ValueError(f"no #define {header.stem.upper()}_N_IN")
    return int(m.group(1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table", help="feature table .npz (travkan-codegen features)")
    ap.add_argument("out", help="cells file to write (TKC1)")
    ap.add_argument("--rows", type=int, default=None, help="keep only the first N cells")
    ap.add_argument("--frame", default=None, help="keep only the cells of this frame_id")
    ap.add_argument("--header", type=Path, default=None, help="generated NAME.h whose NAME_N_IN must match")
    args = ap.parse_args(argv)

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from travkan_codegen.atomic import write_bytes_atomic
    from travkan_codegen.data.table import load_table
    from travkan_codegen.errors import InputError

    try:
        table = load_table(args.table, arg="table")
        X = table.X
        if args.frame is not None:
            X = X[table.frame_id == args.frame]
            if not len(X):
                raise InputError(f"--frame {args.frame}: no cells of that frame in {args.table}")
        if args.rows is not None:
            if args.rows < 1:
                raise InputError(f"--rows {args.rows}: must be at least 1")
            X = X[: args.rows]
        if args.header is not None:
            if not args.header.is_file():
                raise InputError(f"--header {args.header}: no such file")
            try:
                n_in = header_n_in(args.header)
            except ValueError as exc:
                raise InputError(f"--header {args.header}: {exc}") from None
            if n_in != X.shape[1]:
                raise InputError(f"--header {args.header}: model takes {n_in} features, {args.table} has {X.shape[1]}")
        write_bytes_atomic(args.out, encode_cells(X))
    except InputError as exc:
        print(f"cells_to_bin: error: {exc}", file=sys.stderr)
        return 2
    print(f"cells_to_bin: wrote {X.shape[0]} cells x {X.shape[1]} features to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
