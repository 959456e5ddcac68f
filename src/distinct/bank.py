"""The memory bank: the authors' random initial bank (:func:`random_bank`) and the bank pass,
g of every training shape from the network in eval mode, each DDP rank embedding its shard
(:func:`compute_bank`)."""

from __future__ import annotations

import lightning as L
import numpy as np
import torch

from distinct.data.triplets import FixedSampleDataset
from distinct.ddp import distributed, shard_indices
from distinct.distinctiveness import predict_distinctiveness


def random_bank(num_shapes: int, feature_dim: int, seed: int) -> np.ndarray:
    """(S, M) random unit vectors drawn with ``seed``: the authors' initial bank."""
    bank = np.random.default_rng(seed).normal(size=(num_shapes, feature_dim))
    return (bank / np.linalg.norm(bank, axis=1, keepdims=True)).astype(np.float32)


@torch.no_grad()
def compute_bank(trainer: L.Trainer, pl_module: L.LightningModule,
                 clouds: FixedSampleDataset | None = None, batch_size: int = 64) -> np.ndarray:
    """g of every training shape from an eval-mode pass over the fixed clouds (``clouds``:
    other fixed clouds of the same shapes; ``batch_size`` clouds a forward pass), (S, M).

    Under DDP each rank embeds its shard and the shards are all-gathered (a collective:
    every rank must call this). BatchNorm statistics are first taken from rank 0, so the
    bank is what one process computes from the checkpointed weights. The pass runs in
    the trainer's precision (``bf16-mixed``: under bf16 autocast, as the training
    steps, and faster), which Lightning does not apply to callbacks.
    """
    dm = trainer.datamodule
    world, rank = (trainer.world_size, trainer.global_rank) if distributed(trainer) else (1, 0)
    if world > 1:
        for buffer in pl_module.net.buffers():  # DDP syncs weights, not BN running stats
            torch.distributed.broadcast(buffer.data, src=0)
    mine = shard_indices(dm.num_shapes, world, rank)
    dim = pl_module.net.feature_dim
    clouds = clouds or dm.bank_set
    g = np.zeros((0, dim), np.float32)
    if len(mine):
        with trainer.precision_plugin.forward_context():
            g = predict_distinctiveness(pl_module.net, clouds.points(mine),
                                        batch_size=batch_size,
                                        device=pl_module.device)["g"].astype(np.float32)
    if world == 1:
        return g
    rows = max(len(shard_indices(dm.num_shapes, world, r)) for r in range(world))
    padded = torch.zeros(rows, dim, device=pl_module.device)
    padded[: len(g)] = torch.from_numpy(g)
    gathered = pl_module.all_gather(padded).cpu().numpy()  # (world, rows, M)
    return np.concatenate([gathered[r][: len(shard_indices(dm.num_shapes, world, r))]
                           for r in range(world)]).astype(np.float32)
