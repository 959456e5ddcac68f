"""A run's first clusters from a training-free descriptor (``init_bank="descriptor"``), and
the rules that decide how long they are held: trusted when they pass a test against data
without types, handed over once the bank of g reproduces them, released when the network
finds other, clear types (:class:`HoldRule`).

:class:`~distinct.recluster.ReclusterCallback` calls these on rank 0 and broadcasts.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from sklearn.metrics import silhouette_samples

from distinct.cluster_evidence import agreement, null_silhouette_test
from distinct.cluster_quality import (
    CONSENSUS_EPOCHS,
    STABLE,
    descriptor_silhouette,
    descriptor_support,
    separation_figures,
)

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
        null["silhouette"] = descriptor_silhouette(embedding, assignments, seed)
    return embedding.astype(np.float32), assignments, centroids.astype(np.float32), null


def uncertain_shapes(embedding: np.ndarray, assignments: np.ndarray,
                     core_silhouette: float) -> np.ndarray:
    """(S,) bool: the shapes whose silhouette in the descriptor ``embedding`` (Euclidean,
    :func:`sklearn.metrics.silhouette_samples`) is below ``core_silhouette``, the most certain
    shape of every cluster excepted. Below 0 a shape is nearer, on average, to another first
    cluster than to its own: where a descriptor clustering puts shapes on the wrong side,
    it puts these. Held first clusters give them no cluster target
    (:func:`place_uncertain`)."""
    labels = np.asarray(assignments, dtype=np.int64)
    if len(np.unique(labels)) < 2:
        return np.zeros(len(labels), dtype=bool)
    scores = silhouette_samples(np.asarray(embedding, dtype=np.float64), labels)
    uncertain = scores < float(core_silhouette)
    for cluster in np.unique(labels):
        members = np.flatnonzero(labels == cluster)
        uncertain[members[np.argmax(scores[members])]] = False
    return uncertain


def place_uncertain(bank: np.ndarray, centroids: np.ndarray, assignments: np.ndarray,
                    uncertain: np.ndarray) -> np.ndarray:
    """``assignments`` with each ``uncertain`` shape in the cluster of the centroid its g in
    ``bank`` is nearest (largest dot product; the cluster loss pulls the certain shapes'
    g towards their centroids), so the network trained on the certain core places them."""
    placed = np.asarray(assignments, dtype=np.int64).copy()
    rows = np.flatnonzero(uncertain)
    if len(rows):
        placed[rows] = np.argmax(np.asarray(bank)[rows] @ np.asarray(centroids).T, axis=1)
    return placed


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


HAND_OVER, RELEASE, HOLD = "hand_over", "release", "hold"
"""What :class:`HoldRule` decides about held first clusters at the start of an epoch."""


def log_hold_decision(epoch: int, decision: str, figures: dict[str, float]) -> None:
    """One log line when held first clusters are handed over or released."""
    if decision != HOLD:
        log.info("epoch %d: the bank's own clusters %s (%s): re-clustering from g from now on",
                 epoch, "reproduce the first clusters" if decision == HAND_OVER else
                 "are other clear types: the first clusters are released",
                 ", ".join(f"{k} {v:.3f}" for k, v in figures.items()))


def keeps_handed_over(new: np.ndarray, current: np.ndarray,
                      descriptor: tuple[np.ndarray, float] | None, margin: float,
                      seed: int = 0) -> bool:
    """Whether clusters handed over from first clusters, ``current``, are kept instead of the
    re-clustering ``new``: ``new``'s descriptor support
    (:func:`~distinct.cluster_quality.descriptor_support` in ``descriptor``) is more than
    ``margin`` below theirs. Types both the descriptor and the network found are not given up
    for a split the descriptor sees less (a drift into a continuum); False without a
    descriptor."""
    if descriptor is None:
        return False
    supports = [descriptor_support(a, descriptor, seed) for a in (new, current)]
    kept = not supports[0] >= supports[1] - margin
    if kept:
        log.info("re-clustering not adopted: descriptor support %.3f of the new clusters, "
                 "%.3f of the handed-over ones (margin %.2f)", *supports, margin)
    return kept


@dataclass
class HoldRule:
    """How long first clusters are held, decided each epoch from the bank of g: handed over
    when clustering the bank reproduces them (NMI >= :data:`~distinct.cluster_quality.STABLE`:
    the network has learnt them); released when, for the last
    :data:`~distinct.cluster_quality.CONSENSUS_EPOCHS` epochs, the bank's own clusters are
    other clusters that are types by the run's own verdict, with ``release_silhouette`` for
    the silhouette (the network, trained on the first clusters, finds other, clearer ones:
    the descriptor split the collection wrongly); else held. ``release_silhouette=None``
    never releases.

    ``own_history`` holds the bank's own clusterings of the held epochs."""

    release_silhouette: float | None = None
    own_history: list[np.ndarray] = field(default_factory=list)

    def decide(self, bank: np.ndarray, own: np.ndarray, held: np.ndarray,
               num_clusters: int, seed: int = 0) -> tuple[str, dict]:
        """``(decision, figures)`` for the held clusters ``held`` given ``own``, the
        clustering of ``bank``: :data:`HAND_OVER`, :data:`RELEASE` or :data:`HOLD`, and the
        figures of the bank's own clusters it was decided on."""
        figures = {"nmi_with_first_clusters": agreement(held, own)}
        history, self.own_history = (self.own_history[-CONSENSUS_EPOCHS:],
                                     [*self.own_history[-CONSENSUS_EPOCHS + 1:], own])
        if figures["nmi_with_first_clusters"] >= STABLE:
            return HAND_OVER, figures
        if self.release_silhouette is None or len(history) < CONSENSUS_EPOCHS:
            return HOLD, figures
        thresholds = {"cluster_silhouette": self.release_silhouette,
                      "cluster_stability": STABLE, "cluster_consensus": STABLE}
        verdict = separation_figures(bank, own, num_clusters, thresholds, history[-1],
                                     history, seed=seed)
        figures.update({k: verdict[k] for k in thresholds})
        return (RELEASE if verdict["clustered"] else HOLD), figures
