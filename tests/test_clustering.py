import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score

from distinct.clustering import (
    IVF_MIN_SHAPES,
    _has_module,
    agglomerative,
    choose_eigen_solver,
    choose_neighbor_search,
    cluster_sizes,
    exact_knn,
    ivf_knn,
    kmeans,
    knn_affinity,
    spectral_knn,
    spectral_rbf,
    unit_centroids,
)
from distinct.evaluation.metrics import cluster_metrics, gt_auroc, hungarian_accuracy

METHODS = [spectral_knn, spectral_rbf, kmeans, agglomerative]


def blobs(n_per=20, dim=8, k=3, seed=0):
    rng = np.random.default_rng(seed)
    centres = np.eye(dim)[:k] * 3
    x = np.concatenate([c + 0.1 * rng.normal(size=(n_per, dim)) for c in centres])
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x, np.repeat(np.arange(k), n_per)


@pytest.mark.parametrize("method", METHODS)
def test_methods_recover_separated_clusters(method):
    x, y = blobs()
    labels = method(x, 3, seed=0)
    assert labels.shape == (60,) and labels.dtype == np.int64
    assert set(labels) <= {0, 1, 2}
    assert cluster_metrics(y, labels)["nmi"] == pytest.approx(1.0)


@pytest.mark.parametrize("method", METHODS)
def test_methods_reject_bad_num_clusters(method):
    x, _ = blobs(n_per=2)
    with pytest.raises(ValueError, match="num_clusters"):
        method(x, 1)
    with pytest.raises(ValueError, match="larger than the number of shapes"):
        method(x, 7)


def test_unit_centroids_are_normalised_means():
    x, y = blobs()
    c = unit_centroids(x, y, 3)
    assert np.allclose(np.linalg.norm(c, axis=1), 1, atol=1e-6)
    mean0 = x[y == 0].mean(0)
    assert np.allclose(c[0], mean0 / np.linalg.norm(mean0), atol=1e-6)


def test_empty_and_cancelling_clusters_give_finite_unit_centroids():
    bank = np.array([[1.0, 0], [-1.0, 0], [0, 1.0], [0.6, 0.8]])
    labels = np.array([0, 0, 1, 1])  # cluster 0 cancels out, cluster 2 is empty
    c = unit_centroids(bank, labels, 3)
    assert np.isfinite(c).all()
    assert np.allclose(np.linalg.norm(c, axis=1), 1, atol=1e-6)
    assert cluster_sizes(labels, 3).tolist() == [2, 2, 0]


def test_hungarian_accuracy_and_auroc_hand_cases():
    assert hungarian_accuracy([0, 0, 1, 1], [1, 1, 0, 0]) == 1.0
    assert hungarian_accuracy([0, 0, 1, 1], [0, 1, 0, 1]) == 0.5
    scores = np.array([[0.1, 0.9, 0.8, 0.2], [0.5, 0.5, 0.5, 0.5], [0.0, 1.0, 0.2, 0.3]])
    masks = np.array([[0, 1, 1, 0], [0, 0, 0, 0], [1, 0, 0, 0]], dtype=bool)
    # shape 0 perfect (1.0), shape 1 skipped (no positives), shape 2 worst (0.0)
    assert gt_auroc(scores, masks) == pytest.approx(0.5)


@pytest.mark.parametrize("method", METHODS)
def test_as_many_clusters_as_shapes(method):
    x, _ = blobs(n_per=2, k=3)  # 6 shapes
    labels = method(x, 6, seed=0)
    assert labels.shape == (6,) and labels.max() < 6


def test_per_shape_auroc_matches_sklearn_with_ties():
    from sklearn.metrics import roc_auc_score

    from distinct.evaluation.metrics import per_shape_auroc

    rng = np.random.default_rng(0)
    scores = rng.integers(0, 5, size=(6, 50)).astype(float)  # many ties
    masks = rng.random((6, 50)) < 0.3
    ours = per_shape_auroc(scores, masks)
    ref = [roc_auc_score(m, s) for s, m in zip(scores, masks, strict=True)]
    assert np.allclose(ours, ref)


# ---------------------------------------------------------------- solvers and quality


def sphere_blobs(num_shapes=2000, num_clusters=12, dim=16, spread=0.15, seed=1):
    """Unit-length features around random unit centres (a memory bank's geometry)."""
    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(num_clusters, dim))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    y = rng.integers(0, num_clusters, num_shapes)
    x = centres[y] + spread * rng.normal(size=(num_shapes, dim)) / np.sqrt(dim)
    return x / np.linalg.norm(x, axis=1, keepdims=True), y


SOLVERS = ["dense", "arpack", "lobpcg"] + (["amg"] if _has_module("pyamg") else [])


@pytest.mark.parametrize("solver", SOLVERS)
def test_spectral_knn_every_eigen_solver_recovers_blobs(solver):
    from sklearn.metrics import adjusted_rand_score

    x, y = sphere_blobs()
    labels = spectral_knn(x, 12, seed=0, eigen_solver=solver)
    assert labels.shape == (2000,) and labels.dtype == np.int64
    assert adjusted_rand_score(y, labels) >= 0.95


@pytest.mark.parametrize("method", [spectral_rbf, kmeans, agglomerative])
def test_other_methods_recover_blobs(method):
    from sklearn.metrics import adjusted_rand_score

    x, y = sphere_blobs(num_shapes=1500)
    assert adjusted_rand_score(y, method(x, 12, seed=0)) >= 0.95


@pytest.mark.skipif(not _has_module("faiss"), reason="faiss not installed")
def test_kmeans_faiss_backend_recovers_blobs():
    from sklearn.metrics import adjusted_rand_score

    x, y = sphere_blobs(num_shapes=1500)
    assert adjusted_rand_score(y, kmeans(x, 12, seed=0, backend="faiss")) >= 0.95


def test_eigen_solver_choice_by_size_and_errors(monkeypatch):
    from distinct import clustering

    assert choose_eigen_solver(64, 4) == "dense"
    assert choose_eigen_solver(3000, 1600) == "dense"  # C close to S
    assert choose_eigen_solver(9843, 40) == "arpack"
    big = choose_eigen_solver(100_000, 40)
    assert big == ("amg" if _has_module("pyamg") else "lobpcg")
    monkeypatch.setattr(clustering, "_has_module", lambda name: False)
    assert choose_eigen_solver(100_000, 40) == "lobpcg"
    x, _ = blobs()
    with pytest.raises(ValueError, match="pyamg"):
        spectral_knn(x, 3, eigen_solver="amg")
    with pytest.raises(ValueError, match="faiss"):
        kmeans(x, 3, backend="faiss")
    with pytest.raises(ValueError, match="eigen_solver"):
        spectral_knn(x, 3, eigen_solver="eigh")
    with pytest.raises(ValueError, match="backend"):
        kmeans(x, 3, backend="cuml")


def test_knn_affinity_is_symmetric_sparse_connectivity():
    x, _ = blobs()
    a = knn_affinity(x, 5)
    assert a.shape == (60, 60) and a.dtype == np.float32
    assert abs(a - a.T).max() == 0
    assert set(np.unique(a.data)) <= {0.5, 1.0}
    assert np.allclose(a.diagonal(), 1.0)  # every shape is its own neighbour
    assert (a.getnnz(axis=1) >= 5).all()


def _brute_force_knn(x, k):
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    return np.argsort(d2, axis=1, kind="stable")[:, :k], np.sqrt(np.maximum(d2, 0))


def test_exact_knn_matches_brute_force():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(300, 24)) * rng.uniform(0.1, 3.0, size=24)  # tie-free, unequal scales
    ref, _ = _brute_force_knn(x, 7)
    got = exact_knn(x, 7)
    assert got.shape == (300, 7)
    assert all(set(a) == set(b) for a, b in zip(got, ref, strict=True))


@pytest.mark.parametrize("cells, probes", [(1, 1), (20, 20), (20, 4), (300, 2)])
def test_ivf_knn_is_exact_when_it_probes_every_row_and_close_otherwise(cells, probes):
    """One cell, or probing every cell, is the exact search (the same neighbours as brute
    force); a partial probe misses few neighbours; a cell per row widens its probes until
    they hold k rows."""
    rng = np.random.default_rng(5)
    x = rng.normal(size=(300, 16))
    ref, d = _brute_force_knn(x, 6)
    got = ivf_knn(x, 6, num_cells=cells, num_probes=probes, seed=0)
    assert got.shape == (300, 6) and got.dtype == np.int64
    assert all(len(set(row)) == 6 for row in got)  # distinct neighbours
    recall = np.mean([len(set(a) & set(b)) / 6 for a, b in zip(got, ref, strict=True)])
    if cells == 1 or probes == cells:
        assert recall == 1.0
    else:  # most are the nearest, and the misses are nearly as near
        assert recall >= 0.5
        assert np.take_along_axis(d, got, 1).mean() <= 1.1 * np.sort(d, 1)[:, :6].mean()
    assert (got == np.arange(300)[:, None]).any(1).all()  # every row is its own neighbour


def test_ivf_knn_recall_on_clustered_bank():
    """Unit vectors around 8 centres (the geometry of a memory bank): the default cells and
    probes find >= 99 % of the true 10 nearest neighbours."""
    rng = np.random.default_rng(6)
    centres = rng.normal(size=(8, 32))
    x = centres[rng.integers(0, 8, 4000)] + 0.3 * rng.normal(size=(4000, 32))
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    got = ivf_knn(x, 10)
    ref = exact_knn(x, 10)
    recall = np.mean([len(set(a) & set(b)) / 10 for a, b in zip(got, ref, strict=True)])
    assert recall >= 0.99, recall


def test_ivf_knn_on_a_collapsed_bank_stays_chunked_and_valid():
    """Nearly identical rows (a collapsed memory bank) put most rows in a few cells; the
    search scores them in chunks of the working memory and still returns true neighbours."""
    rng = np.random.default_rng(7)
    x = np.ones((2000, 8)) + 1e-3 * rng.normal(size=(2000, 8))
    x[:20] += rng.normal(size=(20, 8))  # a few outliers
    got = ivf_knn(x, 5, working_memory_mb=0)  # one query row at a time
    whole = ivf_knn(x, 5)  # same sets as unchunked, up to float near-ties of the GEMMs
    assert np.mean([set(a) == set(b) for a, b in zip(got, whole, strict=True)]) >= 0.99
    assert all(len(set(row)) == 5 for row in got)
    ref, _ = _brute_force_knn(x, 5)
    recall = np.mean([len(set(a) & set(b)) / 5 for a, b in zip(got, ref, strict=True)])
    assert recall >= 0.9, recall


def test_ivf_knn_rejects_bad_sizes():
    x = np.random.default_rng(0).normal(size=(30, 4))
    for kwargs, name in [(dict(n_neighbors=0), "n_neighbors"), (dict(n_neighbors=31), "n_neighbors"),
                         (dict(n_neighbors=3, num_cells=31), "num_cells")]:
        with pytest.raises(ValueError, match=name):
            ivf_knn(x, **kwargs)


def test_knn_affinity_matches_scikit_learn_graph():
    """The exact graph is scikit-learn's kneighbors_graph, symmetrised; the inverted-file
    graph equals it on well-separated blobs; "auto" switches at IVF_MIN_SHAPES."""
    from sklearn.neighbors import kneighbors_graph

    x, _ = blobs()
    ref = kneighbors_graph(x, 6, include_self=True)
    ref = (0.5 * (ref + ref.T)).astype(np.float32)
    assert abs(knn_affinity(x, 6, "exact") - ref).max() == 0
    assert abs(knn_affinity(x, 6, "auto") - ref).max() == 0  # 60 < IVF_MIN_SHAPES: exact
    assert len(x) < IVF_MIN_SHAPES
    assert choose_neighbor_search(IVF_MIN_SHAPES - 1) == "exact"
    assert choose_neighbor_search(IVF_MIN_SHAPES) == "ivf"
    with pytest.raises(ValueError, match="neighbor_search"):
        knn_affinity(x, 6, "hnsw")


def test_spectral_knn_with_inverted_file_graph_recovers_clusters():
    x, y = blobs(n_per=200, dim=16, k=5, seed=2)
    labels = spectral_knn(x, 5, neighbor_search="ivf")
    assert adjusted_rand_score(y, labels) >= 0.95
    with pytest.raises(ValueError, match="neighbor_search"):
        spectral_knn(x, 5, neighbor_search="annoy")
