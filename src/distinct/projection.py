"""Carry per-point values from surface samples to mesh vertices (the paper's display rule:
a vertex gets the average d of the sampled points near it)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def project_to_vertices(
    sample_points: np.ndarray,
    sample_values: np.ndarray,
    vertices: np.ndarray,
    neighbors: int = 8,
    radius: float | None = None,
) -> np.ndarray:
    """Average of ``sample_values`` over the samples near each vertex.

    Args:
        sample_points: (P, 3) points sampled on the surface.
        sample_values: (P,) their values.
        vertices: (V, 3) mesh vertices, same coordinates as the samples.
        neighbors: the k nearest samples are averaged (used when ``radius`` is None).
        radius: average every sample within this distance instead; a vertex with no sample
            that close takes the value of its nearest sample.
    Returns:
        (V,) float64 values.
    """
    sample_points = np.asarray(sample_points, dtype=np.float64)
    sample_values = np.asarray(sample_values, dtype=np.float64)
    vertices = np.asarray(vertices, dtype=np.float64)
    if sample_points.ndim != 2 or sample_points.shape[1] != 3 or len(sample_points) == 0:
        raise ValueError(f"sample_points must be a non-empty (P, 3) array, got "
                         f"{sample_points.shape}")
    if sample_values.shape != (len(sample_points),):
        raise ValueError(f"need one value per sample: {sample_values.shape} for "
                         f"{len(sample_points)} samples")
    tree = cKDTree(sample_points)
    if radius is None:
        if neighbors < 1:
            raise ValueError(f"neighbors must be >= 1, got {neighbors}")
        k = min(int(neighbors), len(sample_points))
        _, idx = tree.query(vertices, k=k)
        return sample_values[np.asarray(idx).reshape(len(vertices), k)].mean(axis=1)
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius}")
    near = tree.query_ball_point(vertices, r=float(radius))
    counts = np.fromiter((len(n) for n in near), dtype=np.int64, count=len(vertices))
    flat = np.fromiter((i for n in near for i in n), dtype=np.int64, count=int(counts.sum()))
    owner = np.repeat(np.arange(len(vertices)), counts)
    sums = np.bincount(owner, weights=sample_values[flat], minlength=len(vertices))
    out = sums / np.maximum(counts, 1)
    lonely = counts == 0
    if lonely.any():
        _, nearest = tree.query(vertices[lonely], k=1)
        out[lonely] = sample_values[nearest]
    return out
