"""Training-free shape descriptors: the first clustering of a collection before any training.

A run starts from a memory bank nobody trained; from random vectors the clusters find the
shape types only after a phase transition that may come late or never (docs/RESULTS.md,
"Your own collection"). A blurred occupancy grid of each shape in the collection's own frame
separates types that differ in where their material is (engines, tails, a lamp's shade from a
mug's handle) before the network has learnt anything; the network then refines that
partition instead of having to find one.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter
from sklearn.decomposition import PCA


def occupancy_grid(points: np.ndarray, resolution: int = 16, sigma: float = 0.7) -> np.ndarray:
    """Blurred occupancy histograms of clouds in the unit cube ``[-1, 1]^3``.

    Args:
        points: (S, P, 3) clouds in a shared frame (e.g. each in the unit sphere).
        resolution: cells per axis.
        sigma: Gaussian blur in cells (0: none), so a part shifted by less than a cell
            changes the descriptor a little instead of jumping to another cell.

    Returns:
        (S, resolution**3) float32, each row summing to 1 (the share of points per cell).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[-1] != 3 or pts.shape[1] == 0:
        raise ValueError(f"points must be (S, P, 3) with P >= 1, got {pts.shape}")
    if resolution < 2:
        raise ValueError(f"resolution must be >= 2, got {resolution}")
    n = int(resolution)
    cells = np.clip(((pts + 1.0) * 0.5 * n).astype(np.int64), 0, n - 1)
    flat = (cells[..., 0] * n + cells[..., 1]) * n + cells[..., 2]  # (S, P)
    grids = np.zeros((len(pts), n ** 3))
    np.add.at(grids, (np.arange(len(pts))[:, None], flat), 1.0)
    if sigma > 0:
        grids = gaussian_filter(grids.reshape(-1, n, n, n), sigma=(0, sigma, sigma, sigma),
                                mode="constant").reshape(len(pts), -1)
    grids /= np.maximum(grids.sum(axis=1, keepdims=True), 1e-12)
    return grids.astype(np.float32)


def occupancy_embedding(points: np.ndarray, resolution: int = 16, sigma: float = 0.7,
                        dims: int = 32, seed: int = 0) -> np.ndarray:
    """The occupancy grids' leading principal components, each row scaled to unit length.

    Returns:
        (S, min(dims, S - 1, resolution**3)) float32: the embedding a clustering method of
        :mod:`distinct.clustering` partitions (cosine geometry, like the bank of g).
    """
    grids = occupancy_grid(points, resolution, sigma).astype(np.float64)
    if len(grids) < 2:
        raise ValueError(f"a descriptor clustering needs >= 2 shapes, got {len(grids)}")
    k = max(1, min(int(dims), len(grids) - 1, grids.shape[1]))
    z = PCA(n_components=k, random_state=seed).fit_transform(grids - grids.mean(axis=0))
    z /= np.maximum(np.linalg.norm(z, axis=1, keepdims=True), 1e-12)
    return z.astype(np.float32)
