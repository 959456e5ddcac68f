"""Gathering per-point values by index, and the covariance of gathered neighbourhoods."""

from __future__ import annotations

import torch
from torch import Tensor

from distinct.ops.backend import _check_points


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
