"""Helpers the cluster tests' Dask workers import (they unpickle by module name)."""

from __future__ import annotations

import os

from distributed.diagnostics.plugin import WorkerPlugin


class DieOnTask(WorkerPlugin):
    """Kills its worker process the moment a task whose key holds ``-INDEX-`` starts executing."""

    def __init__(self, index: int) -> None:
        self.tag = f"-{index:06d}-"

    def transition(self, key, start, finish, **kwargs) -> None:
        if finish == "executing" and self.tag in str(key):
            os._exit(1)
