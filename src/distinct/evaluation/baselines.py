"""Importance baselines that need no training: PCA surface variation (:mod:`distinct.geometry`),
population rarity (distance to the other shapes of the collection) and random."""

from __future__ import annotations

import numpy as np

from distinct.distinctiveness import reference_distances
from distinct.geometry import surface_variation

__all__ = ["population_rarity", "random_importance", "surface_variation"]


def random_importance(num_points: int, seed: int = 0) -> np.ndarray:
    """Uniform random per-point importance (the chance reference)."""
    return np.random.default_rng(seed).random(num_points).astype(np.float32)


def population_rarity(points: np.ndarray, reference: np.ndarray,
                      exclude: np.ndarray | None = None, workers: int = 1) -> np.ndarray:
    """Mean over the reference shapes of each point's distance to that shape's nearest point.

    A geometric outlier score that needs no network and no labels: on an aligned collection
    (same up axis and heading, unit-sphere normalised) the parts that few shapes have in that
    place score high. It is only meaningful for aligned data; it ignores which type a shape is.

    Args:
        points: (S, N, 3) clouds to score.
        reference: (R, P, 3) the collection, e.g. the training shapes' point pools.
        exclude: (S,) index into ``reference`` of each scored shape's own copy (left out of
            its mean), or -1 / None when the scored shapes are not in the reference.
        workers: threads of each KD-tree query.
    Returns:
        (S, N) float32 mean distances.
    """
    points = np.asarray(points, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if points.ndim != 3 or points.shape[-1] != 3 or reference.ndim != 3 \
            or reference.shape[-1] != 3:
        raise ValueError(f"points and reference must be (S, N, 3) and (R, P, 3), got "
                         f"{points.shape} and {reference.shape}")
    s, n, _ = points.shape
    own = np.full(s, -1) if exclude is None else np.asarray(exclude, dtype=np.int64)
    if own.shape != (s,):
        raise ValueError(f"exclude must have one entry per scored shape ({s}), got {own.shape}")
    counts = len(reference) - ((own >= 0) & (own < len(reference))).astype(np.int64)
    if len(reference) == 0 or (counts < 1).any():
        raise ValueError("population_rarity needs at least one reference shape besides each "
                         "scored shape's own copy")
    total = np.zeros((s, n))
    for r, dist in reference_distances(points, reference, workers):
        dist[own == r] = 0.0
        total += dist
    return (total / counts[:, None]).astype(np.float32)
