"""Tables larger than memory: features --out DIR/ writes one shard per sequence (cut at scan
boundaries), completes an interrupted run, and train / evaluate / symbolic stream a folder;
shards that disagree on columns or scale, and broken folders, are one line and exit 2."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from _synthetic import synthetic_table
from travkan_codegen.cli import main
from travkan_codegen.data.shards import FORMAT, MANIFEST, ShardedTable, open_table, sample
from travkan_codegen.data.table import FeatureTable, load_table, save_table
from travkan_codegen.model.streaming import MIX, ShardData

TINY = "hidden = 3\nbatch_size = 1500\ngrid_update_epochs = 1\n[[stages]]\ngrid = 4\nepochs = 2\n"


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    root = tmp_path_factory.mktemp("scans") / "kitti"
    assert main(["simulate", "--quiet", "--out", str(root), "--scans", "2", "--sequences", "00,01,08", "--seed", "3"]) == 0
    return root


def features(*args: str) -> int:
    return main(["features", "--quiet", *args])


def test_folder_holds_the_same_cells_as_one_table(scans, tmp_path):
    assert features("--dataset", "semantickitti", "--root", str(scans), "--out", str(tmp_path / "one.npz")) == 0
    assert features("--dataset", "semantickitti", "--root", str(scans), "--shard-rows", "5000",
                    "--out", str(tmp_path / "dir") + "/") == 0
    one, folder = load_table(tmp_path / "one.npz"), open_table(tmp_path / "dir")
    assert isinstance(folder, ShardedTable) and len(folder) == len(one)
    manifest = json.loads((tmp_path / "dir" / MANIFEST).read_text())
    assert sorted(manifest["sequences"]) == ["00", "01", "08"]
    merged = FeatureTable.concat(list(folder.chunks()))
    np.testing.assert_array_equal(merged.X, one.X)
    np.testing.assert_array_equal(merged.frame_id, one.frame_id)
    for shard in folder.shards:  # every shard holds whole scans of one sequence, at most 5000 cells or one scan
        t = folder.load(shard)
        assert len({f.split("/")[0] for f in t.frame_id}) == 1 and (len(t) <= 5000 or len(set(t.frame_id)) == 1)
        assert manifest["shards"][shard.path.name]["rows"] == len(t)


def test_interrupted_run_resumes_keeping_complete_shards(scans, tmp_path):
    out = tmp_path / "dir"
    assert features("--dataset", "semantickitti", "--root", str(scans), "--out", f"{out}/") == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("*.npz")}
    (out / "01-000.npz").unlink()  # an interrupted run: sequence 01 never finished
    assert features("--dataset", "semantickitti", "--root", str(scans), "--out", f"{out}/") == 0
    after = {p.name: p.stat().st_mtime_ns for p in out.glob("*.npz")}
    assert set(after) == set(before)
    assert {n for n in after if after[n] != before[n]} == {"01-000.npz"}  # only the missing sequence was rebuilt
    # another setting than the folder was built with: refused, nothing touched
    assert features("--dataset", "semantickitti", "--root", str(scans), "--features", "geom", "--out", f"{out}/") == 2
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.npz")} == after


def test_a_failing_sequence_leaves_the_complete_ones_listed(scans, tmp_path):
    root = tmp_path / "root"
    shutil.copytree(scans, root)
    bad = sorted((root / "sequences" / "01" / "velodyne").glob("*.bin"))[-1]
    bad.write_bytes(bad.read_bytes()[:-3])  # truncated: not a whole number of records
    out = tmp_path / "dir"
    assert features("--dataset", "semantickitti", "--root", str(root), "--out", f"{out}/") == 2
    manifest = json.loads((out / MANIFEST).read_text())
    assert list(manifest["sequences"]) == ["00"]
    assert sorted(p.name for p in out.iterdir()) == ["00-000.npz", MANIFEST]  # no half-written shard


def write_shards(folder, tables):
    folder.mkdir()
    for i, t in enumerate(tables):
        save_table(t, folder / f"s{i}.npz")
    return folder


def test_shards_that_disagree_are_refused(tmp_path, capsys):
    a, b = synthetic_table(seed=1), synthetic_table(seed=2)
    other_scale = synthetic_table(seed=3)
    other_scale.scales = {"rem": 255.0}
    geom = FeatureTable(b.X[:, :22], b.y, b.feature_names[:22], b.frame_id, b.cell_id)
    for name, tables, needle in (("scale", [a, other_scale], "remission / 255"), ("cols", [a, geom], "features")):
        folder = write_shards(tmp_path / name, tables)
        capsys.readouterr()
        assert main(["train", "--quiet", "--train", str(folder), "--val", str(folder), "--out", str(tmp_path / "m.pt")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "s1.npz" in err[0] and needle in err[0] and not (tmp_path / "m.pt").exists()
    # a manifest naming a shard that is missing or cut short
    folder = write_shards(tmp_path / "m", [a])
    (folder / "s0.npz").rename(folder / "00-000.npz")
    (folder / MANIFEST).write_text(json.dumps({"format": FORMAT, "settings": {}, "planned": ["00"],
                                               "sequences": {"00": ["00-000.npz"]},
                                               "shards": {"00-000.npz": {"rows": len(a), "bytes": 12}}}))
    capsys.readouterr()
    assert main(["evaluate", "--test", str(folder), "--models", "x.pt"]) == 2
    assert "00-000.npz: missing or not the shard the manifest lists" in capsys.readouterr().err


def test_sample_is_uniform_across_shards(tmp_path):
    tables = [synthetic_table(seed=s, n_frames=1, cells=300 + 100 * s) for s in range(4)]
    folder = open_table(write_shards(tmp_path / "f", tables))
    got = sample(folder, 600, np.random.default_rng(0))
    assert len(got) == 600 and len(set(got.frame_id)) == 4
    counts = np.array([(got.frame_id == t.frame_id[0]).sum() for t in tables])
    np.testing.assert_allclose(counts / 600, np.array([len(t) for t in tables]) / len(folder), atol=0.06)
    whole = sample(folder, 10 ** 6, np.random.default_rng(0))
    assert len(whole) == len(folder)


def test_shard_epoch_visits_every_row_once_in_full_batches(tmp_path):
    import torch

    tables = [synthetic_table(seed=s, n_frames=1, cells=250) for s in range(5)]
    for i, t in enumerate(tables):
        t.X[:, 0] = np.arange(len(t)) + 1000 * i  # a row id in column 0
    folder = open_table(write_shards(tmp_path / "f", tables))
    data = ShardData(folder, torch.device("cpu"), seed=0)
    batches = list(data.batches(100, torch.Generator().manual_seed(0)))
    ids = torch.cat([xb[:, 0] for xb, _ in batches]).numpy()
    assert sorted(ids.tolist()) == sorted(np.concatenate([t.X[:, 0] for t in tables]).tolist())
    assert all(len(yb) == 100 for _, yb in batches[:-1]) and MIX >= 2
    assert not np.array_equal(ids[:250], np.sort(ids[:250]))  # shuffled, not shard order


def test_train_evaluate_symbolic_stream_folders(scans, tmp_path, capsys):
    out = tmp_path / "dir"
    assert features("--dataset", "semantickitti", "--root", str(scans), "--split", "kitti", "--shard-rows", "4000",
                    "--out", f"{out}/") == 0
    (tmp_path / "tiny.toml").write_text(TINY)
    model = tmp_path / "m.pt"
    assert main(["train", "--quiet", "--device", "cpu", "--train", str(out / "train"), "--val", str(out / "val"),
                 "--config", str(tmp_path / "tiny.toml"), "--out", str(model)]) == 0
    capsys.readouterr()
    assert main(["evaluate", "--test", str(out / "test"), "--models", str(model), "--json", str(tmp_path / "r.json")]) == 0
    rows = json.loads((tmp_path / "r.json").read_text())["models"]
    assert rows["TravKAN"]["roc_auc"] > 60.0
    test_file = tmp_path / "test.npz"
    save_table(FeatureTable.concat(list(open_table(out / "test").chunks())), test_file)
    assert main(["evaluate", "--test", str(test_file), "--models", str(model), "--json", str(tmp_path / "f.json")]) == 0
    assert json.loads((tmp_path / "f.json").read_text())["models"] == rows  # a folder scores as its file
    assert main(["symbolic", "--quiet", "--model", str(model), "--data", str(out / "train"), "--test", str(out / "test"),
                 "--out", str(tmp_path / "lite.json")]) == 0
    assert main(["train", "--quiet", "--model", "xgboost", "--train", str(out / "train"), "--val", str(out / "val"),
                 "--out", str(tmp_path / "x.json")]) == 2 and not (tmp_path / "x.json").exists()
