"""Whether a clustering found types, without labels: the figures a run reports and the verdict
behind ``clustered`` (docs/RESULTS.md, "Does a folder have types?").

Three kinds of evidence are computed, each against what it would be without types:

- :func:`null_silhouette_test`: the clustering's silhouette against the silhouettes of the
  same clustering of Gaussian reference data with the embedding's principal variances (the
  gap statistic's reference distribution);
- :func:`null_spectral_gap_test`: how nearly the embedding's kNN graph falls apart into C
  pieces (the C-th eigenvalue of its normalised Laplacian) against the same Gaussian
  references, and how much more nearly than into C + 1 (the eigengap);
- :func:`consensus`: agreement of the final clustering with those of the last epochs (a
  split of a continuum drifts from epoch to epoch, types stay);
- view agreement: :func:`agreement` of the clusterings of two banks computed from
  independent point samples of every shape (a shape near an arbitrary boundary changes side
  with its sample, a shape of a type does not).

:func:`types_verdict` combines them into the run's verdict and names the test that decided.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse.csgraph import laplacian
from sklearn.metrics import normalized_mutual_info_score

from distinct.clustering import bank_silhouette, knn_affinity

__all__ = ["TypesVerdict", "agreement", "consensus", "null_silhouette_test",
           "laplacian_spectrum", "null_spectral_gap_test", "spectral_gap", "types_verdict"]


def null_silhouette_test(embedding: np.ndarray, num_clusters: int,
                         cluster: Callable[..., np.ndarray], labels: np.ndarray | None = None,
                         metric: str = "euclidean", num_references: int = 19,
                         seed: int = 0, max_shapes: int = 1000) -> dict[str, float]:
    """The silhouette of ``cluster(embedding)`` against a null without types.

    The references are Gaussian samples with the embedding's mean and principal variances
    (rows put back on the unit sphere when the embedding's are unit length), clustered by
    the same ``cluster(x, num_clusters, seed=seed)``.

    Args:
        embedding: (S, D) the clustered vectors.
        num_clusters: C.
        cluster: the clustering function.
        labels: the clustering of ``embedding`` when it is already known.
        metric: the silhouette's distance.
        num_references: reference samples; the smallest p-value is 1 / (num_references + 1).
        seed: seeds the references, the clusterings and the silhouette.
        max_shapes: larger embeddings are tested on this many rows drawn with ``seed`` (the
            references have as many), so the test costs the same on any collection.

    Returns:
        ``statistic`` and ``silhouette`` (the observed silhouette), ``null_mean``,
        ``null_q95`` (the references' mean and 95th percentile) and ``p_value`` (share of
        the references, the observation counted among them, at least as well separated).
    """
    z = np.asarray(embedding, dtype=np.float64)
    rng = np.random.default_rng(seed)
    if len(z) > max_shapes:
        keep = np.sort(rng.choice(len(z), int(max_shapes), replace=False))
        z, labels = z[keep], None if labels is None else np.asarray(labels)[keep]
    if labels is None:
        labels = cluster(z.astype(np.float32), num_clusters, seed=seed)
    observed = bank_silhouette(z, labels, seed=seed, metric=metric)
    draw = _gaussian_reference(z, rng)
    null = np.empty(int(num_references))
    for b in range(len(null)):
        ref = draw()
        null[b] = bank_silhouette(ref, cluster(ref.astype(np.float32), num_clusters, seed=seed),
                                  seed=seed, metric=metric)
    return {"statistic": float(observed), "silhouette": float(observed),
            "null_mean": float(null.mean()), "null_q95": float(np.quantile(null, 0.95)),
            "p_value": float((1 + np.sum(null >= observed)) / (len(null) + 1))}


def _gaussian_reference(z: np.ndarray, rng: np.random.Generator) -> Callable[[], np.ndarray]:
    """Draws of Gaussian data with the mean and principal variances of ``z`` (rows put back
    on the unit sphere when those of ``z`` are unit length): the gap statistic's reference."""
    mean = z.mean(axis=0)
    _, singular, basis = np.linalg.svd(z - mean, full_matrices=False)
    scale = singular / np.sqrt(max(len(z) - 1, 1))
    unit = bool(np.allclose(np.linalg.norm(z, axis=1), 1.0, atol=1e-3))

    def draw() -> np.ndarray:
        ref = (rng.normal(size=(len(z), len(scale))) * scale) @ basis + mean
        if unit:
            ref /= np.maximum(np.linalg.norm(ref, axis=1, keepdims=True), 1e-12)
        return ref
    return draw


def laplacian_spectrum(embedding: np.ndarray, n_neighbors: int = 10) -> np.ndarray:
    """Ascending eigenvalues of the normalised Laplacian of the embedding's kNN graph
    (:func:`~distinct.clustering.knn_affinity`, the graph ``spectral_knn`` cuts)."""
    z = np.asarray(embedding, dtype=np.float32)
    k = max(1, min(int(n_neighbors), len(z) - 1))
    graph = knn_affinity(z, k, "exact").astype(np.float64).toarray()
    return np.sort(np.linalg.eigvalsh(laplacian(graph, normed=True)))


def spectral_gap(embedding: np.ndarray, num_clusters: int, n_neighbors: int = 10) -> float:
    """The ``num_clusters``-th smallest eigenvalue of :func:`laplacian_spectrum`: 0 when the
    graph has C separate pieces, larger the more edges any C-way cut must break."""
    return float(max(laplacian_spectrum(embedding, n_neighbors)[int(num_clusters) - 1], 0.0))


def null_spectral_gap_test(embedding: np.ndarray, num_clusters: int, n_neighbors: int = 10,
                           max_gap_ratio: float = 0.35, num_references: int = 19,
                           seed: int = 0, max_shapes: int = 1000,
                           cluster: Callable[..., np.ndarray] | None = None,
                           labels: np.ndarray | None = None) -> dict[str, float]:
    """:func:`spectral_gap` of the embedding against Gaussian references with its principal
    variances (a sample without types, as in :func:`null_silhouette_test`), and the eigengap:
    the ratio of the C-th to the (C+1)-th eigenvalue.

    A continuum of shapes is not Gaussian in the embedding and often cuts more cleanly than
    its references do; what sets C types apart is that C pieces are much more nearly separate
    than C + 1 (the eigengap heuristic of spectral clustering), so ``separated`` also asks
    for ``gap_ratio <= max_gap_ratio``.

    ``cluster`` and ``labels`` are taken for the signature of :func:`null_silhouette_test`
    and not used: the gap does not depend on a clustering.

    Returns:
        ``statistic`` (the observed gap, smaller is more separated), ``null_mean``,
        ``null_q05`` (the references' 5th percentile), ``p_value`` (share of the references,
        the observation counted among them, at most as large), ``gap_ratio`` and
        ``separated`` (1.0 when ``gap_ratio <= max_gap_ratio``, else 0.0).
    """
    z = np.asarray(embedding, dtype=np.float64)
    rng = np.random.default_rng(seed)
    if len(z) > max_shapes:
        z = z[np.sort(rng.choice(len(z), int(max_shapes), replace=False))]
    values = np.maximum(laplacian_spectrum(z, n_neighbors), 0.0)
    observed = float(values[int(num_clusters) - 1])
    ratio = observed / max(float(values[min(int(num_clusters), len(values) - 1)]), 1e-12)
    draw = _gaussian_reference(z, rng)
    null = np.array([spectral_gap(draw(), num_clusters, n_neighbors)
                     for _ in range(int(num_references))])
    return {"statistic": observed, "null_mean": float(null.mean()),
            "null_q05": float(np.quantile(null, 0.05)),
            "p_value": float((1 + np.sum(null <= observed)) / (len(null) + 1)),
            "gap_ratio": float(ratio), "separated": float(ratio <= max_gap_ratio)}


def agreement(labels: np.ndarray, other: np.ndarray) -> float:
    """NMI between two clusterings of the same shapes (1: the same partition, whatever the
    cluster ids)."""
    return float(normalized_mutual_info_score(labels, other))


def consensus(final: np.ndarray, history: Sequence[np.ndarray]) -> float:
    """Mean :func:`agreement` of the final clustering with each earlier one of ``history``
    (NaN when there is none)."""
    scores = [agreement(final, h) for h in history]
    return float(np.mean(scores)) if scores else float("nan")


@dataclass
class TypesVerdict:
    """Whether the run found types, which test decided, and the figures.

    Attributes:
        has_types: the verdict (``clustered`` in ``metrics.json``).
        test: the test that decided: the first one that failed, else ``"all"``.
        figures: every figure with its threshold, ``{name: (value, threshold)}``.
    """

    has_types: bool
    test: str
    figures: dict[str, tuple[float, float]] = field(default_factory=dict)

    def summary(self) -> str:
        """One line: each figure against its threshold."""
        return ", ".join(f"{k} {v:.3f} (>= {t:.2f})" for k, (v, t) in self.figures.items())


def types_verdict(figures: dict[str, float], thresholds: dict[str, float],
                  empty_clusters: int = 0) -> TypesVerdict:
    """Types are found when no cluster is empty and every figure reaches its threshold; a
    figure that could not be computed (NaN) fails. The figures are tested in the order of
    ``thresholds``."""
    table = {k: (float(figures.get(k, float("nan"))), float(t)) for k, t in thresholds.items()}
    if empty_clusters:
        return TypesVerdict(False, "empty_clusters", table)
    for name, (value, threshold) in table.items():
        if not value >= threshold:  # NaN fails too
            return TypesVerdict(False, name, table)
    return TypesVerdict(True, "all", table)
