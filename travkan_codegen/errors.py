"""User-facing errors: the CLI prints them as one line and exits with code 2.

A message names what was wrong: a file, or a *parameter*, spelled by ``param``. The library spells
a parameter by its Python name (``max_auc_drop``) inside a call of the package face
(``travkan_codegen.api``, which ``public`` marks), and everywhere else, the CLI included, as the
flag that sets it (``--max-auc-drop``): each verb's flag is its parameter with ``_`` written ``-``
(tests/test_api.py checks every verb), so one message serves both.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import sys
from contextvars import ContextVar
from typing import Any, Callable, Iterator, TypeVar


class InputError(Exception):
    """Bad input from the user (a file, an argument, a value).

    The message names the offending file or parameter (``param``); the CLI prints
    ``travkan-codegen: error: <message>`` and exits 2, without a traceback.
    """


FLAGS, PYTHON = "flags", "python"  # the two spellings of a parameter
_SPELLING: ContextVar[str | None] = ContextVar("travkan_codegen_spelling", default=None)


def param(name: str) -> str:
    """The parameter ``name`` as this call's messages spell it: ``--max-auc-drop`` or ``max_auc_drop``."""
    return name if _SPELLING.get() == PYTHON else "--" + name.replace("_", "-")


def given(name: str, value: Any = None) -> str:
    """The parameter and the value it was given, as messages begin: ``--train t.npz`` (no value: the name)."""
    return param(name) if value is None else f"{param(name)} {value}"


def spelling() -> str:
    """The current spelling (``FLAGS`` or ``PYTHON``), for a worker process to adopt (``use_spelling``)."""
    return _SPELLING.get() or FLAGS


def use_spelling(value: str) -> None:
    """A pool initializer: spawned workers start with the default spelling, not their parent's."""
    _SPELLING.set(value)


@contextlib.contextmanager
def spelled(value: str) -> Iterator[None]:
    """Spell parameters ``value`` within the block (the CLI: ``FLAGS`` around a verb)."""
    token = _SPELLING.set(value)
    try:
        yield
    finally:
        _SPELLING.reset(token)


F = TypeVar("F", bound=Callable[..., Any])


def public(fn: F) -> F:
    """Mark a function of the package face (a class: each of its public methods): called from Python,
    its messages spell Python names; called by a verb (already spelled ``FLAGS``), they keep the flags."""
    if isinstance(fn, type):
        for name, value in list(vars(fn).items()):
            if not name.startswith("_") and callable(value) and not isinstance(value, type):
                setattr(fn, name, public(value))
        return fn

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if _SPELLING.get() is not None:
            return fn(*args, **kwargs)
        with spelled(PYTHON):
            return fn(*args, **kwargs)

    return call  # type: ignore[return-value]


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


class Parser(argparse.ArgumentParser):
    """argparse with the CLI's one-line errors: a bad argument is one line and exit 2, like every
    other refusal (argparse would print the usage block first). Sub-parsers inherit the class."""

    def error(self, message: str):
        print(f"travkan-codegen: error: {one_line(message)} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)
