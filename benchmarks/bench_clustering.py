"""Re-clustering time and peak memory by bank size, against the authors' dense RBF form.

    flock /tmp/distinct-cpu.lock python benchmarks/bench_clustering.py [--quick]
        [--sizes 1000 9843 10000 50000 100000] [--dim 128] [--clusters 40]

Every (method, N) runs in a fresh subprocess on the same synthetic bank (N unit vectors
around C random unit centres, the geometry of a memory bank of g); the row reports wall
``seconds`` of the clustering call, ``peak_mb`` = peak RSS above the RSS just before the
call (``/proc/self/clear_refs`` resets the high-water mark), the adjusted Rand index
against the generating clusters, and for distinct's methods the ratio to the dense RBF
spectral clustering (``naive_reference.dense_rbf_spectral``) where that one is run (its
dense N x N affinity is skipped above ``--naive-max``; ``naive_estimate_mb`` then gives
the memory of one dense float64 copy). ``spectral_knn`` is the default (its graph from the
inverted-file search from ``IVF_MIN_SHAPES`` shapes, with ``knn_recall``: the fraction of
the true 10 nearest neighbours it finds, over 1,000 sampled rows, measured untimed);
``spectral_knn_exact`` builds the same graph by exact brute force, for comparison.
"""

from __future__ import annotations

import argparse
import functools
import json
import subprocess
import sys
import time
from pathlib import Path

import _common  # noqa: F401  (puts src/ on sys.path)
from _common import emit, machine

METHODS = ("spectral_knn", "spectral_knn_exact", "kmeans", "dense_rbf")


def make_bank(num_shapes: int, dim: int, num_clusters: int, seed: int = 0):
    import numpy as np

    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(num_clusters, dim))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    labels = rng.integers(0, num_clusters, num_shapes)
    x = centres[labels] + 0.6 * rng.normal(size=(num_shapes, dim)) / np.sqrt(dim)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x.astype(np.float32), labels


def _status_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"{field} not in /proc/self/status")


def knn_recall(bank, approx, queries: int = 1000, seed: int = 1) -> float:
    """Mean fraction of the true k nearest neighbours (brute force) that ``approx`` holds,
    over ``queries`` random rows."""
    import numpy as np

    k = approx.shape[1]
    q = np.random.default_rng(seed).choice(len(bank), min(queries, len(bank)), replace=False)
    d2 = (bank ** 2).sum(1)[None, :] - 2 * bank[q] @ bank.T
    true = np.argpartition(d2, k - 1, axis=1)[:, :k]
    return float(np.mean([len(set(a) & set(b)) / k for a, b in zip(approx[q], true, strict=True)]))


def worker(method: str, num_shapes: int, dim: int, num_clusters: int) -> None:
    from sklearn.metrics import adjusted_rand_score

    from distinct import clustering

    bank, truth = make_bank(num_shapes, dim, num_clusters)
    if method == "dense_rbf":
        from naive_reference import dense_rbf_spectral as fn
    elif method == "spectral_knn_exact":
        fn = functools.partial(clustering.spectral_knn, neighbor_search="exact")
    else:
        fn = getattr(clustering, method)
    extra = {}
    if method.startswith("spectral_knn"):
        extra["eigen_solver"] = clustering.choose_eigen_solver(num_shapes, num_clusters)
        extra["neighbor_search"] = ("exact" if method == "spectral_knn_exact"
                                    else clustering.choose_neighbor_search(num_shapes))
        if extra["neighbor_search"] == "ivf":  # untimed: recall of the true 10 nearest
            extra["knn_recall"] = knn_recall(bank, clustering.ivf_knn(bank, 10))
    try:
        Path("/proc/self/clear_refs").write_text("5")  # reset the peak-RSS mark
    except OSError:
        pass
    base_kb = _status_kb("VmRSS")
    t0 = time.perf_counter()
    labels = fn(bank, num_clusters, seed=0)
    seconds = time.perf_counter() - t0
    peak_kb = _status_kb("VmHWM")
    print(json.dumps(dict(seconds=seconds, peak_mb=(peak_kb - base_kb) / 1024,
                          ari=float(adjusted_rand_score(truth, labels)), **extra)))


def run_one(method: str, num_shapes: int, dim: int, num_clusters: int) -> dict:
    cmd = [sys.executable, __file__, "--worker", method, str(num_shapes), str(dim),
           str(num_clusters)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test")
    parser.add_argument("--sizes", type=int, nargs="+",
                        default=[1000, 9843, 10000, 50000, 100000])
    parser.add_argument("--dim", type=int, default=128)
    parser.add_argument("--clusters", type=int, default=40)
    parser.add_argument("--naive-max", type=int, default=10000,
                        help="largest N for the dense RBF reference")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--worker", nargs=4, metavar=("METHOD", "N", "DIM", "C"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        m, n, d, c = args.worker
        worker(m, int(n), int(d), int(c))
        return
    if args.quick:
        args.sizes, args.dim, args.clusters = [300], 16, 5
    machine("clustering")
    for n in args.sizes:
        naive = None
        if "dense_rbf" in args.methods:
            if n <= args.naive_max:
                naive = run_one("dense_rbf", n, args.dim, args.clusters)
                emit(bench="clustering", method="dense_rbf", n=n, dim=args.dim,
                     clusters=args.clusters, **naive)
            else:
                emit(bench="clustering", method="dense_rbf", n=n, dim=args.dim,
                     clusters=args.clusters, skipped="dense N x N affinity",
                     naive_estimate_mb=8 * n * n / 2**20)
        for method in args.methods:
            if method == "dense_rbf":
                continue
            row = run_one(method, n, args.dim, args.clusters)
            if naive is not None:
                row.update(speedup=naive["seconds"] / row["seconds"],
                           memory_ratio=naive["peak_mb"] / max(row["peak_mb"], 1e-3))
            emit(bench="clustering", method=method, n=n, dim=args.dim,
                 clusters=args.clusters, **row)


if __name__ == "__main__":
    main()
