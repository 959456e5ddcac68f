"""Local surface geometry of point clouds: PCA surface variation (the "curvature" that the
viewer shows and that evaluation uses as a training-free baseline)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def surface_variation(points: np.ndarray, k: int = 16) -> np.ndarray:
    """PCA surface variation ``l0 / (l0 + l1 + l2)`` of each point's k nearest neighbours.

    The neighbourhood includes the point itself. ``l0`` is the smallest eigenvalue of the
    neighbourhood covariance: 0 on a plane, up to 1/3 on isotropic clutter (Pauly et al. 2002).

    Args:
        points: (P, 3) or (S, P, 3).
    Returns:
        (P,) or (S, P) float32.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim == 3:
        return np.stack([surface_variation(p, k) for p in points])
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (P, 3) or (S, P, 3), got {points.shape}")
    k = min(k, len(points))
    _, idx = cKDTree(points).query(points, k=k)
    nbrs = points[idx]  # (P, k, 3)
    centred = nbrs - nbrs.mean(axis=1, keepdims=True)
    cov = np.einsum("pki,pkj->pij", centred, centred) / k
    eig = np.linalg.eigvalsh(cov)  # ascending
    total = eig.sum(axis=1)
    return np.where(total > 1e-20, eig[:, 0] / np.maximum(total, 1e-20), 0.0).astype(np.float32)
