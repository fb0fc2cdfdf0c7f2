"""features and map on a Dask cluster (--scheduler): a 2-worker LocalCluster writes the same shard
folder as --jobs 2, array for array; a worker that dies mid-task is one line naming the file and a
rerun completes the folder; an unreachable or malformed scheduler address is one line and exit 2."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from travkan_codegen.data import cluster
from travkan_codegen.cli import main
from travkan_codegen.errors import InputError

distributed = pytest.importorskip("distributed", reason="Dask is the optional 'cluster' extra "
                                  "(pip install -e '.[cluster]'); the --scheduler tests need it")


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    root = tmp_path_factory.mktemp("cluster") / "scans"
    assert main(["simulate", "--quiet", "--out", str(root), "--scans", "3", "--sequences", "00,01,08",
                 "--seed", "5"]) == 0
    return root


@pytest.fixture(scope="module")
def local_cluster():
    """Two single-threaded worker processes; a task whose worker dies is not retried on another
    (allowed-failures 0), so the death test fails at once instead of after four restarts."""
    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        lc = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
        client = Client(lc)
        yield lc, client
        client.close()
        lc.close()


def features(scans, out, *extra):
    return ["features", "--quiet", "--dataset", "semantickitti", "--root", str(scans), "--split", "kitti",
            "--shard-rows", "4000", "--out", f"{out}/", *extra]


def assert_same_folders(a, b):
    for part in ("train", "val", "test"):
        ma, mb = (json.loads((d / part / "manifest.json").read_text()) for d in (a, b))
        assert ma["sequences"] == mb["sequences"] and ma["sequences"], part
        assert {n: s["rows"] for n, s in ma["shards"].items()} == {n: s["rows"] for n, s in mb["shards"].items()}
        for name in ma["shards"]:
            with np.load(a / part / name) as za, np.load(b / part / name) as zb:
                assert sorted(za.files) == sorted(zb.files)
                for key in za.files:
                    assert np.array_equal(za[key], zb[key]), (part, name, key)


def test_scheduler_writes_the_same_shards_as_jobs_2(scans, local_cluster, tmp_path, capsys):
    lc, _ = local_cluster
    assert main(features(scans, tmp_path / "jobs", "--jobs", "2")) == 0
    assert main(features(scans, tmp_path / "dask", "--scheduler", lc.scheduler_address)) == 0
    assert_same_folders(tmp_path / "jobs", tmp_path / "dask")
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "dask").rglob("*.npz")}
    assert main(features(scans, tmp_path / "dask", "--scheduler", lc.scheduler_address)) == 0  # complete: kept
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "dask").rglob("*.npz")} == stamp


def test_worker_dying_mid_task_is_one_line_and_a_rerun_completes(scans, local_cluster, tmp_path, capsys):
    lc, client = local_cluster
    assert main(features(scans, tmp_path / "jobs", "--jobs", "2")) == 0
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from _cluster import DieOnTask

    client.register_plugin(DieOnTask(4), name="die-on-task-4")
    try:
        capsys.readouterr()
        assert main(features(scans, tmp_path / "dask", "--scheduler", lc.scheduler_address)) == 2
    finally:
        client.unregister_worker_plugin("die-on-task-4")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("travkan-codegen: error: --scheduler: ")
    assert "/velodyne/" in err[0] and ".bin: the worker running it died" in err[0] and "rerun" in err[0]
    for manifest in (tmp_path / "dask").rglob("manifest.json"):  # what was written lists complete sequences only
        listed = json.loads(manifest.read_text())
        assert all((manifest.parent / n).is_file() for names in listed["sequences"].values() for n in names)
    test_part = json.loads((tmp_path / "dask" / "test" / "manifest.json").read_text())
    assert test_part["planned"] and not test_part["sequences"]  # the test part (last): planned, never reached
    client.wait_for_workers(2, timeout=60)  # the nanny restarts the killed worker
    assert main(features(scans, tmp_path / "dask", "--scheduler", lc.scheduler_address)) == 0
    assert_same_folders(tmp_path / "jobs", tmp_path / "dask")


def test_map_on_the_cluster_equals_the_local_run(scans, local_cluster, tmp_path):
    lc, _ = local_cluster
    base = ["map", "--quiet", "--dataset", "semantickitti", "--root", str(scans), "--sequences", "08", "--every", "2"]
    assert main([*base, "--out", str(tmp_path / "jobs")]) == 0  # in this process: the same maps as --jobs
    assert main([*base, "--out", str(tmp_path / "dask"), "--scheduler", lc.scheduler_address]) == 0
    summary = json.loads((tmp_path / "dask" / "summary.json").read_text())
    assert summary == json.loads((tmp_path / "jobs" / "summary.json").read_text()) and len(summary["scans"]) == 2
    for row in summary["scans"]:
        assert (tmp_path / "dask" / row["files"][0]).stat().st_size > 0  # the PNG came back from the worker
        with np.load(tmp_path / "dask" / row["files"][1]) as a, np.load(tmp_path / "jobs" / row["files"][1]) as b:
            assert all(np.array_equal(a[key], b[key]) for key in a.files)


@pytest.mark.parametrize("address,needle", [
    ("tcp://127.0.0.1:1", "no Dask scheduler answers there"),
    ("nonsense", "not a scheduler address"),
    ("tcp://host-without-port", "not a scheduler address"),
    ("tcp://h:99999", "not a scheduler address"),
    ("http://h:80", "not a scheduler address"),
])
def test_bad_scheduler_is_one_line_and_exit_2(scans, tmp_path, capsys, monkeypatch, address, needle):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", "2s")
    for verb in (features(scans, tmp_path / "f"), ["map", "--quiet", "--dataset", "semantickitti", "--root",
                                                    str(scans), "--out", str(tmp_path / "m")]):
        assert main([*verb, "--scheduler", address]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("travkan-codegen: error: --scheduler") and needle in err[0]
        assert not (tmp_path / "f").exists() and not (tmp_path / "m").exists()


def test_jobs_and_scheduler_together_are_refused(scans, tmp_path, capsys):
    assert main([*features(scans, tmp_path / "f"), "--jobs", "2", "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert "--jobs/--scheduler: give one" in capsys.readouterr().err


def test_without_dask_the_refusal_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import dask.distributed -> ImportError
    with pytest.raises(InputError, match=r"\[cluster\]"):
        with cluster.connect("tcp://127.0.0.1:8786"):
            pass
