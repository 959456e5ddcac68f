"""What an evaluation task evaluates: a random subset of a collection's shapes, clouds drawn
from their pools, and the check that the collection has the labels a task needs."""

from __future__ import annotations

import numpy as np

from distinct.data.sources import ShapeCollection
from distinct.data.triplets import random_subset


def _subset_shapes(collection: ShapeCollection, num_shapes: int | None,
                   seed: int) -> np.ndarray:
    """Indices of ``num_shapes`` random shapes (all, in order, when None)."""
    if num_shapes is None or num_shapes >= len(collection):
        return np.arange(len(collection))
    return np.sort(np.random.default_rng(seed).choice(len(collection), num_shapes,
                                                      replace=False))


def _clouds(collection: ShapeCollection, num_points: int | None, seed: int,
            shapes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S, N, 3) clouds of the chosen shapes and the pool indices they use."""
    if num_points is None:
        idx = np.broadcast_to(np.arange(collection.pool_size), (len(shapes),
                                                                collection.pool_size))
    else:
        idx = np.stack([random_subset(collection.pool_size, num_points,
                                      np.random.default_rng((seed, int(s)))) for s in shapes])
    return np.take_along_axis(collection.points[shapes], idx[..., None], axis=1), idx


def _require_labels(collection: ShapeCollection, task: str) -> None:
    if not collection.has_labels:
        raise ValueError(f"task={task}: task.collection has no class label for every shape")
