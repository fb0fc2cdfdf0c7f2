"""JSON files a user hands over (IR manifests, table-folder manifests), read with limits.

A hostile file may be large, nested deep enough to exhaust the parser's recursion, or hold the
NaN / Infinity constants Python's parser accepts; each is one InputError naming the file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import InputError


def _reject_constant(name: str) -> float:
    raise ValueError(f"non-finite number {name}")


def check_depth(data: Any, max_depth: int) -> None:
    """ValueError where a container is nested deeper than ``max_depth`` levels (checked without recursion)."""
    stack = [(data, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth > max_depth:
                raise ValueError(f"nested deeper than {max_depth} levels")
            stack.extend((v, depth + 1) for v in (node.values() if isinstance(node, dict) else node)
                         if isinstance(v, (dict, list)))


def read_json(path: str | Path, where: str, what: str, max_bytes: int, max_depth: int) -> Any:
    """The value of the JSON file ``path`` (``where`` names it in errors, ``what`` says what it should be):
    at most ``max_bytes`` long, UTF-8, finite numbers only, nested at most ``max_depth`` levels."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{where}: no such file")
    try:
        if p.stat().st_size > max_bytes:
            raise InputError(f"{where}: larger than {max_bytes >> 20} MiB, not a readable {what}")
        data = json.loads(p.read_text(encoding="utf-8"), parse_constant=_reject_constant)
        check_depth(data, max_depth)
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        why = "nested too deeply" if isinstance(exc, RecursionError) else exc
        raise InputError(f"{where}: not a readable JSON {what} ({why})") from None
    return data
