"""Clustering of the memory bank of shape features, and unit-length centroids.

Every method has the signature ``method(bank, num_clusters, seed) -> labels`` with ``bank``
an (S, D) float array and labels (S,) int64 in ``[0, num_clusters)``. Configs in
``conf/cluster/*.yaml`` pick one with ``_target_`` + ``_partial_`` and hand it to
:class:`distinct.callbacks.ReclusterCallback`.
"""

from __future__ import annotations

import importlib.util
import warnings

import numpy as np
import sklearn
from scipy import sparse
from sklearn.cluster import AgglomerativeClustering, KMeans, SpectralClustering, kmeans_plusplus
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


SPECTRAL_SOLVERS = ("auto", "dense", "arpack", "lobpcg", "amg")
# Below this many shapes the affinity is densified (as before: exact, and valid when C is
# close to S); up to AMG_MIN_SHAPES ARPACK on the sparse graph is fastest; above, ARPACK's
# shift-invert factorisation grows too slow and an AMG-preconditioned LOBPCG wins.
DENSE_MAX_SHAPES = 2000
AMG_MIN_SHAPES = 20000


def _has_module(name: str) -> bool:
    return importlib.util.find_spec(name) is not None


def choose_eigen_solver(num_shapes: int, num_clusters: int) -> str:
    """The eigen solver ``spectral_knn(eigen_solver="auto")`` uses for this problem size.

    ``"dense"`` (dense affinity, ARPACK) up to ``max(2000, 2 C)`` shapes, ``"arpack"`` on
    the sparse graph below :data:`AMG_MIN_SHAPES`, then ``"amg"`` when ``pyamg`` is
    installed (``pip install distinct[amg]``) and ``"lobpcg"`` otherwise.
    """
    if num_shapes <= max(DENSE_MAX_SHAPES, 2 * num_clusters):
        return "dense"
    if num_shapes < AMG_MIN_SHAPES:
        return "arpack"
    return "amg" if _has_module("pyamg") else "lobpcg"


def knn_affinity(bank: np.ndarray, n_neighbors: int) -> sparse.csr_matrix:
    """Symmetrised 0/1 kNN connectivity ``0.5 (A + A^T)`` (self included), float32 CSR.

    The neighbour search is chunked (256 MB working memory), so memory stays linear in S.
    """
    with sklearn.config_context(working_memory=256):
        graph = kneighbors_graph(bank, n_neighbors, include_self=True)
    return (0.5 * (graph + graph.T)).astype(np.float32).tocsr()


def spectral_knn(
    bank: np.ndarray,
    num_clusters: int,
    seed: int = 0,
    n_neighbors: int = 10,
    eigen_solver: str = "auto",
) -> np.ndarray:
    """Spectral clustering on a sparse, symmetrised k-nearest-neighbour affinity graph.

    Linear in memory in the number of shapes (the dense RBF form is quadratic) and with the
    same quality on our data; ``cluster_qr`` label assignment is deterministic.
    ``eigen_solver``: one of :data:`SPECTRAL_SOLVERS`; ``"auto"`` picks by size with
    :func:`choose_eigen_solver` (``benchmarks/bench_clustering.py`` measures them).
    """
    bank = _check(bank, num_clusters)
    if eigen_solver not in SPECTRAL_SOLVERS:
        raise ValueError(
            f"cluster.method.eigen_solver must be one of {SPECTRAL_SOLVERS}, got {eigen_solver!r}"
        )
    if eigen_solver == "auto":
        eigen_solver = choose_eigen_solver(len(bank), num_clusters)
    if eigen_solver == "amg" and not _has_module("pyamg"):
        raise ValueError("cluster.method.eigen_solver=amg needs pyamg: pip install 'distinct[amg]'")
    n_neighbors = max(1, min(n_neighbors, len(bank) - 1))
    affinity = knn_affinity(bank, n_neighbors)
    if eigen_solver == "dense":
        # dense eigensolver input: also valid when C is close to S
        affinity, eigen_solver = affinity.astype(np.float64).toarray(), "arpack"
    model = SpectralClustering(
        n_clusters=num_clusters,
        affinity="precomputed",
        assign_labels="cluster_qr",
        eigen_solver=eigen_solver,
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


KMEANS_BACKENDS = ("auto", "sklearn", "faiss")
FAISS_MIN_SHAPES = 200_000


def kmeans(
    bank: np.ndarray,
    num_clusters: int,
    seed: int = 0,
    n_init: int = 10,
    backend: str = "auto",
) -> np.ndarray:
    """k-means: scikit-learn (k-means++ init, ``n_init`` restarts), or faiss for huge banks.

    ``backend="auto"`` uses faiss (``pip install faiss-cpu``) from :data:`FAISS_MIN_SHAPES`
    shapes when it is installed, scikit-learn otherwise; ``"faiss"`` forces it.
    """
    bank = _check(bank, num_clusters)
    if backend not in KMEANS_BACKENDS:
        raise ValueError(f"cluster.method.backend must be one of {KMEANS_BACKENDS}, got {backend!r}")
    use_faiss = backend == "faiss" or (
        backend == "auto" and len(bank) >= FAISS_MIN_SHAPES and _has_module("faiss")
    )
    if use_faiss:
        if not _has_module("faiss"):
            raise ValueError("cluster.method.backend=faiss needs faiss: pip install faiss-cpu")
        import faiss

        x = np.ascontiguousarray(bank, dtype=np.float32)
        best = None
        for restart in range(max(1, n_init)):  # k-means++ seeding, as scikit-learn
            init, _ = kmeans_plusplus(x, num_clusters, random_state=seed + restart)
            model = faiss.Kmeans(x.shape[1], num_clusters, niter=50, seed=seed + restart,
                                 min_points_per_centroid=1, max_points_per_centroid=1 << 30)
            model.train(x, init_centroids=init.astype(np.float32))
            if best is None or model.obj[-1] < best.obj[-1]:
                best = model
        return best.index.search(x, 1)[1][:, 0].astype(np.int64)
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
