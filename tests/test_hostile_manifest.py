"""Manifests are parsed with limits: one line naming the edge (exit 2), never a hang or a traceback.

The CLI cases run ``export`` in a subprocess; the property tests feed thousands of generated
documents and expressions to the parser in-process (and a few through the CLI).
"""

from __future__ import annotations

import copy
import json
import time
import warnings
from pathlib import Path

import pytest
from _hostile import cli, json_get, json_paths, refused, tree
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from travkan_codegen.emit import render
from travkan_codegen.errors import InputError
from travkan_codegen.ir import expr as grammar
from travkan_codegen.ir.manifest import IR, MAX_BYTES

TINY = Path(__file__).resolve().parent / "golden" / "tiny_lite.json"
BASE = json.loads(TINY.read_text())


def _symbolic(data: dict) -> dict:
    return next(e for e in data["layers"][0]["edges"] if e["kind"] == "symbolic")


def _edit(change) -> dict:
    data = copy.deepcopy(BASE)
    change(data)
    return data


def _set_edge(**fields):
    return lambda d: _symbolic(d).update(fields)


DEEP = "@deep@"  # replaced by 100 000 nested lists in the file text (json.dumps cannot write them)


def _deep(d):
    d["report"] = {"deep": DEEP}


CLI_CASES = {  # the failures seen in the field: each once through the CLI
    "exponent tower": (_set_edge(expr="x**(10**10**10)"), "edge (1, 0)"),
    "param 1e300": (_set_edge(params={"p0": 1e300, "p1": 1.0}), "edge (1, 0)"),
    "bias 1e300": (lambda d: d["layers"][0]["bias"].__setitem__(0, 1e300), "layers[0]: bias"),
    "std 1e-320": (lambda d: d["normalization"]["std"].__setitem__(0, 1e-320), "normalization"),
    "log(-1)": (_set_edge(expr="p0*x + log(-1)"), "edge (1, 0)"),
    "division by zero": (_set_edge(expr="p0*x/0"), "edge (1, 0)"),
    "inverted domain": (_set_edge(domain=[5.0, -5.0]), "edge (1, 0): domain"),
    "huge grid": (lambda d: d["layers"][0]["grids"].__setitem__(0, [float(i) for i in range(400_000)]), "knots"),
    "deep nesting": (_deep, "nested"),
    "threshold 3e38": (lambda d: d.update(deployment={"threshold": 3e38}),
                       "invalid IR manifest: deployment.threshold 3e+38 is not a float32 value"),
}


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_bad_manifest_is_one_line_through_the_cli(tmp_path, case):
    change, needle = CLI_CASES[case]
    (tmp_path / "bad.json").write_text(json.dumps(_edit(change)).replace(f'"{DEEP}"', "[" * 100_000 + "]" * 100_000))
    before = tree(tmp_path)
    t0 = time.perf_counter()
    r = cli(tmp_path, "export", "--target", "c", "--form", "lite", "--lite", "bad.json", "--out", "gen", timeout=120)
    refused(r, needle, tmp_path, before)
    assert "--lite bad.json" in r.err and time.perf_counter() - t0 < 60


def test_an_oversized_file_is_refused_before_it_is_parsed(tmp_path):
    (tmp_path / "big.json").write_bytes(b" " * (MAX_BYTES + 1))
    before = tree(tmp_path)
    refused(cli(tmp_path, "export", "--target", "numpy", "--lite", "big.json", "--out", "g"), "MiB", tmp_path, before)


def _refusal(data) -> str:
    with pytest.raises(InputError) as exc:
        IR.from_dict(data, "--lite m.json")
    message = str(exc.value)
    assert message.startswith("--lite m.json: invalid IR manifest: ") and "\n" not in message
    return message


def _balanced(leaves: int) -> str:
    """x+x+... as a balanced tree: many nodes, little depth."""
    return "x" if leaves == 1 else f"({_balanced(leaves // 2)}+{_balanced(leaves - leaves // 2)})"


@pytest.mark.parametrize("expr, needle", [
    ("__import__('os').system('touch PWNED')", "parsable"),
    ("x.real", "Attribute"),
    ("(x**8)**8", "power of a power"),
    ("x**0.5", "exponent"),
    ("x**p0", "exponent"),
    ("x**9", "exponent"),
    ("exp(exp(exp(exp(x))))", "not finite"),
    ("p0*x/(x - x)", "not finite"),
    ("sqrt(-1 + 0*x)", "not finite"),
    ("exp(100)*x", "not finite"),
    ("1" + "0" * 300 + "*x", "larger than"),
    ("1e39*x", "float32"),
    ("1j*x", "real number"),
    ("'x'", "real number"),
    ("x if x else x", "IfExp"),
    ("-" * 300 + "x", "deeper"),
    (_balanced(64), "nodes"),
    ("x" + " " * 500, "longer"),
    ("lambda: 0", "Lambda"),
    ("exp(x, x)", "one argument"),
    ("gamma(x)", "may be called"),
    ("x\u2028", "printable ASCII"),
])
def test_expression_outside_the_grammar_names_the_edge(expr, needle):
    message = _refusal(_edit(_set_edge(expr=expr)))
    assert "edge (1, 0)" in message and needle in message, message


def test_an_invalid_escape_in_an_expression_is_refused_without_a_warning():
    """Python's parser warns of '\\.' in a string literal; the refusal is the one line there is."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(grammar.ExprError, match="real number"):
            grammar.parse("'\\.'*x", {})


@pytest.mark.parametrize("change, needle", [
    (_set_edge(params={"x": 1.0, "p1": 1.0}), "p0..p99"),
    (_set_edge(params={f"p{i}": 1.0 for i in range(20)}), "parameters"),
    (_set_edge(domain=[0.0, 1e39]), "domain"),
    (_set_edge(family="a\nb"), "family"),
    (_set_edge(params={"p0": 10**400, "p1": 1.0}), "does not fit a float64"),
    (_set_edge(params={"p0": True, "p1": 1.0}), "bool"),
    (_set_edge(fit_error={"rms": float("inf")}), "finite"),
    (lambda d: d["model"].__setitem__("sha256", '"; system("x"); "'), "sha256"),
    (lambda d: d["model"].__setitem__("widths", [2, 10**6, 2]), "widths"),
    (lambda d: d["model"].__setitem__("widths", [2] * 50), "widths"),
    (lambda d: d["normalization"]["mean"].__setitem__(0, 1e39), "float32"),
    (lambda d: d["layers"][0]["grids"].__setitem__(0, [t * 1e-39 for t in d["layers"][0]["grids"][0]]), "too close"),
    (lambda d: d.__setitem__("layers", [d["layers"][0]] * 100), "layers"),
    (lambda d: d["generator"].__setitem__("name", "x" * 1000), "generator"),
    (lambda d: d["layers"][0]["edges"][0].__setitem__("reason", "\x1b[2J"), "reason"),
    (lambda d: d.__setitem__("layers", {"0": 1}), "layers"),
    (lambda d: d.__setitem__("deployment", {"threshold": 1e300}), "deployment.threshold"),
    (lambda d: d["layers"][0].__setitem__("edges", [{"i": 0, "j": 0, "kind": "pruned"}] * 16385), "16384 edges"),
    (lambda d: d.__setitem__("deployment", []), "deployment"),
    (lambda d: (d["model"].__setitem__("feature_names", ["rem_mean", "f1"]),
                d.__setitem__("deployment", {"intensity_scales": {"rem": 1e-320}})), "deployment.intensity_scales"),
    (lambda d: d.__setitem__("deployment", {"intensity_scales": {"refl": 255.0}}), "deployment.intensity_scales"),
])
def test_bad_field_is_refused_in_one_line(change, needle):
    message = _refusal(_edit(change))
    assert needle in message, message


# -- property tests: thousands of generated documents -------------------------------------------
JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
                    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
                    max_leaves=12)


PATHS = list(json_paths(BASE))[1:]


def _mutated(path, value) -> dict:
    data = copy.deepcopy(BASE)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def _parse_within_a_second(data):
    t0 = time.process_time()  # CPU seconds: a shared machine's scheduling is not the parser's time
    try:
        ir = IR.from_dict(data, "--lite m.json")
    except InputError as exc:
        assert "\n" not in str(exc)
        ir = None
    assert time.process_time() - t0 < 1.0
    return ir


@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(PATHS), JSON)
def test_any_mutated_manifest_parses_or_is_refused(path, value):
    _parse_within_a_second(_mutated(path, value))


NUMBERS = st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**30, 10**30) | st.sampled_from(
    [0.0, -0.0, 1e-320, 1e-45, 3.4e38, 3.5e38, 1e300, -1e300])


FLOAT_PATHS = [p for p in PATHS if type(json_get(BASE, p)) is float]


@pytest.mark.filterwarnings("error::RuntimeWarning")  # rendering an extreme but valid manifest prints nothing
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(FLOAT_PATHS), NUMBERS), min_size=1, max_size=4))
def test_a_manifest_that_validates_renders_in_both_targets(changes):
    """Whatever the checks accept, the emitters can print: no overflow, no complex constant."""
    data = copy.deepcopy(BASE)
    for path, value in changes:
        json_get(data, path[:-1])[path[-1]] = value
    ir = _parse_within_a_second(data)
    if ir is not None:
        try:
            render(ir, "c", "tk_prop")
            render(ir, "numpy", "tk_prop")
        except InputError as exc:  # a product of checked factors beyond float32: refused in one line
            assert "\n" not in str(exc) and "no literal" in str(exc)


TOKENS = st.sampled_from(["x", "p0", "p1", "+", "-", "*", "/", "**", "(", ")", "2", "3", "9", "0", "1e38", "0.5",
                          "exp(", "log(", "sqrt(", "tanh(", "Abs(", "sin(", ",", " ", "__", ".", "[", "'", "j",
                          "lambda", "\\", "\n", "10**10**10"])


@settings(max_examples=3000, deadline=None)
@given(st.lists(TOKENS, max_size=30).map("".join) | st.text(max_size=60))
def test_any_expression_parses_checks_and_prints_or_is_refused(text):
    t0 = time.process_time()
    params = {"p0": 1.5, "p1": -0.25}
    try:
        tree_ = grammar.parse(text, params)
        grammar.check(tree_, params, (-5.0, 5.0))
    except grammar.ExprError:
        return
    finally:
        assert time.process_time() - t0 < 1.0
    import sympy

    from travkan_codegen.emit.printers import KanCPrinter

    expr = grammar.to_sympy(tree_, {"x": sympy.Symbol("x"), "p0": sympy.Float(1.5), "p1": sympy.Float(-0.25)})
    assert not expr.has(sympy.zoo, sympy.nan, sympy.I, sympy.oo, -sympy.oo)
    KanCPrinter("f32", {"x": "in[0]"}).doprint(expr)


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(PATHS), JSON)
def test_cli_round_trip_of_generated_manifests(tmp_path_factory, path, value):
    folder = tmp_path_factory.mktemp("roundtrip")
    (folder / "m.json").write_text(json.dumps(_mutated(path, value)))
    before = tree(folder)
    r = cli(folder, "export", "--target", "numpy", "--form", "lite", "--lite", "m.json", "--out", "gen", "--quiet")
    assert "Traceback" not in r.err
    if r.rc != 0:
        refused(r, "--lite m.json", folder, before)
    else:
        assert sorted(p.name for p in (folder / "gen").iterdir()) == ["travkan_lite.py"]
