"""Point ops: distinct's CPU path (fpsample / cKDTree) and torch path vs naive references.

    flock /tmp/distinct-cpu.lock python benchmarks/bench_ops.py [--quick] [--repeats 5]

Rows (one JSON line each, ``ms`` per call of the whole batch):

* ``fps``: ``farthest_point_sample`` on the numpy path (exact QuickFPS / exact Rust FPS)
  and the torch path vs the python-loop FPS of ``naive_reference.py``; ``covering_ratio``
  is the covering radius (max over points of the distance to the nearest sample) of the
  timed implementation over that of the exact torch FPS from the same start.
* ``ball_query``: numpy path (KD-tree pruned at the radius) and torch path (chunked topk)
  vs the sort-based ball query.
* ``knn`` and ``three_nn_interpolate`` (k = 3) on both paths vs a full sort.
"""

from __future__ import annotations

import argparse

import torch
from _common import emit, machine, median_time, unit_clouds
from naive_reference import python_loop_fps, sort_ball_query, sort_three_nn

from distinct import ops


def covering_radius(xyz: torch.Tensor, idx: torch.Tensor) -> float:
    sel = ops.gather_points(xyz, idx)
    return float(torch.cdist(xyz.double(), sel.double()).amin(-1).amax(-1).mean())


def bench_fps(batch: int, points: int, samples: int, repeats: int) -> None:
    x = unit_clouds(batch, points)
    naive_ms = median_time(lambda: python_loop_fps(x, samples), max(1, repeats // 2)) * 1e3
    exact = ops.farthest_point_sample(x, samples, start="first", backend="torch")
    exact_cover = covering_radius(x, exact)
    naive_cover = covering_radius(x, python_loop_fps(x, samples))
    for start in ("first", "random"):
        for backend in ("numpy", "torch"):
            ms = median_time(lambda b=backend, s=start: ops.farthest_point_sample(
                x, samples, start=s, backend=b), repeats) * 1e3
            idx = ops.farthest_point_sample(x, samples, start=start, backend=backend)
            emit(bench="fps", backend=backend, start=start, batch=batch, points=points,
                 samples=samples, ms=ms, naive_ms=naive_ms, speedup=naive_ms / ms,
                 covering_ratio=covering_radius(x, idx) / exact_cover)
    emit(bench="fps", backend="naive_python_loop", batch=batch, points=points, samples=samples,
         ms=naive_ms, covering_ratio=naive_cover / exact_cover)


def bench_ball_query(batch: int, points: int, queries: int, radius: float, k: int,
                     repeats: int) -> None:
    x = unit_clouds(batch, points)
    centers = ops.gather_points(x, ops.farthest_point_sample(x, queries))
    naive_ms = median_time(lambda: sort_ball_query(radius, k, x, centers),
                           max(1, repeats // 2)) * 1e3
    for backend in ("numpy", "torch"):
        ms = median_time(lambda b=backend: ops.ball_query(x, centers, radius, k, backend=b),
                         repeats) * 1e3
        emit(bench="ball_query", backend=backend, batch=batch, points=points, queries=queries,
             radius=radius, k=k, ms=ms, naive_ms=naive_ms, speedup=naive_ms / ms)


def bench_knn(batch: int, points: int, queries: int, k: int, repeats: int) -> None:
    x = unit_clouds(batch, points)
    q = unit_clouds(batch, queries, seed=1)
    feats = torch.randn(batch, points, 64)

    def naive_interp() -> torch.Tensor:
        d, i = sort_three_nn(q, x)
        w = 1.0 / (d + 1e-8)
        return (ops.gather_points(feats, i) * (w / w.sum(-1, keepdim=True))[..., None]).sum(2)

    def naive_knn() -> torch.Tensor:
        return torch.cdist(q, x).sort(dim=-1)[1][..., :k]

    naive_knn_ms = median_time(naive_knn, max(1, repeats // 2)) * 1e3
    naive_interp_ms = median_time(naive_interp, max(1, repeats // 2)) * 1e3
    for backend in ("numpy", "torch"):
        ms = median_time(lambda b=backend: ops.knn(q, x, k, backend=b), repeats) * 1e3
        emit(bench="knn", backend=backend, batch=batch, points=points, queries=queries, k=k,
             ms=ms, naive_ms=naive_knn_ms, speedup=naive_knn_ms / ms)
        with ops.use_backend(backend):
            ms = median_time(lambda: ops.three_nn_interpolate(x, feats, q), repeats) * 1e3
        emit(bench="three_nn_interpolate", backend=backend, batch=batch, coarse=points,
             fine=queries, channels=64, ms=ms, naive_ms=naive_interp_ms,
             speedup=naive_interp_ms / ms)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    machine("ops")
    if args.quick:
        bench_fps(2, 256, 64, 1)
        bench_ball_query(2, 256, 64, 0.2, 16, 1)
        bench_knn(2, 64, 256, 3, 1)
        return
    r = args.repeats
    bench_fps(16, 2048, 1024, r)  # the reference workload
    bench_fps(48, 1024, 256, r)  # SA1 of the default step (16 triplets)
    for radius, k in [(0.1, 16), (0.2, 32)]:
        bench_ball_query(16, 2048, 2048, radius, k, r)
    bench_ball_query(48, 1024, 256, 0.15, 16, r)  # SA1 of the default pointnet2_local
    bench_knn(16, 512, 2048, 3, r)  # last FP level at 2,048 points
    bench_knn(48, 256, 1024, 3, r)
    bench_knn(16, 1024, 1024, 64, r)  # the 64-neighbour smoothing of d (scoring smooth_k)


if __name__ == "__main__":
    main()
