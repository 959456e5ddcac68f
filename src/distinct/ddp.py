"""The training callbacks' view of DDP: whether a run is distributed, the shard of the memory
bank each rank computes, and the TensorBoard writer of rank 0 (the only rank that writes)."""

from __future__ import annotations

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


def shard_indices(num_shapes: int, world_size: int, rank: int) -> np.ndarray:
    """The contiguous block of shape indices whose bank rows ``rank`` computes."""
    return np.array_split(np.arange(num_shapes), world_size)[rank]
