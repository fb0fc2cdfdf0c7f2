"""The jinja2 environment every emitter renders through, fixed C fragments, and C identifier rules.

Shared with the feature-extractor emitter (emit/features.py): render with
``render(template_name, **context)``; validate user-chosen names with
``check_c_identifier(name, arg)``. Templates copy the fixed C (templates/runtime/, templates/features/)
into the generated file with ``fixed_c(path, name, tokens...)``; the placeholder rules are at the top
of templates/runtime/contract.h.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Mapping

import jinja2

from ..errors import InputError, param
from . import literals

C_KEYWORDS = frozenset(
    """auto break case char const continue default do double else enum extern float for goto if
    inline int long register restrict return short signed sizeof static struct switch typedef
    union unsigned void volatile while _Bool _Complex _Imaginary _Alignas _Alignof _Atomic
    _Generic _Noreturn _Static_assert _Thread_local""".split()
)
# Names a C++ compiler or the C library would collide with (the header is C++-includable).
RESERVED_EXTRA = frozenset(
    """alignas alignof and asm bool catch class delete explicit export false friend mutable
    namespace new noexcept not nullptr operator or private protected public template this throw
    true try typeid typename using virtual xor main errno math assert""".split()
)
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
# How generated C is built for parity (and what its comments say): C99, no FP contraction, never
# -ffast-math (codegen.md 1.4). The cffi builders and every template take it from here.
FLAGS_PARITY = ("-std=c99", "-O2", "-ffp-contract=off")
# A fragment's lint prelude (its contract and stand-in declarations) ends at this line.
FIXED_BODY_MARK = "/* ---- copied into the generated file from here on ---- */\n"
_C_WORD = re.compile(r"(?<![0-9A-Za-z_])[A-Za-z_][0-9A-Za-z_]*")
PRECISION = "@fp"  # token-table key of the precision name (not an identifier, so never looked up as one)
_PRECISION_PART = re.compile(r"(?<=_)fp(?=_|\Z)")


def check_c_identifier(name: str, arg: str | None = None) -> str:
    """Return ``name`` if it can prefix every generated symbol, else raise InputError naming ``arg``
    (default: the ``name`` parameter).

    >>> check_c_identifier("travkan_lite")
    'travkan_lite'
    """
    arg = arg or param("name")
    if not isinstance(name, str) or not _IDENT.match(name):
        raise InputError(f"{arg} {name!r}: not a C identifier (letters, digits, '_', starting with a letter)")
    if name in C_KEYWORDS or name in RESERVED_EXTRA:
        raise InputError(f"{arg} {name!r}: is a C/C++ keyword or reserved name")
    if len(name) > 40:
        raise InputError(f"{arg} {name!r}: longer than 40 characters")
    return name


def templates_dir() -> Path:
    return Path(str(resources.files("travkan_codegen.templates")))


@lru_cache(maxsize=None)
def fixed_body(path: str) -> str:
    """The part of a fixed C fragment that generated files get (after FIXED_BODY_MARK)."""
    text = (templates_dir() / path).read_text()
    if text.count(FIXED_BODY_MARK) != 1:
        raise ValueError(f"templates/{path}: needs exactly one line {FIXED_BODY_MARK.strip()!r}")
    return text.split(FIXED_BODY_MARK)[1].strip("\n")


def fixed_c(path: str, name: str, *tokens: Mapping[str, str]) -> str:
    """The fixed fragment templates/``path`` as it goes into a generated file (see ``expand``)."""
    return expand(fixed_body(path), f"templates/{path}", name, *tokens)


def expand(text: str, where: str, name: str, *tokens: Mapping[str, str]) -> str:
    """Fixed C with its placeholders replaced, identifier by identifier (templates/runtime/contract.h):
    a token-table entry wins; tk_/TK_ become the ``name`` prefix and a _fp part the precision
    (table key PRECISION: "f32" / "f64"); an fp_/REAL_/GEN_ identifier missing from the tables is an error."""
    table: dict[str, str] = {"tk": name, "TK": name.upper()}
    for t in tokens:
        table.update(t)

    def word(m: re.Match) -> str:
        w = m.group(0)
        if w in table:
            return table[w]
        if w.startswith(("fp_", "REAL_", "GEN_")):
            raise KeyError(f"{where}: no value for the placeholder {w}")
        if _PRECISION_PART.search(w):  # before the prefix: a name may contain "_fp" itself
            if PRECISION not in table:
                raise KeyError(f"{where}: {w} needs a precision")
            w = _PRECISION_PART.sub(table[PRECISION], w)
        if w.startswith("tk_"):
            return name + w[2:]
        if w.startswith("TK_"):
            return name.upper() + w[2:]
        return w

    return _C_WORD.sub(word, text)


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """StrictUndefined: a missing context key is an error, never an empty string."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates_dir())),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["c_float"] = literals.c_float
    env.filters["py_float"] = literals.py_float
    env.filters["c_string"] = literals.c_string
    env.filters["c_comment"] = literals.c_comment
    env.filters["py_string"] = literals.py_string
    env.filters["hex_digest"] = literals.hex_digest
    env.globals["fixed_c"] = fixed_c
    return env


def render(template: str, **context) -> str:
    text = environment().get_template(template).render(**context)
    if "\r" in text or "\t" in text:
        raise ValueError(f"template {template} produced tabs or carriage returns")
    return text
