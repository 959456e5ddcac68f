"""The memory bank in TensorBoard: cluster sizes and a PCA image per epoch, the bank as an
embedding (with each shape's name, cluster and label) when training ends."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from distinct.clustering import cluster_sizes
from distinct.rendering import render_embedding


def log_bank_epoch(tb, epoch: int, bank: np.ndarray, assignments: np.ndarray,
                   num_clusters: int, labels: np.ndarray | None,
                   embedding_every_n_epochs: int) -> None:
    """The cluster sizes as a histogram and, every ``embedding_every_n_epochs`` epochs (0:
    never), the bank's PCA image coloured by cluster, to the ``SummaryWriter`` ``tb``."""
    sizes = cluster_sizes(assignments, num_clusters)
    tb.add_histogram("cluster/sizes", np.repeat(np.arange(len(sizes)), sizes), epoch)
    if embedding_every_n_epochs and epoch % embedding_every_n_epochs == 0:
        tb.add_figure("bank/pca", render_embedding(bank, assignments, labels), epoch)


def log_bank_embedding(tb, epoch: int, bank: np.ndarray, assignments: np.ndarray,
                       names: Sequence[str], labels: np.ndarray | None) -> None:
    """The bank as a TensorBoard embedding, each shape with its name, cluster and label."""
    meta = [[n, str(c), str(labels[i]) if labels is not None else "-"]
            for i, (n, c) in enumerate(zip(names, assignments, strict=True))]
    tb.add_embedding(torch.from_numpy(bank), metadata=meta,
                     metadata_header=["name", "cluster", "label"], global_step=epoch,
                     tag="memory_bank")
