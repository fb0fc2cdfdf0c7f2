"""The one rule for names read from files (feature names in tables, checkpoints and manifests).

Names travel from a table through training and the IR into generated C comments, C strings and
Python literals. Every stage that reads them applies this rule, so what ``train`` accepts,
``export`` can render: 1-64 characters of ``A-Z a-z 0-9 _ . : + -``, not starting with a
punctuation mark, no two alike. The emitters still escape every string they print
(``emit.literals``); the rule makes the escaping a no-op for every name that gets that far.

>>> check_names(["z_max", "rem_mean"], "train t.npz")
['z_max', 'rem_mean']
"""

from __future__ import annotations

import re
from typing import Any, Sequence

from .errors import InputError

MAX_NAME_LENGTH = 64
MAX_FEATURES = 4096
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.:+-]*\Z")
ALPHABET = "letters, digits and _ . : + -"


def name_problem(name: Any) -> str | None:
    """Why ``name`` is not an acceptable feature name, or None."""
    if not isinstance(name, str):
        return f"{type(name).__name__} {name!r} is not a string"
    if not name:
        return "an empty name"
    if len(name) > MAX_NAME_LENGTH:
        return f"{name[:20]!r}... is longer than {MAX_NAME_LENGTH} characters"
    if not _NAME.match(name):
        return f"{name!r} has characters outside {ALPHABET} (or starts with a punctuation mark)"
    return None


def check_names(names: Sequence[Any], where: str) -> list[str]:
    """``names`` as a list if every one is acceptable and none repeats, else InputError naming ``where``."""
    if isinstance(names, (str, bytes)) or not hasattr(names, "__len__"):
        raise InputError(f"{where}: feature names must be a list of strings")
    if not 1 <= len(names) <= MAX_FEATURES:
        raise InputError(f"{where}: {len(names)} feature names (need 1..{MAX_FEATURES})")
    for index, name in enumerate(names):
        problem = name_problem(name)
        if problem:
            raise InputError(f"{where}: feature name {index} is {problem}")
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise InputError(f"{where}: feature name {name!r} appears twice")
        seen.add(name)
    return list(names)
