"""Literal printer round trips and C identifier validation."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from travkan_codegen.emit import env, literals
from travkan_codegen.errors import InputError


def test_doctests():
    assert doctest.testmod(literals).failed == 0
    assert doctest.testmod(env).failed == 0


def _values(rng) -> np.ndarray:
    mags = 10.0 ** rng.uniform(-40, 38, 4000)
    special = [0.0, -0.0, 1.0, -1.0, 1e-45, 1.4e-45, 3.4028234e38, 1.17549435e-38, 0.1, 1 / 3]
    return np.concatenate([mags * rng.choice([-1, 1], mags.size), special])


def test_f32_literals_round_trip_bit_exact():
    v = _values(np.random.default_rng(0)).astype(np.float32)
    texts = [literals.c_float(x, "f32") for x in v]
    assert all(t.endswith("f") and ("." in t or "e" in t) for t in texts)
    back = np.array([np.float32(t[:-1]) for t in texts], dtype=np.float32)
    assert np.array_equal(back.view(np.uint32), v.view(np.uint32))


def test_f64_literals_round_trip_bit_exact():
    v = np.concatenate([_values(np.random.default_rng(1)), 10.0 ** np.random.default_rng(2).uniform(-300, 300, 2000)])
    back = np.array([float(literals.c_float(x, "f64")) for x in v])
    assert np.array_equal(back.view(np.uint64), v.view(np.uint64))


def test_nonfinite_and_overflow_refused():
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError):
            literals.c_float(bad, "f64")
    with pytest.raises(ValueError):
        literals.c_float(1e39, "f32")


def test_c_string_escapes():
    assert literals.c_string('a"b\\c?') == '"a\\"b\\\\c\\?"'
    assert literals.c_string("é\n\x00") == '"\\303\\251\\012\\000"'  # octal escapes never run on


@pytest.mark.parametrize("name", ["int", "double", "restrict", "9lives", "a-b", "", "a b", "_x", "x" * 41, "main",
                                  "class", "ünïcode"])
def test_bad_identifiers_refused(name):
    with pytest.raises(InputError, match="^name "):
        env.check_c_identifier(name)


def test_good_identifier():
    assert env.check_c_identifier("travkan_lite2") == "travkan_lite2"
