"""Inverse-distance interpolation of features from the 3 nearest coarse points."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from distinct.ops.backend import _check_points
from distinct.ops.neighbours import knn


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
