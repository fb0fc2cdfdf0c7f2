"""The training protocol's data, in memory or streamed from a table folder, on the training device.

``MemoryData`` holds a FeatureTable's tensors on the device and draws exactly what the protocol
always drew (one permutation per epoch, fresh random samples for the grid). ``ShardData`` streams
a ``ShardedTable``: each epoch visits the shards in a random order, ``MIX`` at a time through a
shuffle buffer (the rows of the buffered shards permuted together, the remainder carried over), so
memory stays at a few shards; the normalisation statistics and the grid samples come from one
uniform sample of the folder's rows (``POOL_ROWS``) drawn at the start. Validation runs shard by shard.
"""

from __future__ import annotations

from typing import Iterator

import numpy as np
import torch

from ..data.shards import AnyTable, ShardedTable, sample
from ..data.table import FeatureTable

POOL_ROWS = 200_000  # the folder sample behind normalisation and grid placement (~23 MB at d = 29)
MIX = 2  # shards in the shuffle buffer

Batch = tuple[torch.Tensor, torch.Tensor]  # features float32 [b, d], labels int64 [b], on the device


def _tensors(table: FeatureTable, device: torch.device) -> Batch:
    return (torch.from_numpy(np.ascontiguousarray(table.X)).float().to(device),
            torch.from_numpy(table.y.astype(np.int64)).to(device))


def _slices(X: torch.Tensor, y: torch.Tensor, batch_size: int) -> Iterator[Batch]:
    for start in range(0, X.shape[0], batch_size):
        yield X[start : start + batch_size], y[start : start + batch_size]


class MemoryData:
    def __init__(self, table: FeatureTable, device: torch.device):
        self.X, self.y = _tensors(table, device)
        self.n = int(self.X.shape[0])

    def norm_rows(self) -> torch.Tensor:
        return self.X

    def sample(self, size: int, gen: torch.Generator) -> torch.Tensor:
        if self.n <= size:
            return self.X
        return self.X[torch.randperm(self.n, generator=gen)[:size].to(self.X.device)]

    def batches(self, batch_size: int, gen: torch.Generator) -> Iterator[Batch]:
        order = torch.randperm(self.n, generator=gen).to(self.X.device)
        for start in range(0, self.n, batch_size):
            idx = order[start : start + batch_size]
            yield self.X[idx], self.y[idx]

    def ordered(self, batch_size: int) -> Iterator[Batch]:
        return _slices(self.X, self.y, batch_size)


class ShardData:
    def __init__(self, table: ShardedTable, device: torch.device, seed: int, pool_rows: int = POOL_ROWS):
        self.table, self.device, self.n = table, device, len(table)
        self.seed, self.pool_rows = seed, pool_rows
        self._pool: torch.Tensor | None = None

    @property
    def pool(self) -> torch.Tensor:
        """The uniform row sample (drawn on first use: a validation folder never needs one)."""
        if self._pool is None:
            rows = sample(self.table, self.pool_rows, np.random.default_rng(self.seed))
            self._pool = torch.from_numpy(np.ascontiguousarray(rows.X)).float()
        return self._pool

    def norm_rows(self) -> torch.Tensor:
        return self.pool.to(self.device)

    def sample(self, size: int, gen: torch.Generator) -> torch.Tensor:
        pick = self.pool if self.pool.shape[0] <= size else self.pool[torch.randperm(self.pool.shape[0], generator=gen)[:size]]
        return pick.to(self.device)

    def batches(self, batch_size: int, gen: torch.Generator) -> Iterator[Batch]:
        shards = [self.table.shards[i] for i in torch.randperm(len(self.table.shards), generator=gen).tolist()]
        X = torch.empty(0, self.table.n_features)
        y = torch.empty(0, dtype=torch.int64)
        for start in range(0, len(shards), MIX):
            parts = [self.table.load(s) for s in shards[start : start + MIX]]
            X = torch.cat([X, *(torch.from_numpy(p.X) for p in parts)])
            y = torch.cat([y, *(torch.from_numpy(p.y.astype(np.int64)) for p in parts)])
            del parts
            order = torch.randperm(X.shape[0], generator=gen)
            last = start + MIX >= len(shards)
            full = X.shape[0] if last else X.shape[0] - X.shape[0] % batch_size
            for lo in range(0, full, batch_size):
                idx = order[lo : min(lo + batch_size, full)]
                yield X[idx].to(self.device), y[idx].to(self.device)
            X, y = X[order[full:]], y[order[full:]]

    def ordered(self, batch_size: int) -> Iterator[Batch]:
        for table in self.table.chunks():
            X, y = _tensors(table, self.device)
            yield from _slices(X, y, batch_size)


def training_data(table: AnyTable, device: torch.device, seed: int) -> MemoryData | ShardData:
    return MemoryData(table, device) if isinstance(table, FeatureTable) else ShardData(table, device, seed)
