"""Checks on checkpoint metadata before a module is built from it: the file is untrusted, and a
builder asked for a billion weights would exhaust memory before the state dict could disagree.

The builders (``from_meta``) raise ValueError/TypeError; ``checkpoint.load_checkpoint`` turns them
into one line naming the file.
"""

from __future__ import annotations

import math
from typing import Any

MAX_PARAMETERS = 2**26  # ~270 MB of float32: far above every model this package trains
MAX_SIZE = 1 << 16


def meta_int(meta: dict, key: str, lo: int = 1, hi: int = MAX_SIZE) -> int:
    v = meta[key]
    if type(v) is not int or not lo <= v <= hi:
        raise ValueError(f"metadata {key} = {v!r} must be an integer in {lo}..{hi}")
    return v


def meta_ints(meta: dict, key: str, lo: int = 1, hi: int = MAX_SIZE, max_len: int = 16) -> list[int]:
    v = meta[key]
    if not isinstance(v, list) or len(v) > max_len or any(type(x) is not int or not lo <= x <= hi for x in v):
        raise ValueError(f"metadata {key} must be a list of at most {max_len} integers in {lo}..{hi}")
    return list(v)


def meta_float(meta: dict, key: str, lo: float, hi: float) -> float:
    v: Any = meta[key]
    if type(v) not in (int, float) or not math.isfinite(v) or not lo <= v <= hi:
        raise ValueError(f"metadata {key} = {v!r} must be a number in {lo:g}..{hi:g}")
    return float(v)


def check_parameters(n: int) -> None:
    if n > MAX_PARAMETERS:
        raise ValueError(f"metadata asks for {n} parameters (at most {MAX_PARAMETERS})")
