"""Checkpoints, feature tables and degenerate training data as a careless or hostile user gives them.

Bad files are one line and exit 2 before any work; degenerate but valid data (a constant column,
one row, values near 1e30) trains. CLI cases run in a subprocess; the table property test feeds
thousands of generated .npz files to ``load_table`` in-process.
"""

from __future__ import annotations

import io
import shutil
import time
import zipfile

import numpy as np
import pytest
import torch
from _hostile import cli, refused, rewrite_checkpoint, tree, write_model_and_lite, write_recipe, write_scans, write_table
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from travkan_codegen.data.table import REQUIRED, load_table
from travkan_codegen.errors import InputError
from travkan_codegen.model.checkpoint import load_checkpoint
from travkan_codegen.model.kan import KANLayer, b_spline_basis


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("data")
    write_model_and_lite(folder)
    write_table(folder / "t.npz")
    write_table(folder / "empty.npz", X=np.zeros((0, 4)))
    write_recipe(folder / "r.toml")
    return folder


def _copy(files, tmp_path, *names):
    for name in names:
        shutil.copy(files / name, tmp_path / name)


# -- checkpoints ---------------------------------------------------------------------------------
@pytest.mark.parametrize("state, needle", [
    ({"layers.0.coef": torch.full((4, 3, 8), float("nan"))}, "checkpoint holds NaN or Inf in layers.0.coef"),
    ({"norm_std": torch.zeros(4)}, "checkpoint holds a normalisation std <= 0 in norm_std"),
])
def test_checkpoint_with_nan_weights_or_zero_std_is_one_line(tmp_path, files, state, needle):
    _copy(files, tmp_path, "model.pt")
    rewrite_checkpoint(tmp_path / "model.pt", state=state)
    before = tree(tmp_path)
    r = cli(tmp_path, "export", "--target", "c", "--form", "spline", "--model", "model.pt", "--out", "gen")
    refused(r, f"--model model.pt: {needle}", tmp_path, before)


@pytest.mark.parametrize("meta, state, needle", [
    ({"widths": [4, 10**9, 2]}, None, "metadata widths"),
    ({"grid_size": 10**9}, None, "grid_size"),
    ({"widths": [4, 60000, 2], "grid_size": 60000}, None, "parameters"),
    ({"k": 50}, None, "metadata k"),
    ({"grid_eps": "x"}, None, "grid_eps"),
    ({"widths": [4, 3]}, None, "widths"),
    ({"feature_names": ["f0", "f1", "f2"]}, None, "widths"),
    (None, {"norm_std": torch.full((4,), -1.0)}, "std <= 0"),
    (None, {"norm_mean": torch.full((4,), float("inf"))}, "NaN or Inf in norm_mean"),
    (None, {"layers.1.scale_sp": torch.full((3, 2), float("-inf"))}, "NaN or Inf"),
    ({"deployment": {"threshold": 1e300}}, None, "threshold 1e[+]300 is not a finite number inside the float32"),
    ({"deployment": {"threshold": "0"}}, None, "threshold '0' is not a finite number"),
    ({"deployment": {"threshold": 3e38}}, None, "threshold 3e[+]38 is not a float32 value"),
    ({"deployment": []}, None, "deployment metadata is not an object"),
])
def test_checkpoint_metadata_and_values_are_checked_before_anything_is_built(tmp_path, files, meta, state, needle):
    _copy(files, tmp_path, "model.pt")
    rewrite_checkpoint(tmp_path / "model.pt", meta=meta, state=state)
    t0 = time.process_time()
    with pytest.raises(InputError, match=needle) as exc:
        load_checkpoint(tmp_path / "model.pt")
    assert time.process_time() - t0 < 5 and str(tmp_path / "model.pt") in str(exc.value)


@pytest.mark.parametrize("verb", ["export", "evaluate", "map"])
def test_threshold_that_is_not_a_float32_value_is_refused_naming_the_model(tmp_path, files, verb):
    """export said "manifest: threshold ... not a float32 value" for a .pt, without its path; evaluate
    and map used the same file. Now all three refuse it on loading, naming --model and the file."""
    _copy(files, tmp_path, "model.pt", "t.npz")
    rewrite_checkpoint(tmp_path / "model.pt", meta={"deployment": {"threshold": 3e38}})
    argv = {"export": ["export", "--target", "c", "--form", "spline", "--model", "model.pt", "--out", "gen"],
            "evaluate": ["evaluate", "--test", "t.npz", "--models", "model.pt"],
            "map": ["map", "--dataset", "semantickitti", "--root", "scans", "--model", "model.pt", "--out", "m"]}[verb]
    if verb == "map":
        write_scans(tmp_path / "scans", n=1)
    before = tree(tmp_path)
    flag = "--models" if verb == "evaluate" else "--model"
    refused(cli(tmp_path, *argv), f"{flag} model.pt: its threshold 3e+38 is not a float32 value", tmp_path, before)


def test_tiny_std_that_float32_cannot_invert_is_one_line(tmp_path, files):
    _copy(files, tmp_path, "model.pt")
    rewrite_checkpoint(tmp_path / "model.pt", state={"norm_std": torch.full((4,), 1e-40)})
    before = tree(tmp_path)
    r = cli(tmp_path, "export", "--target", "numpy", "--form", "spline", "--model", "model.pt", "--out", "gen")
    refused(r, "--model model.pt: lowers to an invalid IR: normalization", tmp_path, before)


# -- feature tables ------------------------------------------------------------------------------
@pytest.mark.parametrize("dtype, needle", [(str, "X holds <U"), (complex, "X holds complex128")])
def test_table_with_string_or_complex_x_is_refused_by_train(tmp_path, files, dtype, needle):
    write_table(tmp_path / "bad.npz", X=np.random.default_rng(0).normal(size=(300, 4)).astype(dtype), raw=True)
    _copy(files, tmp_path, "t.npz", "r.toml")
    before = tree(tmp_path)
    r = cli(tmp_path, "train", "--train", "bad.npz", "--val", "t.npz", "--out", "m.pt", "--config", "r.toml", "--quiet")
    refused(r, f"--train bad.npz: {needle}", tmp_path, before)


def test_single_class_validation_table_is_refused_before_training(tmp_path, files):
    """No threshold can be chosen on it: one line before any epoch, and (off a terminal) no progress bar."""
    write_table(tmp_path / "one.npz", raw=True, y=np.ones(300, np.int8))
    _copy(files, tmp_path, "t.npz", "r.toml")
    before = tree(tmp_path)
    t0 = time.perf_counter()
    r = cli(tmp_path, "train", "--train", "t.npz", "--val", "one.npz", "--out", "m.pt", "--config", "r.toml")
    refused(r, "--val one.npz: the validation table holds a single class", tmp_path, before)
    assert time.perf_counter() - t0 < 60


@pytest.mark.parametrize("verb", ["verify", "explain", "symbolic-test"])
def test_zero_row_table_is_refused_before_the_work(tmp_path, files, verb):
    _copy(files, tmp_path, "model.pt", "lite.json", "t.npz", "empty.npz")
    argv = {"verify": ["verify", "--model", "model.pt", "--lite", "lite.json", "--data", "empty.npz"],
            "explain": ["explain", "--model", "model.pt", "--lite", "lite.json", "--data", "empty.npz", "--out", "ex"],
            "symbolic-test": ["symbolic", "--model", "model.pt", "--data", "t.npz", "--test", "empty.npz",
                              "--out", "l.json", "--quiet"]}[verb]
    before = tree(tmp_path)
    t0 = time.perf_counter()
    r = cli(tmp_path, *argv)
    refused(r, "empty.npz: the table is empty", tmp_path, before)
    assert time.perf_counter() - t0 < 120


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _bomb(path):
    """A 1 KB .npz whose X header claims 4e12 float64 values (and holds 32 bytes)."""
    with zipfile.ZipFile(path, "w") as z:
        x = io.BytesIO()
        np.lib.format.write_array_header_1_0(x, {"descr": "<f8", "fortran_order": False, "shape": (10**12, 4)})
        z.writestr("X.npy", x.getvalue() + bytes(32))
        for key, value in (("y", np.zeros(2, np.int8)), ("feature_names", np.array(["a", "b", "c", "d"])),
                           ("frame_id", np.array(["s", "s"])), ("cell_id", np.zeros(2, np.int32))):
            data = io.BytesIO()
            np.lib.format.write_array(data, value)
            z.writestr(f"{key}.npy", data.getvalue())


@pytest.mark.parametrize("make, needle", [
    (lambda p: write_table(p, y=np.full(300, 0.5)), "y holds float64"),
    (lambda p: write_table(p, y=np.full(300, 5)), "y must be 0 or 1"),
    (lambda p: write_table(p, feature_names=np.array([b"f0", b"f1", b"f2", b"f3"])), "feature_names holds |S2"),
    (lambda p: write_table(p, X=np.zeros(300), raw=True), "X has shape"),
    (lambda p: write_table(p, X=np.full((300, 4), 1e300), raw=True), "float32 range"),
    (lambda p: write_table(p, cell_id=np.full(300, -1)), "cell_id"),
    (lambda p: write_table(p, frame_id=np.array(["x" * 5000] * 300)), "frame ids"),
    (lambda p: np.savez(p, X=np.array([{"a": 1}], dtype=object), y=np.zeros(1), feature_names=np.array(["a"]),
                        frame_id=np.array(["s"]), cell_id=np.zeros(1, np.int32)), "X holds object"),
    (lambda p: np.save(p.with_suffix(".npy"), np.zeros(3)) or p.with_suffix(".npy").rename(p), "single .npy"),
    (lambda p: p.write_bytes(b"PK\x03\x04garbage"), "not a readable"),
    (_bomb, "GiB"),
    (lambda p: write_table(p, names=["rem_mean", "f1", "f2", "f3"], intensity_channels=np.array(["rem"]),
                           intensity_scales=np.array([1e-320])), "intensity scale of remission is 1e-320"),
    (lambda p: write_table(p, intensity_channels=np.array(["zzz"]), intensity_scales=np.array([1.0])),
     "unknown intensity channel 'zzz'"),
    (lambda p: write_table(p, intensity_channels=np.array(["rem", "refl"]), intensity_scales=np.array([1.0])),
     "matching 1-D lists"),
])
def test_malformed_table_is_one_line(tmp_path, make, needle):
    make(tmp_path / "bad.npz")
    t0 = time.process_time()
    with pytest.raises(InputError, match=f"--test {tmp_path / 'bad.npz'}: .*" + needle.replace("|", "\\|")):
        load_table(tmp_path / "bad.npz", "--test")
    assert time.process_time() - t0 < 1.0


DTYPES = st.sampled_from([np.float32, np.float64, np.int8, np.int64, np.uint8, np.bool_, np.complex64, "U3", "S3",
                          np.float16])
ARRAY = st.tuples(DTYPES, st.lists(st.integers(0, 5), min_size=0, max_size=3)).map(
    lambda t: np.zeros(t[1], dtype=t[0]) if t[0] not in ("U3", "S3") else np.full(t[1], "ab", dtype=t[0]))


@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                     HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(REQUIRED + ("extra",)), ARRAY, max_size=6),
       st.sampled_from([None, np.nan, np.inf, 1e39, -1]))
def test_any_generated_table_loads_or_is_one_line(tmp_path_factory, arrays, poison):
    path = tmp_path_factory.getbasetemp() / "prop.npz"
    if poison is not None and "X" in arrays and arrays["X"].size and arrays["X"].dtype.kind == "f":
        arrays["X"] = arrays["X"].astype(np.float64)
        arrays["X"].flat[0] = poison
    path.write_bytes(_npz_bytes(**arrays))
    t0 = time.process_time()
    try:
        table = load_table(path, "--train", min_rows=0)
    except InputError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(f"--train {path}: ")
    else:
        assert table.X.dtype == np.float32 and np.isfinite(table.X).all() and table.X.shape[1] == len(table.feature_names)
    assert time.process_time() - t0 < 1.0


# -- degenerate but valid training data ------------------------------------------------------------
def _columns(kind: str) -> np.ndarray:
    X = np.random.default_rng(1).normal(size=(300, 4))
    if kind == "constant column":
        X[:, 1] = 0.0
    elif kind == "constant column at 1e30":
        X[:, 1] = 1e30
    elif kind == "column at 1e30":
        X[:, 1] *= 1e30
    elif kind == "single row":
        X = X[:1]
    return X


@pytest.mark.parametrize("kind", ["constant column", "constant column at 1e30", "column at 1e30", "single row"])
def test_degenerate_but_valid_data_trains(tmp_path, files, kind):
    write_table(tmp_path / "train.npz", X=_columns(kind))
    _copy(files, tmp_path, "t.npz", "r.toml")
    r = cli(tmp_path, "train", "--train", "train.npz", "--val", "t.npz", "--out", "m.pt", "--config", "r.toml", "--quiet")
    assert r.rc == 0 and "Traceback" not in r.err, r.err
    model = load_checkpoint(tmp_path / "m.pt")
    assert all(bool(torch.isfinite(v).all()) for v in model.state_dict().values())


def test_a_constant_column_goes_through_the_whole_pipeline(tmp_path, files):
    """A sensor without remission gives a constant column: symbolic, export and verify accept it."""
    write_table(tmp_path / "train.npz", X=_columns("constant column"))
    _copy(files, tmp_path, "t.npz", "r.toml")
    steps = [["train", "--train", "train.npz", "--val", "t.npz", "--out", "m.pt", "--config", "r.toml", "--quiet"],
             ["symbolic", "--model", "m.pt", "--data", "train.npz", "--val", "t.npz", "--test", "t.npz", "--best-effort",
              "--out", "l.json", "--quiet"],
             ["export", "--target", "c", "--model", "m.pt", "--lite", "l.json", "--out", "gen", "--quiet"]]
    if shutil.which("gcc"):
        steps.append(["verify", "--model", "m.pt", "--lite", "l.json", "--data", "t.npz"])
    for argv in steps:
        r = cli(tmp_path, *argv)
        assert r.rc == 0 and "Traceback" not in r.err, f"{argv[0]}: {r.out}{r.err}"


def test_knots_all_equal_give_zero_bases_not_an_index_error():
    grid = torch.zeros(2, 12)
    x = torch.tensor([[0.0, 1.0], [-1.0, 0.0]])
    assert torch.equal(b_spline_basis(x, grid, 3), torch.zeros(2, 2, 8))


def test_constant_samples_keep_a_unit_grid():
    layer = KANLayer(2, 1, grid_size=4, k=3)
    x = torch.stack([torch.full((50,), 7.0), torch.linspace(-1, 1, 50)], dim=1)
    layer.update_grid_from_samples(x)
    inner = layer.grid[0, 3:-3]
    assert torch.all(inner[1:] > inner[:-1]) and float(inner[0]) == pytest.approx(6.0)
