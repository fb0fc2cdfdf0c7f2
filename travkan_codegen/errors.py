"""User-facing errors: the CLI prints them as one line and exits with code 2.

A message names what was wrong: a file, or a *parameter*, spelled by ``param``. The library knows
its parameters by their Python names (``max_auc_drop``) and never by a flag: a caller that shows
them otherwise (the CLI: by each parameter's flag, read off its own parsers) installs its spellings
around the call with ``spelled``, and spawned workers adopt their parent's (``use_spelling``).
"""

from __future__ import annotations

import contextlib
from contextvars import ContextVar
from types import MappingProxyType
from typing import Any, Iterator, Mapping


class InputError(Exception):
    """Bad input from the user (a file, an argument, a value).

    The message names the offending file or parameter (``param``); the CLI prints
    ``travkan-codegen: error: <message>`` and exits 2, without a traceback.
    """


Spelling = Mapping[str, str]  # a parameter's Python name -> how the caller's user knows it
_SPELLING: ContextVar[Spelling] = ContextVar("travkan_codegen_spelling",
                                            default=MappingProxyType({}))


def param(name: str) -> str:
    """The parameter ``name`` as this call's caller spells it (its Python name unless ``spelled``)."""
    return _SPELLING.get().get(name, name)


def given(name: str, value: Any = None) -> str:
    """The parameter and the value it was given, as messages begin: ``train t.npz`` (no value: the name)."""
    return param(name) if value is None else f"{param(name)} {value}"


def spelling() -> dict[str, str]:
    """The current spellings, for a worker process to adopt (``use_spelling``)."""
    return dict(_SPELLING.get())


def use_spelling(value: Spelling) -> None:
    """A pool initializer: spawned workers start with the Python names, not their parent's spellings."""
    _SPELLING.set(dict(value))


@contextlib.contextmanager
def spelled(value: Spelling) -> Iterator[None]:
    """Spell parameters by ``value`` (Python name -> shown name) within the block: the CLI around a verb."""
    token = _SPELLING.set(dict(value))
    try:
        yield
    finally:
        _SPELLING.reset(token)


MAX_JOBS = 256  # worker processes: far beyond any machine this runs on, short of a fork bomb


def check_count(value: int, arg: str, low: int = 1, high: int = MAX_JOBS) -> int:
    """``value`` if it lies in low..high, else the InputError naming ``arg``."""
    if not low <= value <= high:
        raise InputError(f"{arg} {value}: must be in {low}..{high}")
    return value


def one_line(text: str) -> str:
    """A message as one printable line: a name or path read from a file may hold line breaks,
    U+2028 or terminal escapes, which are shown escaped instead."""
    return "".join(ch if ch.isprintable() else ascii(ch)[1:-1] for ch in text)
