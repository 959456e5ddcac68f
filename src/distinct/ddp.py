"""The training callbacks' view of DDP: whether a run is distributed, the shard of the memory
bank each rank computes, results rank 0 computes for every rank, and the TensorBoard writer of
rank 0 (the only rank that writes)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import lightning as L
import numpy as np
import torch
from lightning.pytorch.loggers import TensorBoardLogger


def tensorboard(trainer: L.Trainer):
    """The run's TensorBoard ``SummaryWriter`` on rank 0, else ``None``."""
    if not trainer.is_global_zero:  # other DDP ranks would render figures nobody writes
        return None
    for logger in trainer.loggers:
        if isinstance(logger, TensorBoardLogger):
            return logger.experiment
    return None


def distributed(trainer: L.Trainer | None) -> bool:
    """Whether ``trainer`` runs several processes with an initialised process group."""
    return (trainer is not None and trainer.world_size > 1
            and torch.distributed.is_available() and torch.distributed.is_initialized())


Result = TypeVar("Result")


def rank_zero_result(trainer: L.Trainer | None, compute: Callable[[], Result]) -> Result:
    """``compute()`` on rank 0, broadcast to every rank under DDP (every rank must call this:
    a collective); a single process just computes it."""
    if not distributed(trainer):
        return compute()
    result = compute() if trainer.is_global_zero else None
    return trainer.strategy.broadcast(result, src=0)


def shard_indices(num_shapes: int, world_size: int, rank: int) -> np.ndarray:
    """The contiguous block of shape indices whose bank rows ``rank`` computes."""
    return np.array_split(np.arange(num_shapes), world_size)[rank]
