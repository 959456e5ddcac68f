"""Point-cloud operators: sampling, neighbourhoods, gathering and interpolation.

All functions are pure, batched and vectorised PyTorch (CPU or GPU), in the
spirit of PyTorch3D's ``ops``.  Conventions shared by every function:

* Point clouds are dense, batch-first tensors ``(B, N, 3)`` (channels last).
  There is no ragged batching: every cloud in a batch has ``N`` points.
* Indices are ``torch.long`` tensors of positions along the point dimension
  of the tensor they index (``0 <= idx < N``); they are never ``-1``: wherever
  a neighbourhood has fewer than the requested number of points the rule for
  *padding* is stated explicitly below, so any returned index can be used for
  gathering without a mask.
* Index-producing functions (:func:`farthest_point_sample`,
  :func:`ball_query`, :func:`knn`) run under :func:`torch.no_grad`; their
  outputs carry no autograd history.  :func:`gather_points` and
  :func:`three_nn_interpolate` are differentiable with respect to features.
* Squared Euclidean distances are computed coordinate-wise as
  ``sum_c (a_c - b_c) ** 2`` (not with the ``|a|^2 + |b|^2 - 2ab`` expansion),
  so they are exact up to one rounding per term, never negative, exactly zero
  for coincident points and independent of the order of the other points.

Two implementations of every neighbour search and of FPS, chosen by the device
of the input (``backend="auto"``, the default):

* CPU tensors use the *numpy* path: ``fpsample``'s exact FPS in Rust (QuickFPS,
  a KD-tree-bucketed FPS, where it honours the start; see
  :func:`farthest_point_sample`) and one ``scipy.spatial.cKDTree`` over the whole batch
  (clouds shifted apart so they cannot mix), queried with ``workers`` threads
  and, for ball queries, ``distance_upper_bound`` pruning.  No Python loop per
  point (FPS loops over the clouds of the batch only).
* CUDA (or any non-CPU) tensors use the *torch* path: batched, chunked
  distance blocks with ``topk``, and FPS as ``S`` vectorised iterations.

Both paths return the same indices up to the order of exactly equidistant
points (FPS: the choice among exactly tied farthest points).  Pass
``backend="torch"`` / ``"numpy"`` to force one, or change the default for a
block of code with :func:`use_backend`.  Distances returned by :func:`knn`
are always recomputed coordinate-wise from the indices (same values on both
paths).  Without ``fpsample`` installed, FPS falls back to the torch path.
"""

from __future__ import annotations

import contextlib
import functools
import math
from collections.abc import Iterator

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial import cKDTree
from torch import Tensor

try:  # optional at import time: FPS falls back to the torch path without it
    import fpsample
except ImportError:  # pragma: no cover - fpsample is a core dependency
    fpsample = None

__all__ = [
    "BACKENDS",
    "FPS_STARTS",
    "ball_query",
    "ball_query_from_knn",
    "farthest_point_sample",
    "gather_points",
    "knn",
    "knn_in_radius",
    "local_covariance",
    "square_distance",
    "three_nn_interpolate",
    "use_backend",
    "weighted_farthest_point_sample",
]

FPS_STARTS = ("farthest_from_centroid", "first", "random")

# Upper bound on the number of elements of one (B, chunk, N) distance block
# materialised by the neighbour searches (float32: 4 bytes per element).  Small
# blocks stay cache resident, which is faster on CPU than one big block.
_MAX_BLOCK_ELEMENTS = 1 << 19

BACKENDS = ("auto", "numpy", "torch")
_default_backend = "auto"

# QuickFPS bucket height (bucket size 2^h); h = 3 is the fastest for clouds of 1k-10k points.
_FPS_BUCKET_HEIGHT = 3


@contextlib.contextmanager
def use_backend(backend: str) -> Iterator[None]:
    """Make ``backend`` (one of :data:`BACKENDS`) the default of every op in this block.

    Example: ``with use_backend("torch"): model(x)`` runs a CPU model on the torch path.
    """
    global _default_backend
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    previous, _default_backend = _default_backend, backend
    try:
        yield
    finally:
        _default_backend = previous


def _numpy_path(x: Tensor, backend: str | None) -> bool:
    """True when the CPU (numpy / scipy / fpsample) implementation should run."""
    backend = _default_backend if backend is None else backend
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return x.device.type == "cpu"
    return backend == "numpy"


def _check_points(name: str, x: Tensor, dim: int | None = 3) -> None:
    if x.dim() != 3 or (dim is not None and x.shape[-1] != dim):
        want = f"(B, P, {dim})" if dim is not None else "(B, P, C)"
        raise ValueError(f"{name} must have shape {want}, got {tuple(x.shape)}")


def square_distance(a: Tensor, b: Tensor) -> Tensor:
    """Pairwise squared Euclidean distances.

    Args:
        a: ``(B, S, D)`` points.
        b: ``(B, N, D)`` points.

    Returns:
        ``(B, S, N)`` tensor with ``out[b, s, n] = ||a[b, s] - b[b, n]||^2``,
        accumulated coordinate by coordinate (exact for coincident points,
        never negative).  Memory: one ``(B, S, N)`` tensor plus one temporary.
    """
    if a.dim() != 3 or b.dim() != 3 or a.shape[0] != b.shape[0] or a.shape[2] != b.shape[2]:
        raise ValueError(f"incompatible shapes {tuple(a.shape)} and {tuple(b.shape)}")
    out = None
    for c in range(a.shape[2]):
        diff = a[:, :, None, c] - b[:, None, :, c]
        out = diff.square_() if out is None else out.addcmul_(diff, diff)
    if out is None:  # D == 0
        out = a.new_zeros(a.shape[0], a.shape[1], b.shape[1])
    return out


def _chunk_size(batch: int, num_ref: int, num_query: int) -> int:
    return max(1, min(num_query, _MAX_BLOCK_ELEMENTS // max(1, batch * num_ref)))


def _fps_first(pts: Tensor, start: str) -> Tensor:
    """(B,) index of the first FPS pick for each cloud."""
    bsz, n, _ = pts.shape
    if start == "farthest_from_centroid":
        centroid = pts.mean(dim=1, keepdim=True)
        return (pts - centroid).square().sum(-1).argmax(dim=1)
    if start == "first":
        return torch.zeros(bsz, dtype=torch.long, device=pts.device)
    return torch.randint(0, n, (bsz,), device=pts.device)


def _fps_torch(pts: Tensor, num_samples: int, first: Tensor) -> Tensor:
    """Exact FPS as ``S`` iterations vectorised over ``B x N`` (ties: lowest index)."""
    bsz, n, _ = pts.shape
    # Channels-first copy so that the per-iteration reduction over the 3
    # coordinates is vectorised along N; buffers are reused across iterations.
    pts_t = pts.transpose(1, 2).contiguous()  # (B, 3, N)
    out = torch.empty(bsz, num_samples, dtype=torch.long, device=pts.device)
    min_d2 = torch.full((bsz, n), float("inf"), dtype=pts.dtype, device=pts.device)
    d2 = torch.empty_like(min_d2)
    diff = torch.empty_like(pts_t)
    cur = first
    for i in range(num_samples):
        out[:, i] = cur
        if i + 1 == num_samples:
            break
        last = torch.gather(pts_t, 2, cur.view(bsz, 1, 1).expand(bsz, 3, 1))  # (B, 3, 1)
        torch.sub(pts_t, last, out=diff)
        diff.square_()
        torch.sum(diff, dim=1, out=d2)
        torch.minimum(min_d2, d2, out=min_d2)
        cur = min_d2.argmax(dim=1)
    return out


def weighted_farthest_point_sample(xyz: Tensor, weights: Tensor, num_samples: int,
                                   first: Tensor | None = None) -> Tensor:
    """Farthest point sampling with per-point weights: each new point maximises
    ``weights * distance to the selected set`` (``weights`` > 0).

    Constant weights give exact FPS; larger weights on some points let them be picked while
    closer to the selected set, so the samples cover the shape and concentrate where the
    weight is high (e.g. ``1 + s * d`` for distinctiveness ``d``). The sequence is nested:
    its first ``n`` points are the weighted-FPS sample of size ``n`` for every ``n``.

    Args:
        xyz: (B, N, 3) clouds.
        weights: (B, N) positive weights.
        num_samples: ``1 <= S <= N``.
        first: (B,) start indices (default: point 0).
    Returns:
        (B, S) long indices in selection order (ties: lowest index).
    """
    _check_points("xyz", xyz)
    bsz, n, _ = xyz.shape
    if weights.shape != (bsz, n) or not bool((weights > 0).all()):
        raise ValueError(f"weights must be positive and of shape {(bsz, n)}, got "
                         f"{tuple(weights.shape)}")
    if not 1 <= num_samples <= n:
        raise ValueError(f"num_samples must be in [1, {n}], got {num_samples}")
    first = torch.zeros(bsz, dtype=torch.long, device=xyz.device) if first is None else first
    w2 = weights.to(xyz.dtype).square()  # compare weighted squared distances
    with torch.no_grad():
        pts_t = xyz.transpose(1, 2).contiguous()
        out = torch.empty(bsz, num_samples, dtype=torch.long, device=xyz.device)
        min_d2 = torch.full((bsz, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
        d2, score, diff = torch.empty_like(min_d2), torch.empty_like(min_d2), torch.empty_like(pts_t)
        cur = first
        for i in range(num_samples):  # buffers reused: no allocation per iteration
            out[:, i] = cur
            if i + 1 == num_samples:
                break
            last = torch.gather(pts_t, 2, cur.view(bsz, 1, 1).expand(bsz, 3, 1))
            torch.sub(pts_t, last, out=diff)
            diff.square_()
            torch.sum(diff, dim=1, out=d2)
            torch.minimum(min_d2, d2, out=min_d2)
            cur = torch.mul(min_d2, w2, out=score).argmax(dim=1)
    return out


@functools.cache
def _quickfps_honours_start() -> bool:
    """Whether fpsample's QuickFPS starts where it is told.

    fpsample 1.0.2's bucket (QuickFPS) samplers map ``start_idx`` through their KD-tree
    order (fpsample issue #2): the sequence is exact FPS, but from another first point.
    Probed once on a tiny cloud so that a fixed release is used automatically.
    """
    pts = np.random.default_rng(0).random((64, 3)).astype(np.float32)
    return all(
        int(fpsample.bucket_fps_kdline_sampling(pts, 2, 3, start)[0]) == start
        for start in (0, 17, 63)
    )


def _fps_numpy(pts: Tensor, num_samples: int, first: Tensor, start: str) -> Tensor:
    """Exact FPS in Rust (fpsample), one call per cloud of the batch.

    QuickFPS (``bucket_fps_kdline_sampling``, bucket height 3) where its first point is
    the requested one or any uniform one (``start="random"``: the KD-tree order maps a
    uniform start to a uniform start); the plain exact sampler otherwise.
    """
    n = pts.shape[1]
    if num_samples == 1:
        return first.cpu().view(-1, 1).clone()
    cloud = pts.detach().to("cpu", torch.float32).numpy()
    first_np = first.cpu().numpy()
    height = max(1, min(_FPS_BUCKET_HEIGHT, int(math.log2(n))))
    if start == "random" or _quickfps_honours_start():
        def sample(c, f):
            return fpsample.bucket_fps_kdline_sampling(c, num_samples, height, f)
    else:
        def sample(c, f):
            return fpsample.fps_sampling(c, num_samples, f)
    out = np.empty((len(cloud), num_samples), dtype=np.int64)
    for b, c in enumerate(cloud):  # one Rust call per cloud (not per point)
        out[b] = sample(c, int(first_np[b]))
    return torch.from_numpy(out)


@torch.no_grad()
def farthest_point_sample(
    xyz: Tensor,
    num_samples: int,
    start: str = "farthest_from_centroid",
    backend: str | None = None,
) -> Tensor:
    """Iterative farthest point sampling (FPS).

    Picks ``num_samples`` points per cloud; each new point is the one whose
    squared distance to the already selected set is largest.

    Args:
        xyz: ``(B, N, 3)`` point clouds (any float dtype).
        num_samples: ``S`` with ``1 <= S <= N``; ``ValueError`` otherwise.
        start: how the first point is chosen:

            * ``"farthest_from_centroid"`` (default): the point farthest from
              the cloud's centroid.  Deterministic, and invariant to permuting
              the input points (the *sequence* of selected points is the same;
              the returned indices follow the permutation), provided there
              are no exact distance ties.
            * ``"first"``: point 0 (the classic CUDA-kernel convention).
            * ``"random"``: a uniformly random point per cloud, drawn with
              ``torch.randint`` (respects ``torch.manual_seed``).
        backend: ``None`` (the :func:`use_backend` default, ``"auto"``: by
            device), ``"numpy"`` (fpsample's QuickFPS, float32) or ``"torch"``.

    Returns:
        ``(B, S)`` ``long`` indices into the point dimension, in selection
        order, on ``xyz``'s device; no autograd history.  Indices are distinct
        as long as the cloud has at least ``S`` distinct points; with
        duplicates (fewer distinct positions than ``S``) the remaining picks
        are repeated positions, with no error.

    Both paths are *exact* FPS: from the same first point they pick the same
    sequence up to exactly tied distances (torch: lowest index wins), so the
    covering radius ``max_n min_s ||x_n - x_s||`` is the same (ratio 1.000 in
    ``benchmarks/bench_ops.py``).  The numpy path runs fpsample's Rust
    samplers: QuickFPS (``bucket_fps_kdline_sampling``, a KD-tree-bucketed
    exact FPS, 2-7x faster than the torch loop) for ``start="random"``, and the
    plain exact sampler for the deterministic starts, because fpsample 1.0's
    QuickFPS maps the start index through its KD-tree order (its issue #2):
    with ``start="random"`` the first point is then still uniform and
    reproducible under ``torch.manual_seed``, but not the same point as on
    the torch path.

    Complexity: torch, ``S`` iterations vectorised over ``B x N``; numpy,
    ``O(S N)`` (plain) or far less (QuickFPS) per cloud in Rust.
    """
    _check_points("xyz", xyz)
    _, n, _ = xyz.shape
    if not 1 <= num_samples <= n:
        raise ValueError(f"num_samples must be in [1, N={n}], got {num_samples}")
    if start not in FPS_STARTS:
        raise ValueError(f"start must be one of {FPS_STARTS}, got {start!r}")
    pts = xyz.float() if xyz.dtype in (torch.float16, torch.bfloat16) else xyz
    first = _fps_first(pts, start)
    if _numpy_path(xyz, backend) and fpsample is not None:
        return _fps_numpy(pts, num_samples, first, start).to(xyz.device)
    return _fps_torch(pts, num_samples, first)


def _knn_torch(query: Tensor, ref: Tensor, k: int) -> Tensor:
    """Indices of the k nearest (ascending), chunked distance blocks + topk."""
    bsz, s, _ = query.shape
    step = _chunk_size(bsz, ref.shape[1], s)
    idxs = []
    for lo in range(0, s, step):
        d2 = square_distance(query[:, lo : lo + step], ref)
        if k == 1:
            idxs.append(d2.argmin(dim=-1, keepdim=True))
        else:
            idxs.append(d2.topk(k, dim=-1, largest=False, sorted=True)[1])
    return idxs[0] if len(idxs) == 1 else torch.cat(idxs, dim=1)


def _knn_numpy(query: Tensor, ref: Tensor, k: int, radius: float | None) -> Tensor:
    """k nearest with one cKDTree over the batch; beyond ``radius``: index ``-1``.

    The clouds are shifted apart along x by more than any within-cloud distance, so a
    query's ``k <= N`` nearest all lie in its own cloud.  Slot 0 is always the nearest
    point overall (a second, unbounded query for the rows whose ball is empty).
    """
    bsz, s, _ = query.shape
    n = ref.shape[1]
    q = query.detach().to("cpu", torch.float64).numpy()
    r = ref.detach().to("cpu", torch.float64).numpy()
    lo = min(q.min(), r.min()) if q.size else 0.0
    span = max(q.max(), r.max()) - lo if q.size else 0.0
    pitch = 4.0 * span + 4.0 * (radius or 0.0) + 1.0
    shift = (np.arange(bsz, dtype=np.float64) * pitch)[:, None]
    r_flat = r.reshape(-1, 3).copy()
    q_flat = q.reshape(-1, 3).copy()
    r_flat[:, 0] += np.repeat(shift[:, 0], n)
    q_flat[:, 0] += np.repeat(shift[:, 0], s)
    tree = cKDTree(r_flat, leafsize=16, balanced_tree=False, compact_nodes=False)
    workers = max(1, torch.get_num_threads())
    if radius is None:
        _, idx = tree.query(q_flat, k=k, workers=workers)
    else:
        # distance_upper_bound is strict and in float64: widen it a little; the exact
        # float32 ``d2 <= r^2`` test is applied on the recomputed distances afterwards.
        bound = float(np.nextafter(radius * (1 + 1e-6), np.inf))
        _, idx = tree.query(q_flat, k=k, distance_upper_bound=bound, workers=workers)
        idx = np.asarray(idx).reshape(len(q_flat), k)
        empty = np.flatnonzero(idx[:, 0] == len(r_flat))
        if len(empty):
            idx[empty, 0] = tree.query(q_flat[empty], k=1, workers=workers)[1]
        idx = np.where(idx == len(r_flat), -1, idx)
    idx = np.asarray(idx, dtype=np.int64).reshape(bsz, s, k)
    local = idx - (np.arange(bsz, dtype=np.int64) * n)[:, None, None]
    return torch.from_numpy(np.where(idx < 0, -1, local))


def _sorted_dist2(
    query: Tensor, ref: Tensor, idx: Tensor, valid: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """Coordinate-wise squared distances to ``ref[idx]`` (``inf`` where not ``valid``),
    re-sorted ascending (stable) so both paths agree on values and order."""
    diff = gather_points(ref, idx) - query.unsqueeze(2)  # (B, S, K, 3)
    dist2 = diff.square_().sum(-1)
    if valid is not None:
        dist2 = dist2.masked_fill_(~valid, float("inf"))
    if dist2.shape[-1] > 1:
        dist2, order = dist2.sort(dim=-1, stable=True)
        idx = idx.gather(-1, order)
    return dist2, idx


def _check_knn_args(query: Tensor, ref: Tensor, k: int) -> None:
    _check_points("query", query)
    _check_points("ref", ref)
    if query.shape[0] != ref.shape[0]:
        raise ValueError("query and ref must have the same batch size")
    n = ref.shape[1]
    if not 1 <= k <= n:
        raise ValueError(f"k must be in [1, N={n}], got {k}")


@torch.no_grad()
def knn(query: Tensor, ref: Tensor, k: int, backend: str | None = None) -> tuple[Tensor, Tensor]:
    """k nearest neighbours of every query point among the reference points.

    Args:
        query: ``(B, S, 3)`` query points.
        ref: ``(B, N, 3)`` reference points.
        k: number of neighbours, ``1 <= k <= N`` (``ValueError`` otherwise).
        backend: ``None`` (default: by device), ``"numpy"`` (cKDTree) or ``"torch"``.

    Returns:
        ``(dist2, idx)``, both ``(B, S, k)``: squared distances in ascending
        order and the matching ``long`` indices into ``ref``'s point dimension.
        The order among exactly equidistant points is unspecified.  No
        autograd history (recompute distances from the indices if gradients
        w.r.t. positions are needed).

    Memory: torch path, chunks of queries so that at most ``~2^19`` distances
    are materialised at once (cache-sized blocks); numpy path, one KD-tree of
    the ``B x N`` reference points.
    """
    _check_knn_args(query, ref, k)
    if _numpy_path(query, backend):
        idx = _knn_numpy(query, ref, k, None).to(query.device)
    else:
        idx = _knn_torch(query, ref, k)
    return _sorted_dist2(query, ref, idx)


@torch.no_grad()
def knn_in_radius(
    query: Tensor, ref: Tensor, k: int, radius: float, backend: str | None = None
) -> tuple[Tensor, Tensor]:
    """The :func:`knn` result truncated to a ball: a cheaper input for :func:`ball_query_from_knn`.

    Args:
        query, ref, k, backend: as in :func:`knn`.
        radius: ``r > 0``.

    Returns:
        ``(dist2, idx)``, both ``(B, S, k)``.  Slot 0 is the nearest point
        overall with its true distance; the other slots hold the nearest
        points with ``dist2 <= r^2`` in ascending order, and every slot past
        them has ``dist2 = inf`` and repeats slot 0's index.  Hence
        ``ball_query_from_knn(dist2, idx, r', k')`` is exact for every
        ``r' <= r`` and ``k' <= k`` (several radii share one search) while the
        numpy path only visits the ball (KD-tree ``distance_upper_bound``).
    """
    _check_knn_args(query, ref, k)
    if radius <= 0:
        raise ValueError(f"radius must be positive, got {radius}")
    if _numpy_path(query, backend):
        idx = _knn_numpy(query, ref, k, float(radius)).to(query.device)
        valid = idx >= 0
        dist2, idx = _sorted_dist2(query, ref, torch.where(valid, idx, idx[..., :1]), valid)
    else:
        dist2, idx = _sorted_dist2(query, ref, _knn_torch(query, ref, k))
    inside = dist2 <= radius * radius
    inside[..., 0] = True
    dist2 = torch.where(inside, dist2, torch.full_like(dist2, float("inf")))
    return dist2, torch.where(inside, idx, idx[..., :1])


@torch.no_grad()
def ball_query_from_knn(dist2: Tensor, idx: Tensor, radius: float, k: int) -> Tensor:
    """Turn a sorted k-NN result into a ball-query result.

    Args:
        dist2, idx: ``(B, S, K)`` output of :func:`knn` (ascending distances)
            or of :func:`knn_in_radius` with a radius ``>= radius``.
        radius: ball radius ``r > 0``; a point is inside if ``dist2 <= r^2``.
        k: ``1 <= k``; if ``k > K`` the result is still ``(B, S, k)``, the
            extra slots are padding.

    Returns:
        ``(B, S, k)`` indices following the :func:`ball_query` padding rule.
        Exact when ``K >= k`` (or ``K`` is the total number of points), which
        allows several ball queries of different radii / sizes to share one
        k-NN search with ``K = max(k)``.
    """
    if dist2.shape != idx.shape or dist2.dim() != 3:
        raise ValueError("dist2 and idx must both be (B, S, K)")
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if radius <= 0:
        raise ValueError(f"radius must be positive, got {radius}")
    kk = min(k, idx.shape[-1])
    d2, out = dist2[..., :kk], idx[..., :kk]
    nearest = out[..., :1]
    out = torch.where(d2 <= radius * radius, out, nearest)
    if kk < k:
        out = torch.cat([out, nearest.expand(-1, -1, k - kk)], dim=-1)
    return out.contiguous()


@torch.no_grad()
def ball_query(
    xyz: Tensor, centers: Tensor, radius: float, k: int, backend: str | None = None
) -> Tensor:
    """Up to ``k`` nearest points within ``radius`` of each center.

    Args:
        xyz: ``(B, N, 3)`` points to search.
        centers: ``(B, S, 3)`` query centers (need not belong to ``xyz``).
        radius: ``r > 0``; point ``n`` is inside the ball of center ``s`` iff
            ``||xyz[n] - centers[s]||^2 <= r^2``.
        k: number of neighbours returned per center, ``k >= 1`` (``k`` may
            exceed ``N``; the extra slots are padding).
        backend: ``None`` (default: by device), ``"numpy"`` or ``"torch"``.

    Returns:
        ``(B, S, k)`` ``long`` indices into ``xyz``'s point dimension, no
        autograd history:

        * slots ``0 .. m-1`` hold the ``m = min(k, #inside)`` nearest inside
          points, in ascending distance (equidistant points in unspecified
          order);
        * padding: if ``m < k`` the remaining slots repeat slot 0, the nearest
          point;
        * empty ball (``#inside == 0``): every slot holds the nearest point
          overall, so an isolated center still gets a valid neighbour.

        Hence every entry is a valid index and ``out[..., 0]`` is always the
        nearest point.

    Implementation: :func:`knn_in_radius` (torch: one chunked ``topk``, not a
    full sort; numpy: a KD-tree query pruned at ``radius``), then
    :func:`ball_query_from_knn`.
    """
    _check_points("xyz", xyz)
    _check_points("centers", centers)
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    dist2, idx = knn_in_radius(centers, xyz, min(k, xyz.shape[1]), radius, backend)
    return ball_query_from_knn(dist2, idx, radius, k)


def local_covariance(xyz: Tensor, idx: Tensor) -> Tensor:
    """Covariance of each neighbourhood's coordinates, flattened to 9 values.

    The PointCNN input feature of the authors' code (``tf_util.tf_cov``):
    for the ``K`` points ``q_1..q_K`` gathered by ``idx`` (padding repeats
    included, as in the code) with mean ``m``,
    ``C = sum_k (q_k - m)(q_k - m)^T / (K - 1)``, row-major ``C.reshape(9)``.

    Args:
        xyz: ``(B, N, 3)`` points.
        idx: ``(B, S, K)`` ``long`` neighbour indices into ``xyz`` (e.g. from
            :func:`ball_query`), ``K >= 1``.

    Returns:
        ``(B, S, 9)``; all zeros for ``K == 1`` (no spread to measure) and for
        neighbourhoods of coincident points.  Differentiable w.r.t. ``xyz``.
    """
    _check_points("xyz", xyz)
    if idx.dim() != 3 or idx.shape[0] != xyz.shape[0] or idx.shape[-1] < 1:
        raise ValueError(f"idx must be (B={xyz.shape[0]}, S, K>=1), got {tuple(idx.shape)}")
    k = idx.shape[-1]
    nbrs = gather_points(xyz, idx)  # (B, S, K, 3)
    centered = nbrs - nbrs.mean(dim=2, keepdim=True)
    cov = centered.transpose(2, 3) @ centered  # (B, S, 3, 3)
    return (cov / max(k - 1, 1)).reshape(*idx.shape[:2], 9)


def gather_points(x: Tensor, idx: Tensor) -> Tensor:
    """Batched gather along the point dimension.

    Args:
        x: ``(B, N, C)`` per-point values.
        idx: ``(B, *)`` ``long`` indices in ``[0, N)`` (any trailing shape,
            e.g. ``(B, S)`` or ``(B, S, K)``).  Not range-checked beyond what
            ``index_select`` does.

    Returns:
        ``(B, *, C)`` with ``out[b, i..., :] = x[b, idx[b, i...], :]``.
        Differentiable w.r.t. ``x`` (backward is an ``index_add``).
    """
    if x.dim() != 3:
        raise ValueError(f"x must be (B, N, C), got {tuple(x.shape)}")
    if idx.shape[0] != x.shape[0]:
        raise ValueError("x and idx must have the same batch size")
    bsz, n, c = x.shape
    offset = torch.arange(bsz, device=idx.device, dtype=idx.dtype) * n
    flat = (idx.reshape(bsz, -1) + offset[:, None]).reshape(-1)
    out = x.reshape(bsz * n, c).index_select(0, flat)
    return out.view(*idx.shape, c)


def three_nn_interpolate(coarse_xyz: Tensor, coarse_feats: Tensor, fine_xyz: Tensor) -> Tensor:
    """Inverse-distance interpolation from the 3 nearest coarse points.

    For each fine point, with ``d_j`` the *squared* Euclidean distance to its
    ``j``-th nearest coarse point (i.e. inverse-distance weighting with power
    2, as in PointNet++):

    ``w_j = 1 / (d_j + 1e-8)``, ``out = sum_j w_j f_j / sum_j w_j``.

    Args:
        coarse_xyz: ``(B, S, 3)`` positions carrying features.
        coarse_feats: ``(B, S, C)`` features to interpolate.
        fine_xyz: ``(B, N, 3)`` positions to interpolate at.

    Returns:
        ``(B, N, C)``.  If ``S < 3`` the ``S`` available neighbours are used
        (``S == 1`` broadcasts the single feature).  A fine point coinciding
        with a coarse point receives (almost exactly) that point's feature.
        Differentiable w.r.t. ``coarse_feats``; neighbours and weights are
        computed without autograd (no gradient w.r.t. positions).
    """
    _check_points("coarse_xyz", coarse_xyz)
    _check_points("fine_xyz", fine_xyz)
    _check_points("coarse_feats", coarse_feats, dim=None)
    if coarse_feats.shape[:2] != coarse_xyz.shape[:2]:
        raise ValueError("coarse_feats must be (B, S, C) matching coarse_xyz")
    bsz, s, c = coarse_feats.shape
    n = fine_xyz.shape[1]
    if s == 1:
        return coarse_feats.expand(bsz, n, c).contiguous()
    with torch.no_grad():
        d2, idx = knn(fine_xyz, coarse_xyz, min(3, s))
        w = 1.0 / (d2 + 1e-8)
        w = (w / w.sum(dim=-1, keepdim=True)).to(coarse_feats.dtype)
    # Weighted sum of the gathered rows in one fused kernel (and a fast
    # index-add backward): embedding_bag over the flattened batch.
    offset = torch.arange(bsz, device=idx.device, dtype=idx.dtype) * s
    flat = (idx + offset[:, None, None]).reshape(bsz * n, -1)
    out = F.embedding_bag(
        flat,
        coarse_feats.reshape(bsz * s, c),
        per_sample_weights=w.reshape(bsz * n, -1),
        mode="sum",
    )
    return out.view(bsz, n, c)
