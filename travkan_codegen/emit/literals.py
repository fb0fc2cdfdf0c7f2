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


def _with_point(text: str) -> str:
    """C needs a '.' or an exponent for a floating constant ('3' would be an int)."""
    if "e" in text or "." in text:
        return text
    return text + ".0"


def c_float(value: float, precision: str) -> str:
    """Shortest decimal that round-trips in ``precision`` ('f32' adds the 'f' suffix)."""
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"cannot print a non-finite constant ({v!r}) as a C literal")
    if precision == "f32":
        with np.errstate(over="ignore"):
            v32 = np.float32(v)
        if not np.isfinite(v32):
            raise ValueError(f"{v!r} overflows float32")
        return _with_point(str(v32)) + "f"
    if precision == "f64":
        return _with_point(repr(v))
    raise ValueError(f"unknown precision {precision!r}")


def py_float(value: float) -> str:
    """A float64 literal for generated Python (repr round-trips exactly)."""
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"cannot print a non-finite constant ({v!r})")
    return _with_point(repr(v))


def c_floats(values, precision: str) -> list[str]:
    """Literals for a flat sequence (tables are laid out by the caller in read order)."""
    return [c_float(v, precision) for v in np.asarray(values, dtype=np.float64).ravel()]


def c_string(text: str) -> str:
    """A C string literal body (ASCII only, quotes/backslashes escaped, no trigraphs)."""
    out = []
    for ch in text:
        if ch in "\\\"":
            out.append("\\" + ch)
        elif ch == "?":
            out.append("\\?")
        elif ch == "\n":
            out.append("\\n")
        elif 32 <= ord(ch) < 127:
            out.append(ch)
        else:
            raise ValueError(f"non-ASCII or control character {ch!r} in a C string")
    return '"' + "".join(out) + '"'
