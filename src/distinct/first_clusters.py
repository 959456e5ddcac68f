"""A run's first clusters from a training-free descriptor (``init_bank="descriptor"``), and
the rules that decide how long they are held: trusted when they separate the descriptor well
and better than Gaussian references, handed over once the bank of g reproduces them.

:class:`~distinct.recluster.ReclusterCallback` calls these on rank 0 and broadcasts.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from distinct.cluster_evidence import agreement, null_silhouette_test
from distinct.cluster_quality import STABLE
from distinct.clustering import bank_silhouette

log = logging.getLogger(__name__)

NULL_P_VALUE = 0.05
"""First clusters are trusted only when at most this share of Gaussian references (with the
descriptor's principal variances) separate as well
(:func:`~distinct.cluster_evidence.null_silhouette_test`)."""


def orthonormal_centroids(feature_dim: int, num_clusters: int, seed: int) -> np.ndarray:
    """(C, M) orthonormal random directions of the g space (as the means of a random bank
    are, nearly): the centroids the cluster loss pulls the first clusters' g towards."""
    rng = np.random.default_rng(seed)
    basis = rng.normal(size=(feature_dim, max(feature_dim, num_clusters)))
    q, _ = np.linalg.qr(basis) if feature_dim >= num_clusters else (basis, None)
    centroids = q[:, :num_clusters].T
    centroids /= np.linalg.norm(centroids, axis=1, keepdims=True)
    return centroids


def descriptor_clusters(descriptor: Callable[..., np.ndarray],
                        method: Callable[..., np.ndarray], points: np.ndarray,
                        num_clusters: int, feature_dim: int, seed: int,
                        null_test: Callable[..., dict] | None = None,
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """First clusters of the training pools ``points`` from ``descriptor`` clustered by
    ``method``: ``(embedding (S, D), assignments (S,), centroids (C, feature_dim), null)``
    with :func:`orthonormal_centroids` and ``null`` the result of ``null_test(embedding, C,
    cluster=method, labels=assignments, seed=seed)`` against data without types (default:
    :func:`~distinct.cluster_evidence.null_silhouette_test`), its ``silhouette`` added (the
    Euclidean silhouette of the first clusters in the descriptor space)."""
    embedding = descriptor(points, seed=seed)
    assignments = np.asarray(method(embedding, num_clusters, seed=seed), dtype=np.int64)
    centroids = orthonormal_centroids(feature_dim, num_clusters, seed)
    null = dict((null_test or null_silhouette_test)(embedding, num_clusters, cluster=method,
                                                    labels=assignments, seed=seed))
    if "silhouette" not in null:  # a test of another statistic
        null["silhouette"] = bank_silhouette(np.asarray(embedding, np.float64), assignments,
                                             seed=seed, metric="euclidean")
    return embedding.astype(np.float32), assignments, centroids.astype(np.float32), null


def first_clustering_figures(metrics: dict[str, float], null: dict) -> dict[str, float]:
    """The ``first_clustering_*`` figures a run reports: the cluster metrics of the first
    clusters (``cluster/<name>`` keys), the descriptor silhouette, the Gaussian references'
    95th percentile and the p-value."""
    figures = {k.replace("cluster/", "first_clustering_"): v for k, v in metrics.items()}
    figures["first_clustering_silhouette"] = float(null["silhouette"])
    figures["first_clustering_null_statistic"] = float(null["statistic"])
    for key in ("null_q95", "null_q05", "gap_ratio", "separated"):
        if key in null:
            figures[f"first_clustering_{key}"] = float(null[key])
    figures["first_clustering_p_value"] = null["p_value"]
    return figures


def trusted(null: dict, trusted_silhouette: float) -> bool:
    """Whether first clusters are clear types: they separate the descriptor at least
    ``trusted_silhouette`` well and also beat the null of a collection without types
    (p-value at most :data:`NULL_P_VALUE`), and pass the test's own ``separated`` criterion
    when it has one (:func:`~distinct.cluster_evidence.null_spectral_gap_test`)."""
    return (null["silhouette"] >= trusted_silhouette and null["p_value"] <= NULL_P_VALUE
            and bool(null.get("separated", 1.0)))


def log_first_clustering(figures: dict[str, float], hold_epochs: int,
                         trusted_silhouette: float) -> None:
    """One log line: the first clustering's figures and how long it is held."""
    use = (f"held for at most {hold_epochs} epochs" if hold_epochs else
           "not used: the run starts from a random bank")
    eigengap = (" and separated (the eigengap ratio gap_ratio at most the test's "
                "max_gap_ratio)" if "first_clustering_separated" in figures else "")
    log.info("first clustering (training-free descriptor): %s; %s (trusted: silhouette "
             ">= trusted_silhouette %.2f and p_value <= %.2f against Gaussian references%s)",
             ", ".join(f"{k.removeprefix('first_clustering_')} {v:.3f}"
                       for k, v in figures.items()),
             use, trusted_silhouette, NULL_P_VALUE, eigengap)


def reproduces(method: Callable[..., np.ndarray], bank: np.ndarray, assignments: np.ndarray,
               num_clusters: int, seed: int) -> bool:
    """Whether clustering ``bank`` with ``method`` reproduces the held clusters
    ``assignments`` (NMI >= :data:`~distinct.cluster_quality.STABLE`)."""
    return agreement(assignments, method(bank, num_clusters, seed=seed)) >= STABLE
