"""Feature tables and table folders as a hostile user (or a killed run) leaves them: members that
declare gigabytes are refused from their headers, shard names cannot collide, and a manifest cannot
lie (bounded JSON, counts in range, each shard once, no folder of an interrupted run scored as if it
were complete). CLI cases run in a subprocess."""

from __future__ import annotations

import io
import json
import shutil
import tracemalloc
import zipfile

import numpy as np
import pytest
from _hostile import cli, refused, tree, write_model, write_recipe, write_scans, write_table

from travkan_codegen.data.features import feature_names
from travkan_codegen.data.shards import MANIFEST, open_table, shard_stem
from travkan_codegen.data.table import load_table
from travkan_codegen.errors import InputError


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Scans of three sequences, a model of their 29 features, and a complete table folder of them."""
    folder = tmp_path_factory.mktemp("shards")
    write_scans(folder / "scans", n=1, sequences=("00", "01", "02"))
    write_model(folder / "model.pt", names=feature_names())
    r = cli(folder, "features", "--quiet", "--dataset", "semantickitti", "--root", "scans", "--out", "dir/")
    assert r.rc == 0, r.err
    return folder


@pytest.fixture
def work(tmp_path, built):
    shutil.copytree(built / "scans", tmp_path / "scans")
    shutil.copytree(built / "dir", tmp_path / "dir")
    shutil.copy(built / "model.pt", tmp_path / "model.pt")
    return tmp_path


def evaluate(folder, *args):
    return cli(folder, "evaluate", "--test", "dir", "--models", "model.pt", "--quiet", *args)


def edit_manifest(folder, change) -> None:
    path = folder / "dir" / MANIFEST
    m = json.loads(path.read_text())
    change(m)
    path.write_text(json.dumps(m))


# -- every member's declared size, from its header ---------------------------------------------
def _member_bomb(path, key: str, shape: tuple[int, ...], descr: str = "<U3") -> None:
    """A small .npz whose ``key`` member declares ``shape`` (and holds 20 MB of zeros, deflated to 20 KB)."""
    small = {"X": np.zeros((2, 4), np.float32), "y": np.zeros(2, np.int8), "feature_names": np.array(["a", "b", "c", "d"]),
             "frame_id": np.array(["s", "s"]), "cell_id": np.zeros(2, np.int32)}
    with zipfile.ZipFile(path, "w") as z:
        for k, v in small.items():
            if k != key:
                buf = io.BytesIO()
                np.lib.format.write_array(buf, v)
                z.writestr(f"{k}.npy", buf.getvalue())
        head = io.BytesIO()
        np.lib.format.write_array_header_1_0(head, {"descr": descr, "fortran_order": False, "shape": shape})
        z.writestr(f"{key}.npy", head.getvalue() + bytes(20_000_000), compress_type=zipfile.ZIP_DEFLATED)


@pytest.mark.parametrize("key, shape, descr, needle", [
    ("feature_names", (1_000_000_000,), "<U3", "GiB"),  # 11.2 GiB declared in 20 KB
    ("feature_names", (400_000_000,), "<U3", "X has shape (2, 4) but (400000000,) feature names"),  # 4.5 GiB
    ("intensity_channels", (400_000_000,), "<U3", "at most 2 channels"),
    ("intensity_scales", (700_000_000,), "<f8", "at most 2 channels"),
])
def test_every_member_is_checked_from_its_header_before_it_is_read(tmp_path, key, shape, descr, needle):
    """Before: train and evaluate allocated what feature_names / intensity_channels / intensity_scales
    declared (12 GiB from a 20 KB file), then a traceback; only X was checked."""
    _member_bomb(tmp_path / "bomb.npz", key, shape, descr)
    tracemalloc.start()
    try:
        with pytest.raises(InputError, match=f"--test {tmp_path / 'bomb.npz'}: .*" + needle.replace("(", r"\(")
                           .replace(")", r"\)")):
            load_table(tmp_path / "bomb.npz", "--test")
        assert tracemalloc.get_traced_memory()[1] < 2**20
    finally:
        tracemalloc.stop()


def test_member_bomb_through_train_and_a_table_folder_is_one_line(tmp_path):
    _member_bomb(tmp_path / "bomb.npz", "intensity_channels", (400_000_000,))
    (tmp_path / "dir").mkdir()
    _member_bomb(tmp_path / "dir" / "s0.npz", "feature_names", (1_000_000_000,))
    write_table(tmp_path / "t.npz")
    write_recipe(tmp_path / "r.toml")
    write_model(tmp_path / "model.pt")
    before = tree(tmp_path)
    refused(cli(tmp_path, "train", "--train", "bomb.npz", "--val", "t.npz", "--config", "r.toml", "--out", "m.pt"),
            "--train bomb.npz: intensity_channels and intensity_scales must be matching 1-D lists", tmp_path, before)
    refused(cli(tmp_path, "evaluate", "--test", "dir", "--models", "model.pt"), "s0.npz: its arrays take 11.2 GiB",
            tmp_path, before)


@pytest.mark.parametrize("dtype", [np.int64, np.uint16])
def test_integer_frame_ids_read_as_their_decimal_strings(tmp_path, dtype):
    """The README gives frame_id's dtype (strings); integers are accepted as their decimal strings."""
    write_table(tmp_path / "t.npz", frame_id=np.arange(300, dtype=dtype) // 10)
    table = load_table(tmp_path / "t.npz", "--test")
    assert table.frame_id.dtype.kind == "U" and table.frame_id[25] == "2"


# -- shard names that cannot collide ----------------------------------------------------------
@pytest.mark.parametrize("names", [("a b", "a_b"), ("%41", "A")])
def test_sequences_that_differ_in_sanitised_characters_get_their_own_shards(tmp_path, names):
    """Before: one shard a_b-000.npz, the cells of "a b" lost and those of "a_b" read twice."""
    pts = np.random.default_rng(0).uniform(-30, 30, size=(4000, 4)).astype("<f4")
    head = ("VERSION .7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 4000\nHEIGHT 1\n"
            "POINTS 4000\nDATA binary\n").encode()
    for i, name in enumerate(names):
        (tmp_path / "pcd" / name).mkdir(parents=True)
        (tmp_path / "pcd" / name / "000.pcd").write_bytes(head + (pts + i).astype("<f4").tobytes())
    args = ["features", "--quiet", "--unlabelled", "--dataset", "pcd", "--root", "pcd", "--intensity-scale", "255",
            "--sequences", ",".join(names)]
    assert cli(tmp_path, *args, "--out", "dir/").rc == 0
    assert cli(tmp_path, *args, "--out", "one.npz").rc == 0
    folder = open_table(tmp_path / "dir", "t")
    assert sorted(s.path.name for s in folder.shards) == sorted(f"{shard_stem(n)}-000.npz" for n in names)
    one = load_table(tmp_path / "one.npz", "t")
    assert len(folder) == len(one)
    got = np.concatenate([t.frame_id for t in folder.chunks()])
    assert sorted(got.tolist()) == sorted(one.frame_id.tolist())


@pytest.mark.parametrize("a, b", [("a b", "a_b"), ("run 1", "run_1"), ("r:1", "r_1"), ("x", ".x"), ("a%", "a%25"),
                                  ("é", "%C3%A9"), ("", "all")])
def test_shard_stem_is_injective_and_visible(a, b):
    assert shard_stem(a) != shard_stem(b) and not shard_stem(a).startswith(".") and "/" not in shard_stem(a)


def test_sequences_whose_names_differ_only_in_case_are_refused_naming_both(tmp_path):
    pts = np.random.default_rng(0).uniform(-30, 30, size=(100, 4)).astype("<f4")
    head = ("VERSION .7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 100\nHEIGHT 1\n"
            "POINTS 100\nDATA binary\n").encode()
    for name in ("Run", "run"):
        (tmp_path / "pcd" / name).mkdir(parents=True)
        (tmp_path / "pcd" / name / "000.pcd").write_bytes(head + pts.tobytes())
    before = tree(tmp_path)
    refused(cli(tmp_path, "features", "--unlabelled", "--dataset", "pcd", "--root", "pcd", "--sequences", "Run,run",
                "--out", "dir/"), "sequences 'Run' and 'run' differ only in case", tmp_path, before)


# -- manifests that lie -----------------------------------------------------------------
def _deep(folder):
    (folder / "dir" / MANIFEST).write_text("[" * 200_000)


LIES = [
    ("rows 1e20", lambda f: edit_manifest(f, lambda m: m["shards"]["00-000.npz"].update(rows=10**20)),
     "shard '00-000.npz' must have rows in 1..2147483647"),
    ("rows -1", lambda f: edit_manifest(f, lambda m: m["shards"]["00-000.npz"].update(rows=-1)), "shard '00-000.npz' must have rows"),
    ("rows true", lambda f: edit_manifest(f, lambda m: m["shards"]["00-000.npz"].update(rows=True)), "shard '00-000.npz' must have rows"),
    ("bytes 1.5", lambda f: edit_manifest(f, lambda m: m["shards"]["00-000.npz"].update(bytes=1.5)), "shard '00-000.npz' must have rows in 1..2147483647 and bytes in 1.."),
    ("200,000 nested [", _deep, "not a readable JSON table-folder manifest (nested too deeply)"),
    ("NaN", lambda f: (f / "dir" / MANIFEST).write_text('{"format": NaN}'), "not a readable JSON table-folder manifest (non-finite number NaN)"),
    ("65 MiB", lambda f: (f / "dir" / MANIFEST).write_text(" " * (65 * 2**20)), "larger than 64 MiB"),
    ("a shard listed five times", lambda f: edit_manifest(f, lambda m: m["sequences"].update(
        {"00": ["00-000.npz"] * 5})), "sequence '00' does not list its shards 00-000.npz, -001.npz, ... once each"),
    ("one shard for two sequences", lambda f: edit_manifest(f, lambda m: m["sequences"].update(
        {"01": ["00-000.npz"]})), "sequence '01' does not list its shards"),
    ("an unlisted shard", lambda f: edit_manifest(f, lambda m: m["shards"].update(
        {"zz-000.npz": {"rows": 1, "bytes": 1}})), "its shards are not those its sequences list"),
    ("an unknown key", lambda f: edit_manifest(f, lambda m: m.update(extra=1)), "its keys must be"),
    ("the old format", lambda f: edit_manifest(f, lambda m: m.update(format="travkan-codegen/table-shards/1")),
     "not a travkan-codegen/table-shards/2 manifest"),
]


@pytest.mark.parametrize("case, corrupt, needle", LIES)
def test_manifest_that_lies_is_refused_naming_it(work, case, corrupt, needle):
    corrupt(work)
    with pytest.raises(InputError) as exc:
        open_table(work / "dir", "--test")
    assert str(exc.value).startswith(f"--test {work / 'dir' / MANIFEST}: {needle}") and "\n" not in str(exc.value)


@pytest.mark.parametrize("case", ["rows 1e20", "200,000 nested ["])
def test_manifest_that_lies_is_one_line_through_the_cli(work, case):
    """Before: an OverflowError and a RecursionError traceback."""
    _, corrupt, needle = next(c for c in LIES if c[0] == case)
    corrupt(work)
    before = tree(work)
    refused(evaluate(work), f"--test dir/{MANIFEST}: {needle}", work, before)


def test_symbolic_and_a_resume_refuse_a_lying_manifest_too(work):
    edit_manifest(work, lambda m: m["shards"]["00-000.npz"].update(rows=10**20))
    before = tree(work)
    refused(cli(work, "symbolic", "--model", "model.pt", "--data", "dir", "--out", "l.json", "--quiet"),
            "--data dir/manifest.json: shard '00-000.npz' must have rows", work, before)
    _deep(work)
    before = tree(work)
    refused(cli(work, "features", "--quiet", "--dataset", "semantickitti", "--root", "scans", "--out", "dir/"),
            "--out dir/manifest.json: not a readable JSON table-folder manifest (nested too deeply)", work, before)


# -- an interrupted run is not a complete folder -----------------------------------------------
def test_folder_of_an_interrupted_run_is_refused_until_it_is_resumed(work):
    """Before: evaluate scored such a folder, silently, on the sequences it held."""
    shutil.rmtree(work / "dir")
    bad = work / "scans" / "sequences" / "01" / "velodyne" / "000000.bin"
    good = bad.read_bytes()
    bad.write_bytes(good[:-3])  # the run stops at sequence 01, as a killed one would
    args = ["features", "--quiet", "--dataset", "semantickitti", "--root", "scans", "--out", "dir/"]
    assert cli(work, *args).rc == 2
    before = tree(work)
    refused(evaluate(work), "--test dir: an interrupted features run: 2 of 3 sequences missing ('01', '02'); rerun "
            "the features command to complete the folder", work, before)
    bad.write_bytes(good)
    assert cli(work, *args).rc == 0
    r = evaluate(work)
    assert r.rc == 0, r.err
    assert len(open_table(work / "dir", "t").shards) == 3


def test_resume_with_more_sequences_needs_them_too(work):
    """A rerun that plans another sequence extends the plan: the folder is complete once it is written."""
    shutil.rmtree(work / "dir")
    args = ["features", "--quiet", "--dataset", "semantickitti", "--root", "scans", "--out", "dir/"]
    assert cli(work, *args, "--sequences", "00").rc == 0
    plan = json.loads((work / "dir" / MANIFEST).read_text())["planned"]
    assert plan == ["00"] and len(open_table(work / "dir", "t").shards) == 1
    bad = work / "scans" / "sequences" / "02" / "velodyne" / "000000.bin"
    bad.write_bytes(bad.read_bytes()[:-3])
    assert cli(work, *args, "--sequences", "01,02").rc == 2
    refused(evaluate(work), "1 of 3 sequences missing ('02')")
