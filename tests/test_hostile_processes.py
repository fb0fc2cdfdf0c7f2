"""Verbs killed as a user kills them (kill -9), and --jobs as a user overdoes it: workers die with
their parent, a killed verb's temporaries are removed by the next run, a map worker holds no
model, and --jobs is bounded by memory as well as by count. CLI cases run in a subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _hostile import cli, refused, tree, write_scans
from _worker_probe import loaded_modules

from travkan_codegen.data import workers
from travkan_codegen.data.grid import PolarGrid
from travkan_codegen.errors import MAX_JOBS, InputError
from travkan_codegen.maps.outputs import ScanOutput, write_scan
from travkan_codegen.maps.run import WORKER_BYTES
from travkan_codegen.data.workers import available_memory, check_jobs, worker_pool


def _stat(pid: int) -> tuple[int, str] | None:
    """(parent pid, state) of a process, None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[1]), fields[0]


def _descendants(root: int) -> set[int]:
    parents = {int(p.name): s[0] for p in Path("/proc").iterdir() if p.name.isdigit() and (s := _stat(int(p.name)))}
    found, frontier = set(), {root}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    s = _stat(pid)
    return s is not None and s[1] not in "ZX"


def _start(folder: Path, *args: str) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.Popen([sys.executable, "-m", "travkan_codegen", *args], cwd=folder, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_for(condition, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not condition():
        assert time.monotonic() - t0 < timeout, f"no {what} after {timeout} s"
        time.sleep(0.05)


def _kill_when(proc: subprocess.Popen, condition, what: str) -> set[int]:
    """SIGKILL ``proc`` as soon as ``condition()`` holds; its descendants at that moment."""
    try:
        _wait_for(lambda: condition() or proc.poll() is not None, 120, what)
        assert proc.poll() is None, f"the verb ended before {what}"
        children = _descendants(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    return children


def _spawned_workers(pid: int) -> int:
    return sum("spawn_main" in Path(f"/proc/{p}/cmdline").read_bytes().decode(errors="replace")
               for p in _descendants(pid) if _alive(p))


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    return write_scans(tmp_path_factory.mktemp("scans") / "scans", n=4, sequences=("00", "01", "02"))


def test_workers_die_with_a_killed_features_run(tmp_path, scans):
    """Before: 3 worker / tracker processes were still alive 150 s after a kill -9 of the main process."""
    proc = _start(tmp_path, "features", "--quiet", "--dataset", "semantickitti", "--root", str(scans), "--jobs", "2",
                  "--out", "dir/")
    children = _kill_when(proc, lambda: _spawned_workers(proc.pid) >= 2, "two workers")
    assert len(children) >= 3  # two workers and the resource tracker
    _wait_for(lambda: not any(_alive(p) for p in children), 10 * workers.PARENT_POLL_S + 5, "end of the workers")
    # and the folder it left is not taken for a table
    refused(cli(tmp_path, "evaluate", "--test", "dir", "--models", "m.pt"), "--test dir: an interrupted features run")


def test_a_killed_map_leaves_no_temporaries_after_the_next_run(tmp_path, scans):
    """Before: a hidden staging folder (986 KB) stayed beside --out, and a rerun left it there."""
    args = ["map", "--quiet", "--dataset", "semantickitti", "--root", str(scans), "--jobs", "2", "--out", "m"]
    proc = _start(tmp_path, *args)

    def staged_a_picture() -> bool:
        return any(p.name.startswith(".m.") and any(p.glob("*.png")) for p in tmp_path.iterdir())

    children = _kill_when(proc, staged_a_picture, "picture in the staging folder")
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")], "the kill left no temporary"
    _wait_for(lambda: not any(_alive(p) for p in children), 10 * workers.PARENT_POLL_S + 5, "end of the workers")
    r = cli(tmp_path, *args)
    assert r.rc == 0, r.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]


def test_a_temporary_of_a_live_process_is_kept(tmp_path):
    """Only a dead process's temporaries go: a verb running beside this one keeps its own."""
    from travkan_codegen.atomic import STAGE_TAG, write_text_atomic

    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
        dead = int(done.stdout)
        live = tmp_path / f".t.json{STAGE_TAG}{sleeper.pid}-abc"
        gone = tmp_path / f".t.json{STAGE_TAG}{dead}-abc"
        other = tmp_path / f".u.json{STAGE_TAG}{dead}-abc"
        for p in (live, gone, other):
            p.write_text("x")
        write_text_atomic(tmp_path / "t.json", "{}")
        assert live.exists() and not gone.exists() and other.exists()  # another target's are its own business
    finally:
        sleeper.kill()
        sleeper.wait()


def _output(rng, n_cells: int) -> ScanOutput:
    prob = np.where(rng.random(n_cells) < 0.4, rng.random(n_cells), np.nan)
    labels = rng.integers(-1, 2, n_cells).astype(np.int8)
    return ScanOutput("s", {"cell_id": np.flatnonzero(np.isfinite(prob)).astype(np.int32)}, "a scan", "Python", prob,
                      labels, labels[::-1].copy(), "wrong cells", 0.5)


def test_a_map_worker_holds_no_model_and_stays_within_its_share(tmp_path):
    """Before: every worker loaded torch, sympy and the model (650 MB a worker, --jobs 4 slower than 1).
    A worker now only draws: no model stack imported, its peak RSS within WORKER_BYTES over 6 scans."""
    grid = PolarGrid()
    rng = np.random.default_rng(0)
    with worker_pool(1) as pool:
        for _ in range(6):
            pool.submit(write_scan, _output(rng, grid.n_cells), grid, tmp_path).result()
        modules, peak = pool.submit(loaded_modules).result()
    assert not {"torch", "sympy", "scipy", "cffi"} & {m.split(".")[0] for m in modules}
    assert "travkan_codegen.maps.predict" not in modules
    assert peak < WORKER_BYTES, f"worker peak {peak / 2**20:.0f} MiB"


def test_jobs_beyond_the_memory_is_refused_saying_how_many_fit(monkeypatch):
    monkeypatch.setattr(workers, "available_memory", lambda: 3 * 2**30)
    with pytest.raises(InputError, match=r"--jobs 13: 13 workers need about 3.2 GiB \(256 MiB each\), 3.0 GiB are "
                                         r"available; use at most 12"):
        check_jobs(13, "--jobs", WORKER_BYTES)
    assert check_jobs(12, "--jobs", WORKER_BYTES) == 12
    assert check_jobs(1, "--jobs", 2**40) == 1  # one worker is the verb itself: never refused for memory
    with pytest.raises(InputError, match="--jobs 257: must be in 1..256"):
        check_jobs(257, "--jobs", 1)


def test_map_jobs_beyond_this_machines_memory_is_one_line(tmp_path, scans):
    free = available_memory()
    jobs = free // WORKER_BYTES + 1 if free is not None else MAX_JOBS + 1
    before = tree(tmp_path)
    needle = f"--jobs {jobs}: {jobs} workers need" if jobs <= MAX_JOBS else f"--jobs {jobs}: must be in 1..{MAX_JOBS}"
    refused(cli(tmp_path, "map", "--dataset", "semantickitti", "--root", str(scans), "--jobs", str(jobs), "--out", "m"),
            needle, tmp_path, before)
