"""The verbs' worker processes (``jobs``): a pool whose workers die with their parent, and a bound on
their number by memory as well as by count.

Spawned workers of a ``ProcessPoolExecutor`` outlive a parent killed with SIGKILL (they wait on their
task queue forever, and the resource tracker with them); here each worker watches its parent and
exits within a second of losing it, and the tracker follows once no process holds its pipe.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError, Spelling, check_count, spelling, use_spelling

PARENT_POLL_S = 0.5


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_S)
    os._exit(1)  # the parent is gone: nobody will read a result


def _start_worker(parent: int, names: Spelling, initializer: Callable[..., Any] | None, initargs: tuple) -> None:
    use_spelling(names)  # a worker's messages name parameters as its parent's do
    threading.Thread(target=_watch_parent, args=(parent,), name="watch-parent", daemon=True).start()
    if initializer is not None:
        initializer(*initargs)


def worker_pool(jobs: int, initializer: Callable[..., Any] | None = None, initargs: tuple = ()) -> ProcessPoolExecutor:
    """``jobs`` spawned worker processes (no fork: torch and BLAS threads do not survive one) that exit
    when this process dies and spell parameters as this one (``errors.spelled``); ``initializer(*initargs)``
    runs once in each (a module-level function)."""
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_start_worker, initargs=(os.getpid(), spelling(), initializer, initargs))


def available_memory() -> int | None:
    """Bytes of memory this process can still claim: the kernel's MemAvailable, capped by the cgroup's
    limit (a container's memory.max less its use); None where neither is known."""
    found = []
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit != "max":
            found.append(int(limit) - int(Path("/sys/fs/cgroup/memory.current").read_text()))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def check_jobs(jobs: int, arg: str, worker_bytes: int) -> int:
    """``jobs`` if it is a count in 1..MAX_JOBS and that many workers of ``worker_bytes`` each fit in the
    available memory, else the InputError naming ``arg`` (with how many would fit)."""
    check_count(jobs, arg)
    free = available_memory()
    if jobs > 1 and free is not None and jobs * worker_bytes > free:
        fit = max(1, free // worker_bytes)
        raise InputError(f"{arg} {jobs}: {jobs} workers need about {jobs * worker_bytes / 2**30:.1f} GiB "
                         f"({worker_bytes >> 20} MiB each), {free / 2**30:.1f} GiB are available; use at most {fit}")
    return jobs
