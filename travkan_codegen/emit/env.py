"""The jinja2 environment every emitter renders through, and C identifier rules.

Shared with the feature-extractor emitter (emit/features.py): render with
``render(template_name, **context)``; validate user-chosen names with
``check_c_identifier(name, arg)``.
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

import jinja2

from ..errors import InputError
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


def check_c_identifier(name: str, arg: str = "--name") -> str:
    """Return ``name`` if it can prefix every generated symbol, else raise InputError.

    >>> check_c_identifier("travkan_lite")
    'travkan_lite'
    """
    if not isinstance(name, str) or not _IDENT.match(name):
        raise InputError(f"{arg} {name!r}: not a C identifier (letters, digits, '_', starting with a letter)")
    if name in C_KEYWORDS or name in RESERVED_EXTRA:
        raise InputError(f"{arg} {name!r}: is a C/C++ keyword or reserved name")
    if len(name) > 40:
        raise InputError(f"{arg} {name!r}: longer than 40 characters")
    return name


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """StrictUndefined: a missing context key is an error, never an empty string."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(resources.files("travkan_codegen.templates"))),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["c_float"] = literals.c_float
    env.filters["py_float"] = literals.py_float
    env.filters["c_string"] = literals.c_string
    env.filters["c_comment"] = lambda text: str(text).replace("*/", "* /").replace("/*", "/ *")
    return env


def render(template: str, **context) -> str:
    text = environment().get_template(template).render(**context)
    if "\r" in text or "\t" in text:
        raise ValueError(f"template {template} produced tabs or carriage returns")
    return text
