"""The figures of a bank clustering: sizes and agreement with labels where the collection has
them, and, without labels, how well the clusters separate and how stable they are (the
verdict on whether they are types is :mod:`distinct.cluster_evidence`'s)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from distinct.cluster_evidence import agreement, consensus, types_verdict
from distinct.clustering import bank_silhouette, cluster_sizes
from distinct.evaluation.metrics import cluster_metrics

SEPARATED = 0.25
"""Silhouette of the final bank clustering from which a run counts as clustered."""
STABLE = 0.9
"""NMI between the last two clusterings from which a run counts as clustered, and the
consensus of the final clustering with those of the last :data:`CONSENSUS_EPOCHS` epochs."""
CONSENSUS_EPOCHS = 5
"""Earlier clusterings the final one is compared with
(:func:`~distinct.cluster_evidence.consensus`)."""
CLUSTER_FIGURES = ("cluster_silhouette", "cluster_stability", "cluster_consensus",
                   "cluster_view_agreement", "cluster_descriptor_support")
"""The figures ``callbacks.recluster.clustered_thresholds`` can name."""
DESCRIPTOR_FIGURE = "cluster_descriptor_support"
"""The figure only a run with first clusters from a descriptor measures; its threshold is
dropped in a run without one."""


def resolve_thresholds(thresholds: dict[str, float] | None) -> dict[str, float]:
    """``{figure: threshold}`` a run must reach to count as clustered (default: silhouette
    :data:`SEPARATED`, stability :data:`STABLE`); every figure one of :data:`CLUSTER_FIGURES`."""
    out = {k: float(v) for k, v in (thresholds or {
        "cluster_silhouette": SEPARATED, "cluster_stability": STABLE}).items()}
    unknown = set(out) - set(CLUSTER_FIGURES)
    if unknown:
        raise ValueError(f"callbacks.recluster.clustered_thresholds: unknown figure(s) "
                         f"{sorted(unknown)}; valid: {list(CLUSTER_FIGURES)}")
    return out


def cluster_summary(assignments: np.ndarray, num_clusters: int,
                    labels: np.ndarray | None) -> dict[str, float]:
    """Cluster sizes and, when labels exist, NMI / ARI / Hungarian accuracy."""
    sizes = cluster_sizes(assignments, num_clusters)
    out = {"cluster/min_size": float(sizes.min()), "cluster/max_size": float(sizes.max()),
           "cluster/empty": float((sizes == 0).sum())}
    if labels is not None and (labels >= 0).all():
        out.update({f"cluster/{k}": v for k, v in cluster_metrics(labels, assignments).items()})
    return out


def descriptor_silhouette(embedding: np.ndarray, assignments: np.ndarray,
                          seed: int = 0) -> float:
    """The Euclidean silhouette of clusters in a descriptor's embedding (S, D)."""
    return bank_silhouette(np.asarray(embedding, np.float64), assignments, seed=seed,
                           metric="euclidean")


def measured_thresholds(thresholds: dict[str, float], descriptor: bool) -> dict[str, float]:
    """``thresholds`` without :data:`DESCRIPTOR_FIGURE`'s where no descriptor was measured."""
    return thresholds if descriptor else {k: v for k, v in thresholds.items()
                                          if k != DESCRIPTOR_FIGURE}


def descriptor_support(assignments: np.ndarray, descriptor: tuple[np.ndarray, float],
                       seed: int = 0) -> float:
    """How well clusters of the bank separate the training-free descriptor, relative to the
    descriptor's own first clusters: the Euclidean silhouette of ``assignments`` in the
    embedding of ``descriptor = (embedding (S, D), silhouette of its first clusters)`` over
    that silhouette (NaN when it is not positive). Types differ in parts the descriptor
    measures, so the network's types separate it about as well as its own clusters (near 1
    or above); a split of a continuum of proportions, which the descriptor aligns away, hardly
    separates it (near 0)."""
    embedding, reference = descriptor
    if not reference > 0:
        return float("nan")
    return descriptor_silhouette(embedding, assignments, seed) / float(reference)


def separation_figures(bank: np.ndarray, assignments: np.ndarray, num_clusters: int,
                       thresholds: dict[str, float], previous: np.ndarray | None = None,
                       history: Sequence[np.ndarray] = (),
                       view_assignments: np.ndarray | None = None, seed: int = 0,
                       descriptor: tuple[np.ndarray, float] | None = None) -> dict:
    """Whether the clusters ``assignments`` of ``bank`` are types, without labels:
    ``cluster_sizes``, the bank's cosine ``cluster_silhouette``, ``cluster_stability`` (NMI
    with the clustering before it, ``previous``), ``cluster_consensus`` (mean NMI with the
    earlier clusterings ``history``), ``cluster_view_agreement`` (NMI with
    ``view_assignments``, the clustering of a bank from other point samples),
    ``cluster_descriptor_support`` (:func:`descriptor_support` of ``descriptor``; without one
    its threshold is dropped) and ``clustered``: every figure named in ``thresholds`` at or
    above its threshold and no empty cluster; ``types_test`` names the test that decided
    (``all`` when every one passed)."""
    sizes = cluster_sizes(assignments, num_clusters)
    figures = {
        "cluster_silhouette": bank_silhouette(bank, assignments, seed=seed),
        "cluster_stability": (float("nan") if previous is None else
                              agreement(previous, assignments)),
        "cluster_consensus": consensus(assignments, history),
        "cluster_view_agreement": (float("nan") if view_assignments is None else
                                   agreement(assignments, view_assignments)),
        DESCRIPTOR_FIGURE: (float("nan") if descriptor is None else
                            descriptor_support(assignments, descriptor, seed)),
    }
    verdict = types_verdict(figures, measured_thresholds(thresholds, descriptor is not None),
                            empty_clusters=int((sizes == 0).sum()))
    return {"cluster_sizes": sizes.tolist(), **figures, "clustered": verdict.has_types,
            "types_test": verdict.test, "types_figures": verdict.summary()}
