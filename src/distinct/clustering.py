"""Clustering of the memory bank of shape features, and unit-length centroids.

Every method has the signature ``method(bank, num_clusters, seed) -> labels`` with ``bank``
an (S, D) float array and labels (S,) int64 in ``[0, num_clusters)``. Configs in
``conf/cluster/*.yaml`` pick one with ``_target_`` + ``_partial_`` and hand it to
:class:`distinct.recluster.ReclusterCallback`.
"""

from __future__ import annotations

import importlib.util
import warnings

import numpy as np
import sklearn
from scipy import sparse
from sklearn.cluster import AgglomerativeClustering, KMeans, SpectralClustering, kmeans_plusplus
from sklearn.metrics import pairwise_distances_argmin
from sklearn.neighbors import NearestNeighbors

from distinct.memory_guard import check_allocation


def _check(bank: np.ndarray, num_clusters: int) -> np.ndarray:
    bank = np.asarray(bank, dtype=np.float64)
    if bank.ndim != 2:
        raise ValueError(f"the memory bank must be (num_shapes, dim), got shape {bank.shape}")
    if num_clusters < 2:
        raise ValueError(f"num_clusters must be >= 2, got {num_clusters}")
    if num_clusters > len(bank):
        raise ValueError(
            f"num_clusters={num_clusters} is larger than the number of shapes "
            f"({len(bank)})"
        )
    if not np.isfinite(bank).all():
        raise ValueError("the memory bank contains NaN or inf values")
    return bank


# float64 S x S copies scikit-learn holds at once for a dense spectral clustering (affinity,
# Laplacian, eigen solver work) and for Ward linkage (condensed distances, linkage work)
DENSE_SPECTRAL_COPIES = 3
WARD_COPIES = 1.5


def check_dense(num_shapes: int, copies: float, what: str, fix: str,
                memory_limit_gb: float | None = None) -> None:
    """Fail with ``fix`` when ``copies`` dense S x S float64 matrices would not fit (the
    memory available now, or ``memory_limit_gb``)."""
    limit = None if memory_limit_gb is None else float(memory_limit_gb) * (1 << 30)
    check_allocation(copies * 8.0 * num_shapes * num_shapes,
                     f"{what} of {num_shapes} shapes ({num_shapes} x {num_shapes})", fix, limit)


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


NEIGHBOR_SEARCHES = ("auto", "exact", "ivf")
# From this many shapes the kNN graph comes from the inverted-file search: the exact brute
# force is quadratic in the number of shapes and then takes most of the re-clustering.
IVF_MIN_SHAPES = 20000


def choose_neighbor_search(num_shapes: int) -> str:
    """The search ``knn_affinity(neighbor_search="auto")`` uses: ``"exact"`` below
    :data:`IVF_MIN_SHAPES` shapes, ``"ivf"`` from there."""
    return "ivf" if num_shapes >= IVF_MIN_SHAPES else "exact"


def exact_knn(bank: np.ndarray, n_neighbors: int) -> np.ndarray:
    """``(S, k)`` indices of the ``k`` nearest rows of every row (itself included), by
    scikit-learn's chunked brute force (256 MB working memory)."""
    with sklearn.config_context(working_memory=256):
        return NearestNeighbors(n_neighbors=n_neighbors).fit(bank).kneighbors(
            bank, return_distance=False)


def ivf_knn(bank: np.ndarray, n_neighbors: int, num_cells: int | None = None,
            num_probes: int = 12, seed: int = 0, working_memory_mb: int = 256) -> np.ndarray:
    """Approximate ``(S, k)`` nearest-neighbour indices (itself included) by an inverted file.

    k-means (scikit-learn, on a subsample of 64 rows per cell) splits the rows into
    ``num_cells`` cells (default ``sqrt(S)``); the rows of a cell are compared exactly
    (float32 GEMM) with every row of the ``num_probes`` cells whose centres are nearest to
    that cell's centre (itself first), so the cost is ``S * num_probes * S / num_cells``
    distances instead of ``S^2``. A neighbour is missed only when it lies outside those
    cells: on clustered data the default probes find nearly all true neighbours, in a
    fraction of the exact graph's time (``benchmarks/bench_clustering.py`` reports recall
    and time of both). On unstructured data (uniform random) recall drops, which only
    matters where there are no clusters to find. Scores are computed ``working_memory_mb``
    at a time, so memory stays linear in S even when one cell holds most rows.
    """
    x = np.ascontiguousarray(bank, dtype=np.float32)
    num, k = len(x), int(n_neighbors)
    if not 1 <= k <= num:
        raise ValueError(f"n_neighbors must be in [1, {num}], got {n_neighbors}")
    cells = int(num_cells or max(1, round(np.sqrt(num))))
    if not 1 <= cells <= num:
        raise ValueError(f"num_cells must be in [1, {num}], got {num_cells}")
    probes = max(1, min(int(num_probes), cells))
    rng = np.random.default_rng(seed)
    train = x[rng.choice(num, size=min(num, 64 * cells), replace=False)]
    centres = KMeans(n_clusters=cells, n_init=1, max_iter=20, random_state=seed).fit(
        train).cluster_centers_.astype(np.float32)
    cell = pairwise_distances_argmin(x, centres)
    order = np.argsort(cell, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(cell, minlength=cells))])
    centre_d2 = ((centres[:, None, :] - centres[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(centre_d2, -1.0)  # a cell probes itself first, even beside a twin
    nearest_cells = np.argsort(centre_d2, axis=1, kind="stable")
    out = np.empty((num, k), dtype=np.int64)
    for c in range(cells):
        queries = order[bounds[c]:bounds[c + 1]]
        if len(queries) == 0:
            continue
        probed, total = [], 0
        for other in nearest_cells[c]:  # the probes, widened until they hold k rows
            probed.append(order[bounds[other]:bounds[other + 1]])
            total += len(probed[-1])
            if len(probed) >= probes and total >= k:
                break
        cand = np.concatenate(probed)
        # distances are translation invariant: relative to the cell's centre the dot-product
        # form loses no float32 precision to a large common offset (a collapsed bank)
        keys = (x[cand] - centres[c]).T.copy()
        key_half_sq = 0.5 * np.einsum("ij,ij->j", keys, keys)
        # a cell may hold most rows (a collapsed bank): score <= working_memory_mb at a time
        rows = max(1, (int(working_memory_mb) << 20) // (4 * len(cand)))
        for start in range(0, len(queries), rows):
            chunk = queries[start:start + rows]
            # x.y - |y|^2 / 2 = (|x|^2 - |x - y|^2) / 2: largest = nearest
            scores = (x[chunk] - centres[c]) @ keys - key_half_sq
            top = np.argpartition(-scores, k - 1, axis=1)[:, :k] if k < len(cand) else \
                np.broadcast_to(np.arange(len(cand)), (len(chunk), len(cand)))
            out[chunk] = cand[top]
    return out


def knn_affinity(bank: np.ndarray, n_neighbors: int,
                 neighbor_search: str = "auto") -> sparse.csr_matrix:
    """Symmetrised 0/1 kNN connectivity ``0.5 (A + A^T)`` (self included), float32 CSR.

    ``neighbor_search``: ``"exact"`` (:func:`exact_knn`), ``"ivf"`` (:func:`ivf_knn`,
    approximate) or ``"auto"``: exact below :data:`IVF_MIN_SHAPES` shapes. Memory stays
    linear in S either way.
    """
    if neighbor_search not in NEIGHBOR_SEARCHES:
        raise ValueError(f"cluster.neighbor_search must be one of {NEIGHBOR_SEARCHES}, "
                         f"got {neighbor_search!r}")
    num = len(bank)
    if neighbor_search == "auto":
        neighbor_search = choose_neighbor_search(num)
    search = ivf_knn if neighbor_search == "ivf" else exact_knn
    cols = search(bank, n_neighbors).ravel()
    rows = np.repeat(np.arange(num), n_neighbors)
    graph = sparse.csr_matrix((np.ones(len(cols), dtype=np.float32), (rows, cols)),
                              shape=(num, num))
    return (0.5 * (graph + graph.T)).astype(np.float32).tocsr()


def spectral_knn(
    bank: np.ndarray,
    num_clusters: int,
    seed: int = 0,
    n_neighbors: int = 10,
    eigen_solver: str = "auto",
    neighbor_search: str = "auto",
    memory_limit_gb: float | None = None,
) -> np.ndarray:
    """Spectral clustering on a sparse, symmetrised k-nearest-neighbour affinity graph.

    Linear in memory in the number of shapes (the dense RBF form is quadratic) and with the
    same quality on our data; ``cluster_qr`` label assignment is deterministic.
    ``eigen_solver``: one of :data:`SPECTRAL_SOLVERS`; ``"auto"`` picks by size with
    :func:`choose_eigen_solver` (``benchmarks/bench_clustering.py`` measures them).
    ``neighbor_search``: how the graph's neighbours are found (:func:`knn_affinity`: exact
    below :data:`IVF_MIN_SHAPES` shapes, an approximate inverted file from there).
    """
    bank = _check(bank, num_clusters)
    if eigen_solver not in SPECTRAL_SOLVERS:
        raise ValueError(
            f"cluster.eigen_solver must be one of {SPECTRAL_SOLVERS}, got {eigen_solver!r}"
        )
    if eigen_solver == "auto":
        eigen_solver = choose_eigen_solver(len(bank), num_clusters)
    if eigen_solver == "amg" and not _has_module("pyamg"):
        raise ValueError("cluster.eigen_solver=amg needs pyamg: pip install 'distinct[amg]'")
    if eigen_solver == "dense":
        check_dense(len(bank), DENSE_SPECTRAL_COPIES, "cluster.eigen_solver=dense",
                    "use cluster.eigen_solver=arpack (sparse affinity)",
                    memory_limit_gb)
    n_neighbors = max(1, min(n_neighbors, len(bank) - 1))
    affinity = knn_affinity(bank, n_neighbors, neighbor_search)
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
    bank: np.ndarray, num_clusters: int, seed: int = 0, gamma: float = 1.0,
    memory_limit_gb: float | None = None,
) -> np.ndarray:
    """The authors' setting: ``SpectralClustering(n_clusters=C, gamma=1)``, dense RBF affinity.

    Quadratic memory: stops with the setting to change when the dense affinity would not
    fit (the memory available now, or ``memory_limit_gb``)."""
    bank = _check(bank, num_clusters)
    check_dense(len(bank), DENSE_SPECTRAL_COPIES, "cluster=spectral_rbf: the dense RBF affinity",
                "use cluster=spectral (sparse kNN affinity, linear memory)", memory_limit_gb)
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
        raise ValueError(f"cluster.backend must be one of {KMEANS_BACKENDS}, got {backend!r}")
    use_faiss = backend == "faiss" or (
        backend == "auto" and len(bank) >= FAISS_MIN_SHAPES and _has_module("faiss")
    )
    if use_faiss:
        if not _has_module("faiss"):
            raise ValueError("cluster.backend=faiss needs faiss: pip install faiss-cpu")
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


def agglomerative(bank: np.ndarray, num_clusters: int, seed: int = 0,
                  memory_limit_gb: float | None = None) -> np.ndarray:
    """Ward agglomerative clustering (deterministic; ``seed`` unused). Quadratic memory
    (pairwise distances): checked first as :func:`spectral_rbf`."""
    bank = _check(bank, num_clusters)
    check_dense(len(bank), WARD_COPIES, "cluster=agglomerative: Ward's pairwise distances",
                "use cluster=spectral or cluster=kmeans (linear memory)", memory_limit_gb)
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


def bank_silhouette(bank: np.ndarray, labels: np.ndarray, seed: int = 0,
                    max_shapes: int = 5000, metric: str = "cosine") -> float:
    """Mean silhouette (``metric``: a scikit-learn distance, cosine for g) of a clustering of
    the bank (on at most ``max_shapes`` shapes, drawn with ``seed``); -1 when it is undefined
    (fewer than two populated clusters, or every shape its own cluster)."""
    labels = np.asarray(labels)
    if not 2 <= len(np.unique(labels)) < len(labels):
        return -1.0
    from sklearn.metrics import silhouette_score

    sample = min(len(labels), int(max_shapes))
    return float(silhouette_score(np.asarray(bank, dtype=np.float64), labels, metric=metric,
                                  sample_size=sample if sample < len(labels) else None,
                                  random_state=seed))
