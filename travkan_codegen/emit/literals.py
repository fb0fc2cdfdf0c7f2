"""Round-trip C and Python literals: the one place a number becomes text.

Six-decimal printing silently changes weights (codegen.md §1.1); here every literal
parses back to the exact binary value of its precision.

>>> c_float(0.1, "f32")
'0.1f'
>>> c_float(0.1, "f64")
'0.1'
>>> c_float(1e-30, "f32")
'1e-30f'
>>> c_float(3.0, "f64")
'3.0'
>>> c_float(-0.0, "f32")
'-0.0f'
>>> py_float(2.5)
'2.5'
"""

from __future__ import annotations

import math

import numpy as np

PRECISIONS = ("f32", "f64")


class LiteralError(ValueError):
    """A value that has no literal in the target (non-finite, or outside float32)."""


def _with_point(text: str) -> str:
    """C needs a '.' or an exponent for a floating constant ('3' would be an int)."""
    if "e" in text or "." in text:
        return text
    return text + ".0"


def c_float(value: float, precision: str) -> str:
    """Shortest decimal that round-trips in ``precision`` ('f32' adds the 'f' suffix)."""
    v = float(value)
    if not math.isfinite(v):
        raise LiteralError(f"cannot print a non-finite constant ({v!r}) as a C literal")
    if precision == "f32":
        with np.errstate(over="ignore"):
            v32 = np.float32(v)
        if not np.isfinite(v32):
            raise LiteralError(f"{v!r} overflows float32")
        return _with_point(str(v32)) + "f"
    if precision == "f64":
        return _with_point(repr(v))
    raise ValueError(f"unknown precision {precision!r}")


def py_float(value: float) -> str:
    """A float64 literal for generated Python (repr round-trips exactly)."""
    v = float(value)
    if not math.isfinite(v):
        raise LiteralError(f"cannot print a non-finite constant ({v!r})")
    return _with_point(repr(v))


def c_floats(values, precision: str) -> list[str]:
    """Literals for a flat sequence (tables are laid out by the caller in read order)."""
    return [c_float(v, precision) for v in np.asarray(values, dtype=np.float64).ravel()]


def c_string(text: str) -> str:
    """A C string literal of any text: printable ASCII as is (quotes, backslashes and '?' escaped,
    so no trigraph), every other byte of its UTF-8 as a three-digit octal escape (never greedy)."""
    out = []
    for byte in str(text).encode("utf-8", "surrogatepass"):
        ch = chr(byte)
        if ch in "\\\"?":
            out.append("\\" + ch)
        elif 32 <= byte < 127:
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def c_comment(text: str) -> str:
    """Any text as the inside of a C block comment: printable ASCII as is except backslash and '?'
    (no line splice, no trigraph), anything else as <U+XXXX>; no comment opens or closes in it."""
    out = "".join(ch if 32 <= ord(ch) < 127 and ch not in "\\?" else f"<U+{ord(ch):04X}>" for ch in str(text))
    while "*/" in out or "/*" in out:
        out = out.replace("*/", "* /").replace("/*", "/ *")
    return out


def py_string(text: str) -> str:
    """A Python string literal of any text, ASCII only (``ascii`` escapes quotes, backslashes,
    line separators and every non-ASCII character), so it cannot end early or span lines.
    Double-quoted where the text holds no double quote (``ascii`` then escapes no quote at all)."""
    literal = ascii(str(text))
    if literal.startswith("'") and '"' not in str(text):
        return '"' + literal[1:-1] + '"'
    return literal


def hex_digest(text: str) -> str:
    """A SHA-256 hex digest as is; anything else is refused (it is printed where nothing is escaped)."""
    if not (isinstance(text, str) and len(text) == 64 and all(c in "0123456789abcdef" for c in text)):
        raise LiteralError(f"{text!r} is not a SHA-256 hex digest")
    return text
