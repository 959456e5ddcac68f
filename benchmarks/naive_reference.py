"""Naive reference implementations the benchmarks compare against (never used by distinct).

They follow the common pure-PyTorch PointNet++ port style: a Python loop over the samples
for FPS with masked updates, ball query by a full sort of a ``(B, S, N)`` index tensor,
3-NN by a full sort of the distances, ``|a|^2 + |b|^2 - 2ab`` distances, channels-first
``Conv2d`` / ``Conv1d`` layers on ``(B, C, K, S)`` tensors, and every op inside the
autograd graph of the forward.  Same layer widths as distinct's PointNet++ configs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn


def square_distance(src: Tensor, dst: Tensor) -> Tensor:
    """(B, N, M) squared distances via the expansion (the common port)."""
    dist = -2 * torch.matmul(src, dst.permute(0, 2, 1))
    dist += torch.sum(src**2, -1).view(*src.shape[:2], 1)
    dist += torch.sum(dst**2, -1).view(dst.shape[0], 1, dst.shape[1])
    return dist


def index_points(points: Tensor, idx: Tensor) -> Tensor:
    """points (B, N, C), idx (B, ...) -> (B, ..., C) by advanced indexing."""
    b = points.shape[0]
    view = [b] + [1] * (idx.dim() - 1)
    batch = torch.arange(b, device=points.device).view(view).expand_as(idx)
    return points[batch, idx, :]


def python_loop_fps(xyz: Tensor, npoint: int) -> Tensor:
    """FPS as a Python loop over the samples with masked updates; starts at point 0."""
    b, n, _ = xyz.shape
    centroids = torch.zeros(b, npoint, dtype=torch.long, device=xyz.device)
    distance = torch.ones(b, n, device=xyz.device) * 1e10
    farthest = torch.zeros(b, dtype=torch.long, device=xyz.device)
    batch = torch.arange(b, device=xyz.device)
    for i in range(npoint):
        centroids[:, i] = farthest
        centroid = xyz[batch, farthest, :].view(b, 1, 3)
        dist = torch.sum((xyz - centroid) ** 2, -1)
        mask = dist < distance
        distance[mask] = dist[mask]
        farthest = torch.max(distance, -1)[1]
    return centroids


def sort_ball_query(radius: float, nsample: int, xyz: Tensor, new_xyz: Tensor) -> Tensor:
    """Ball query by sorting a (B, S, N) index tensor (first ``nsample`` in index order)."""
    b, n, _ = xyz.shape
    s = new_xyz.shape[1]
    group_idx = torch.arange(n, dtype=torch.long, device=xyz.device).view(1, 1, n).repeat(b, s, 1)
    sqrdists = square_distance(new_xyz, xyz)
    group_idx[sqrdists > radius**2] = n
    group_idx = group_idx.sort(dim=-1)[0][:, :, :nsample]
    group_first = group_idx[:, :, 0].view(b, s, 1).repeat(1, 1, min(nsample, n))
    mask = group_idx == n
    group_idx[mask] = group_first[mask]
    group_idx[group_idx == n] = 0  # empty ball: any valid index
    return group_idx


def sort_three_nn(xyz1: Tensor, xyz2: Tensor) -> tuple[Tensor, Tensor]:
    """3 nearest of xyz2 for every xyz1 point by a full sort of the distances."""
    dists = square_distance(xyz1, xyz2)
    dists, idx = dists.sort(dim=-1)
    return dists[:, :, :3], idx[:, :, :3]


class _ConvMLP(nn.Module):
    def __init__(self, conv: type, bn: type, in_ch: int, widths: Sequence[int]) -> None:
        super().__init__()
        self.convs = nn.ModuleList()
        self.bns = nn.ModuleList()
        for w in widths:
            self.convs.append(conv(in_ch, w, 1))
            self.bns.append(bn(w))
            in_ch = w

    def forward(self, x: Tensor) -> Tensor:
        for conv, bn in zip(self.convs, self.bns, strict=True):
            x = F.relu(bn(conv(x)))
        return x


class NaiveSetAbstraction(nn.Module):
    def __init__(self, ratio: float, radius: float, nsample: int, in_ch: int,
                 mlp: Sequence[int], group_all: bool = False) -> None:
        super().__init__()
        self.ratio, self.radius, self.nsample, self.group_all = ratio, radius, nsample, group_all
        self.mlp = _ConvMLP(nn.Conv2d, nn.BatchNorm2d, in_ch + 3, mlp)

    def forward(self, xyz: Tensor, points: Tensor | None, n_input: int):
        if self.group_all:
            grouped = xyz.unsqueeze(1)  # (B, 1, N, 3)
            if points is not None:
                grouped = torch.cat([grouped, points.unsqueeze(1)], dim=-1)
            new_xyz = xyz.mean(1, keepdim=True)
        else:
            s = max(1, min(xyz.shape[1], int(round(self.ratio * n_input))))
            new_xyz = index_points(xyz, python_loop_fps(xyz, s))
            idx = sort_ball_query(self.radius, self.nsample, xyz, new_xyz)
            grouped = index_points(xyz, idx) - new_xyz.unsqueeze(2)  # (B, S, K, 3)
            if points is not None:
                grouped = torch.cat([grouped, index_points(points, idx)], dim=-1)
        x = self.mlp(grouped.permute(0, 3, 2, 1))  # (B, C, K, S)
        return new_xyz, torch.max(x, 2)[0].permute(0, 2, 1)  # (B, S, C)


class NaiveFeaturePropagation(nn.Module):
    def __init__(self, in_ch: int, mlp: Sequence[int]) -> None:
        super().__init__()
        self.mlp = _ConvMLP(nn.Conv1d, nn.BatchNorm1d, in_ch, mlp)

    def forward(self, xyz1: Tensor, xyz2: Tensor, points1: Tensor | None, points2: Tensor):
        n = xyz1.shape[1]
        if points2.shape[1] == 1:
            interp = points2.repeat(1, n, 1)
        else:
            dists, idx = sort_three_nn(xyz1, xyz2)
            recip = 1.0 / (dists + 1e-8)
            weight = recip / recip.sum(dim=2, keepdim=True)
            interp = torch.sum(index_points(points2, idx) * weight.unsqueeze(-1), dim=2)
        x = interp if points1 is None else torch.cat([points1, interp], dim=-1)
        return self.mlp(x.permute(0, 2, 1)).permute(0, 2, 1)


class NaivePointNet2SSG(nn.Module):
    """The common port of PointNet++ SSG segmentation, at distinct's config widths."""

    def __init__(self, out_channels: int, sample_ratios: Sequence[float],
                 radii: Sequence[float], num_neighbors: Sequence[int],
                 mlps: Sequence[Sequence[int]], global_mlp: Sequence[int],
                 fp_mlps: Sequence[Sequence[int]], **_: object) -> None:
        super().__init__()
        self.sa = nn.ModuleList()
        chans, in_ch = [3], 0
        for ratio, r, k, m in zip(sample_ratios, radii, num_neighbors, mlps, strict=True):
            self.sa.append(NaiveSetAbstraction(ratio, r, k, in_ch, m))
            in_ch = m[-1]
            chans.append(in_ch)
        self.global_sa = NaiveSetAbstraction(1, 0, 0, in_ch, global_mlp, group_all=True) \
            if len(global_mlp) else None
        coarse = global_mlp[-1] if len(global_mlp) else in_ch
        first = len(self.sa) if self.global_sa is not None else len(self.sa) - 1
        self.fp = nn.ModuleList()
        for i, m in enumerate(fp_mlps):
            self.fp.append(NaiveFeaturePropagation(coarse + chans[first - i], m))
            coarse = m[-1]
        self.head = _ConvMLP(nn.Conv1d, nn.BatchNorm1d, coarse, [out_channels])

    def forward(self, xyz: Tensor) -> Tensor:
        n = xyz.shape[1]
        xyzs, feats = [xyz], [None]
        for sa in self.sa:
            new_xyz, new_feats = sa(xyzs[-1], feats[-1], n)
            xyzs.append(new_xyz)
            feats.append(new_feats)
        if self.global_sa is not None:
            cur_xyz, cur = self.global_sa(xyzs[-1], feats[-1], n)
            first = len(self.sa)
        else:
            cur_xyz, cur, first = xyzs[-1], feats[-1], len(self.sa) - 1
        for i, fp in enumerate(self.fp):
            level = first - i
            skip = feats[level] if level > 0 else xyz
            cur = fp(xyzs[level], cur_xyz, skip, cur)
            cur_xyz = xyzs[level]
        return self.head(cur.permute(0, 2, 1)).permute(0, 2, 1)


def dense_rbf_spectral(bank: np.ndarray, num_clusters: int, seed: int = 0) -> np.ndarray:
    """The authors' re-clustering: SpectralClustering(gamma=1) on the dense RBF affinity."""
    from sklearn.cluster import SpectralClustering

    return SpectralClustering(n_clusters=num_clusters, affinity="rbf", gamma=1.0,
                              random_state=seed).fit_predict(bank)
