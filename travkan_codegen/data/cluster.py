"""Tasks on a Dask distributed cluster (``scheduler``, an address; the optional ``cluster`` extra).

``connect(address)`` checks the address and reaches the scheduler; ``ordered(client, fn, items, names,
*args)`` runs ``fn(item, *args)`` for every item as a cluster task, a few per worker thread in flight,
and yields the results in item order, so a caller writes its outputs exactly as with its local
process pool (``jobs``). A task that raises is retried (``RETRIES``); the scheduler reruns the tasks
of a worker that dies (Dask's ``distributed.scheduler.allowed-failures``); what still fails is one
line naming the item (an InputError), and the caller's output stays resumable. The workers read the
inputs by the paths the client gives (a shared file system) and run the same travkan-codegen.
"""

from __future__ import annotations

import re
import uuid
from collections import deque
from contextlib import contextmanager
from typing import Any, Callable, Iterable, Iterator

from ..errors import InputError, given, param

CONNECT_TIMEOUT = "10s"  # how long connect() waits for a scheduler to answer
RETRIES = 2  # extra tries of a task that raised
IN_FLIGHT_PER_THREAD = 2  # tasks submitted ahead of the results, per worker thread: memory stays bounded
_ADDRESS = re.compile(r"(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]{0,251}[A-Za-z0-9])?):(\d{1,5})")
RERUN = "rerun the same command to complete the output"


def check_address(address: str) -> str:
    """``tcp://HOST:PORT`` (or ``tls://``; a bare ``HOST:PORT`` means tcp), or an InputError naming it."""
    m = _ADDRESS.fullmatch(address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise InputError(f"{given('scheduler', repr(address))}: not a scheduler address (tcp://HOST:PORT, as `dask scheduler` prints)")
    return address if m.group(1) else f"tcp://{address}"


@contextmanager
def connect(address: str) -> Iterator[Any]:
    """A ``dask.distributed.Client`` of the scheduler at ``address``, closed on exit."""
    url = check_address(address)
    try:
        from dask.distributed import Client
    except ImportError:
        raise InputError(f"{param('scheduler')}: needs Dask (the optional extra: pip install 'travkan-codegen[cluster]')") from None
    try:
        client = Client(url, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as exc:  # refused, unresolvable, silent past the timeout
        why = str(exc).splitlines()[0][:160] if str(exc) else exc.__class__.__name__
        raise InputError(f"{given('scheduler', address)}: no Dask scheduler answers there ({why})") from None
    try:
        yield client
    finally:
        client.close()


@contextmanager
def session(address: str | None) -> Iterator[Any]:
    """``connect(address)``, or None (the local pool) without an address."""
    if address is None:
        yield None
    else:
        with connect(address) as client:
            yield client


def ordered(client, fn: Callable, items: Iterable, name_of: Callable[[Any], str], *args) -> Iterator:
    """``fn(item, *args)`` of every item on the cluster, yielded in item order; ``name_of(item)`` names an
    item in errors. Task keys are ``NAME-INDEX-RUN`` (fn's name, the item's index). Pending tasks are
    cancelled when the caller stops early or fails."""
    depth = IN_FLIGHT_PER_THREAD * max(sum(client.nthreads().values()), 1)
    run = uuid.uuid4().hex[:8]
    pending: deque = deque()
    try:
        for index, item in enumerate(items):
            key = f"{getattr(fn, '__name__', 'task')}-{index:06d}-{run}"
            pending.append((name_of(item), client.submit(fn, item, *args, key=key, pure=False, retries=RETRIES)))
            if len(pending) >= depth:
                yield _result(*pending.popleft())
        while pending:
            yield _result(*pending.popleft())
    finally:
        if pending:
            client.cancel([future for _, future in pending])


def _result(name: str, future):
    """The task's value; the cluster's own failures as one line naming the item (a task's InputError
    and any other exception of the task itself propagate unchanged, as from the local pool)."""
    from distributed import KilledWorker
    from distributed.client import FutureCancelledError

    try:
        return future.result()
    except KilledWorker:
        raise InputError(f"{param('scheduler')}: {name}: the worker running it died (KilledWorker: Dask gave up after its "
                         f"allowed failures); {RERUN}") from None
    except (FutureCancelledError, OSError, TimeoutError) as exc:  # CommClosedError is an OSError
        raise InputError(f"{param('scheduler')}: {name}: lost the scheduler or its workers ({exc.__class__.__name__}); {RERUN}") from None
    except (ImportError, AttributeError) as exc:
        if "travkan_codegen" not in str(exc):
            raise
        raise InputError(f"{param('scheduler')}: {name}: the workers cannot run travkan-codegen's tasks ({exc.__class__.__name__}: "
                         f"{exc}); install the same version on them") from None
