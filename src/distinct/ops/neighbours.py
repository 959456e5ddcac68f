"""Neighbour search: pairwise distances, k nearest neighbours (also truncated to a ball)
and ball queries, on the numpy path (one KD-tree over the batch) or the torch path
(chunked distance blocks)."""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import Tensor

from distinct.ops.backend import _check_points, _numpy_path
from distinct.ops.gather import gather_points

# Upper bound on the number of elements of one (B, chunk, N) distance block
# materialised by the neighbour searches (float32: 4 bytes per element).  Small
# blocks stay cache resident, which is faster on CPU than one big block.
_MAX_BLOCK_ELEMENTS = 1 << 19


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
