"""Clustering of the memory bank of shape features, and unit-length centroids.

Every method has the signature ``method(bank, num_clusters, seed) -> labels`` with ``bank``
an (S, D) float array and labels (S,) int64 in ``[0, num_clusters)``. Configs in
``conf/cluster/*.yaml`` pick one with ``_target_`` + ``_partial_`` and hand it to
:class:`distinct.callbacks.ReclusterCallback`.
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.cluster import AgglomerativeClustering, KMeans, SpectralClustering
from sklearn.neighbors import kneighbors_graph


def _check(bank: np.ndarray, num_clusters: int) -> np.ndarray:
    bank = np.asarray(bank, dtype=np.float64)
    if bank.ndim != 2:
        raise ValueError(f"the memory bank must be (num_shapes, dim), got shape {bank.shape}")
    if num_clusters < 2:
        raise ValueError(f"cluster.num_clusters must be >= 2, got {num_clusters}")
    if num_clusters > len(bank):
        raise ValueError(
            f"cluster.num_clusters={num_clusters} is larger than the number of shapes "
            f"({len(bank)})"
        )
    if not np.isfinite(bank).all():
        raise ValueError("the memory bank contains NaN or inf values")
    return bank


def spectral_knn(
    bank: np.ndarray, num_clusters: int, seed: int = 0, n_neighbors: int = 10
) -> np.ndarray:
    """Spectral clustering on a sparse, symmetrised k-nearest-neighbour affinity graph.

    Linear in memory in the number of shapes (the dense RBF form is quadratic) and with the
    same quality on our data; ``cluster_qr`` label assignment is deterministic.
    """
    bank = _check(bank, num_clusters)
    n_neighbors = max(1, min(n_neighbors, len(bank) - 1))
    graph = kneighbors_graph(bank, n_neighbors, include_self=True)
    affinity = 0.5 * (graph + graph.T)  # symmetrised connectivity, as sklearn does
    if len(bank) <= max(2000, 2 * num_clusters):
        affinity = affinity.toarray()  # dense eigensolver: also valid when C is close to S
    model = SpectralClustering(
        n_clusters=num_clusters,
        affinity="precomputed",
        assign_labels="cluster_qr",
        random_state=seed,
    )
    with warnings.catch_warnings():
        # a kNN graph of a random initial bank may be disconnected: that is fine here
        warnings.simplefilter("ignore", UserWarning)
        return model.fit_predict(affinity).astype(np.int64)


def spectral_rbf(
    bank: np.ndarray, num_clusters: int, seed: int = 0, gamma: float = 1.0
) -> np.ndarray:
    """The authors' setting: ``SpectralClustering(n_clusters=C, gamma=1)``, dense RBF affinity."""
    bank = _check(bank, num_clusters)
    model = SpectralClustering(
        n_clusters=num_clusters, affinity="rbf", gamma=gamma, random_state=seed
    )
    return model.fit_predict(bank).astype(np.int64)


def kmeans(bank: np.ndarray, num_clusters: int, seed: int = 0, n_init: int = 10) -> np.ndarray:
    """k-means (scikit-learn, k-means++ init)."""
    bank = _check(bank, num_clusters)
    return KMeans(n_clusters=num_clusters, n_init=n_init, random_state=seed).fit_predict(
        bank
    ).astype(np.int64)


def agglomerative(bank: np.ndarray, num_clusters: int, seed: int = 0) -> np.ndarray:
    """Ward agglomerative clustering (deterministic; ``seed`` unused)."""
    bank = _check(bank, num_clusters)
    return AgglomerativeClustering(n_clusters=num_clusters, linkage="ward").fit_predict(
        bank
    ).astype(np.int64)


def unit_centroids(bank: np.ndarray, labels: np.ndarray, num_clusters: int) -> np.ndarray:
    """Unit-length mean of each cluster's members, shape (C, D).

    An empty cluster (or one whose members cancel out to a zero mean) gets the bank vector
    farthest from its own cluster's centroid, so no centroid is ever NaN and the softmax
    over clusters stays well defined.
    """
    bank = np.asarray(bank, dtype=np.float64)
    labels = np.asarray(labels)
    dim = bank.shape[1]
    sums = np.zeros((num_clusters, dim))
    np.add.at(sums, labels, bank)
    norms = np.linalg.norm(sums, axis=1)
    ok = norms > 1e-8
    centroids = np.zeros_like(sums)
    centroids[ok] = sums[ok] / norms[ok, None]
    if not ok.all():
        own = centroids[labels]
        far_order = np.argsort(-np.linalg.norm(bank - own, axis=1), kind="stable")
        for rank, c in enumerate(np.flatnonzero(~ok)):
            v = bank[far_order[rank % len(bank)]]
            centroids[c] = v / max(np.linalg.norm(v), 1e-12)
    return centroids.astype(np.float32)


def cluster_sizes(labels: np.ndarray, num_clusters: int) -> np.ndarray:
    """Number of shapes in each cluster, (C,) int64."""
    return np.bincount(np.asarray(labels), minlength=num_clusters).astype(np.int64)
