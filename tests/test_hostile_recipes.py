"""Training recipes: every key typed and ranged before any work (one line, exit 2, nothing written),
and what train accepts the rest of the toolchain takes (the IR's widths, orders, knots, float32).
CLI cases run in a subprocess; the property test feeds thousands of generated TOML documents to
``load_config`` in-process."""

from __future__ import annotations

import math
import time

import pytest
from _hostile import TINY_RECIPE, cli, refused, tree, write_recipe, write_table
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from travkan_codegen.errors import InputError
from travkan_codegen.ir.expr import F32_MAX
from travkan_codegen.ir.manifest import MAX_KNOTS, MAX_WIDTH
from travkan_codegen.model.training import TrainConfig, check_size, load_config

TRAIN = ["train", "--train", "t.npz", "--val", "t.npz", "--out", "m.pt", "--quiet"]
BAD_RECIPES = {  # the reported ones, each once through the CLI
    "negative lr": ("lr = -0.1", "lr = -0.1 must be >= 0"),
    "NaN lr": ("lr = nan", "lr = nan must be a finite number"),
    "string lr": ('lr = "fast"', "lr = 'fast' must be a finite number"),
    "zero batch": ("batch_size = 0", "batch_size = 0 must be >= 1"),
    "zero hidden": ("hidden = 0", "hidden = 0 must be >= 1"),
    "negative hidden": ("hidden = -3", "hidden = -3 must be >= 1"),
    "zero k": ("k = 0", "k = 0 must be >= 1"),
    "fractional k": ("k = 2.5", "k = 2.5 must be an integer"),
    "negative clip": ("norm_clip = -1.0", "norm_clip = -1.0 must be > 0"),
    "growing plateau": ("plateau_factor = 2.0", "plateau_factor = 2.0 must be < 1"),
    "grid_eps 7": ("grid_eps = 7.0", "grid_eps = 7.0 must be <= 1"),
    "unknown stage key": ("[[stages]]\ngrid = 4\nepochs = 1\nwarmup = 3",
                          "each [[stages]] needs integer 'grid' and 'epochs' (and nothing else)"),
    "memory bomb": ("hidden = 400\n[[stages]]\ngrid = 1000\nepochs = 1", "GiB"),
    "too many edges": ("hidden = 4000\n[[stages]]\ngrid = 4\nepochs = 1", "more than an IR manifest may hold"),
}


@pytest.fixture
def work(tmp_path):
    write_table(tmp_path / "t.npz")
    return tmp_path


@pytest.mark.parametrize("case", sorted(BAD_RECIPES))
def test_bad_recipe_is_one_line_before_training(work, case):
    text, needle = BAD_RECIPES[case]
    top, _, tables = TINY_RECIPE.partition("[[stages]]")
    key = text.split("=")[0].strip()
    top = "".join(line for line in top.splitlines(keepends=True) if line.split("=")[0].strip() != key)
    body = f"{top}{text}\n" if "[[stages]]" in text else f"{top}{text}\n[[stages]]{tables}"
    if "[[stages]]" in text and "hidden" in text:
        body = text + "\n"
    write_recipe(work / "r.toml", body)
    before = tree(work)
    r = cli(work, *TRAIN, "--config", "r.toml")
    refused(r, needle, work, before)
    assert r.err.startswith("travkan-codegen: error: --config r.toml: "), r.err


@pytest.mark.parametrize("argv, needle", [
    (["--config", "."], "--config .: not a regular file"),
    (["--config", "/dev/zero"], "--config /dev/zero: not a regular file"),
    (["--config", "r.toml", "--hidden", "0"], "--hidden/--seed: hidden = 0 must be >= 1"),
    (["--config", "r.toml", "--seed", str(2**70)], "seed = 1180591620717411303424 must be <= "),
])
def test_bad_recipe_arguments_are_one_line(work, argv, needle):
    write_recipe(work / "r.toml")
    before = tree(work)
    refused(cli(work, *TRAIN, *argv), needle, work, before)


def test_a_diverging_recipe_is_refused_and_writes_no_model(work):
    write_recipe(work / "r.toml", TINY_RECIPE.replace("hidden = 3", "hidden = 3\nlr = 1e30"))
    before = tree(work)
    refused(cli(work, *TRAIN, "--config", "r.toml"), "training diverged", work, before)


@pytest.mark.parametrize("text, needle", [
    ("hidden = 1000000000", "hidden = 1000000000 must be <= 4096"),
    ("k = 6", "k = 6 must be <= 5"),
    ("[[stages]]\ngrid = 1000000000\nepochs = 1", "grid = 1000000000 must be <= 1024"),
    ("[[stages]]\ngrid = 4\nepochs = 1000000000000", "epochs = 1000000000000 must be <= 100000"),
    ("norm_clip = 1e300", "norm_clip = 1e+300 must be <= 1e+06"),
    ("lr = " + "9" * 400, "lr = " + "9" * 37 + "... must be a finite number"),
    ("lr = " + "9" * 5000, "not valid TOML"),
    ("a = " + "{ b = " * 2000 + "1" + "}" * 2000, "not valid TOML"),
    ('"a\\nb" = 1', "unknown training option(s) a\nb"),
    ("stages = 3", "stages must be a non-empty list"),
    ("prune = 1", "prune must be a [prune] table"),
    ("model = [1, 2]", "model = [1, 2] must be a string"),
    ("\udcff", "not valid TOML"),
])
def test_recipe_values_the_toolchain_cannot_take_are_refused(tmp_path, text, needle):
    (tmp_path / "r.toml").write_bytes(text.encode("utf-8", "surrogateescape"))
    with pytest.raises(InputError) as exc:
        load_config(tmp_path / "r.toml")
    assert str(exc.value).startswith(f"config {tmp_path / 'r.toml'}: ") and needle in str(exc.value), str(exc.value)


def test_an_oversized_recipe_is_refused_unread(tmp_path):
    (tmp_path / "r.toml").write_text("# " + "x" * (2 << 20))
    with pytest.raises(InputError, match="KiB"):
        load_config(tmp_path / "r.toml")


# -- property test: thousands of generated recipes -----------------------------------------------
KEYS = sorted(set(TrainConfig.__dataclass_fields__) - {"stages", "prune"}) + ["junk", "Hidden", ""]
VALUES = st.one_of(
    st.integers(-10**6, 10**12).map(str), st.floats(allow_nan=True, allow_infinity=True).map(
        lambda v: "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)),
    st.sampled_from(["true", '"x"', "[1, 2]", "{ a = 1 }", "0", "1", "5", "0.5", "1e-3", "-0", "2.5"]))
STAGE = st.fixed_dictionaries({"grid": VALUES, "epochs": VALUES}, optional={"extra": VALUES})
DOCUMENT = st.tuples(st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=6), st.lists(STAGE, max_size=3),
                     st.one_of(st.none(), st.dictionaries(st.sampled_from(["epochs", "grid", "distill", "x"]), VALUES,
                                                          max_size=3)))


def _toml(doc) -> str:
    top, stages, prune = doc
    lines = [f'"{k}" = {v}' for k, v in top.items()]
    for s in stages:
        lines += ["[[stages]]"] + [f"{k} = {v}" for k, v in s.items()]
    if prune is not None:
        lines += ["[prune]"] + [f"{k} = {v}" for k, v in prune.items()]
    return "\n".join(lines) + "\n"


@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                     HealthCheck.too_slow])
@given(st.one_of(DOCUMENT.map(_toml), st.text(max_size=200)))
def test_any_generated_recipe_loads_in_range_or_is_one_line(tmp_path_factory, text):
    path = tmp_path_factory.getbasetemp() / "prop.toml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    t0 = time.process_time()
    try:
        cfg = load_config(path)
        check_size(cfg, 36, "--config prop.toml")
    except InputError as exc:
        assert str(exc).startswith(f"config {path}: ") or str(exc).startswith("--config prop.toml: ")
    else:  # what train accepts, the IR can describe and the C can print
        assert 1 <= cfg.k <= 5 and 1 <= cfg.hidden <= MAX_WIDTH and 0 < cfg.norm_clip <= F32_MAX
        assert all(s.grid + 2 * cfg.k + 1 <= MAX_KNOTS for s in cfg.stages) and 0 <= cfg.seed < 2**32
    assert time.process_time() - t0 < 1.0
