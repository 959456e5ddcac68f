"""PointNet++ segmentation backbones (single- and multi-scale grouping).

Architecture (Qi et al. 2017), channels-last "Linear layout" throughout:

* ``L`` set-abstraction (SA) levels.  Level ``i`` keeps
  ``S_i = max(1, round(sample_ratios[i] * N))`` points of the previous level
  (farthest point sampling, fixed start so inference is deterministic and
  permutation invariant), groups up to ``k`` neighbours within radius ``r``
  around each (:func:`distinct.ops.ball_query` rule: nearest first, padded
  with the nearest one, nearest point overall if the ball is empty), runs a
  shared MLP on ``concat(neighbour_xyz - center_xyz [/ r], neighbour_feats)``
  and max-pools over the neighbours.  MSG runs several (r, k, MLP) scales
  and concatenates them.
* A global level (group_all): MLP on ``concat(xyz, feats)`` of all level-``L``
  points, max-pooled to one feature per cloud.
* ``L + 1`` feature-propagation (FP) levels back to the input points:
  3-NN inverse-distance interpolation of the coarser features (broadcast
  from the global level), concat with the skip features of the finer level
  (the input xyz at level 0), shared MLP.
* A final per-point :class:`~distinct.models.layers.PointHead`.

Efficiency (same function and parameters as the textbook layers):

* the first Linear of an SA MLP acts on ``concat(rel_xyz, f_j)``; the feature
  part ``W_f f_j`` is computed once per point and gathered, the ``W_p rel_xyz``
  part added in place, so the ``(B, S, K, 3 + C)`` grouped input is never
  materialised;
* FP projects the coarse features with the first Linear *before* the 3-NN
  interpolation (interpolation is linear, so they commute) and adds the skip
  projection, so the concat is never materialised either;
* the last layer of every pooled MLP fuses Linear + BatchNorm + ReLU + max-pool
  (:func:`~distinct.models.fused.linear_bn_relu_max`): only the arg-max
  neighbour per channel is kept, the ``(B, S, K, C)`` pre-activation is neither saved for
  backward nor its gradient written (:func:`~distinct.models.fused.bn_relu_max`
  when that layer is the MLP's first, or under autocast).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from distinct.models.layers import PointHead, SharedMLP
from distinct.ops import (
    FPS_STARTS,
    ball_query_from_knn,
    farthest_point_sample,
    gather_points,
    knn_in_radius,
    three_nn_interpolate,
)

__all__ = [
    "FeaturePropagation",
    "GlobalSetAbstraction",
    "PointNet2MSGBackbone",
    "PointNet2SSGBackbone",
    "SetAbstraction",
]


def num_samples_for(ratio: float, num_input: int, num_prev: int) -> int:
    """Points kept by an SA level: ``round(ratio * N)`` clamped to ``[1, num_prev]``."""
    return max(1, min(num_prev, int(round(ratio * num_input))))


class SetAbstraction(nn.Module):
    """Multi-scale set abstraction (one scale = SSG).

    ``forward(xyz (B, P, 3), feats (B, P, C) | None, num_input: int)`` returns
    ``(new_xyz (B, S, 3), new_feats (B, S, sum of the scales' last widths))``.
    """

    def __init__(
        self,
        in_channels: int,
        sample_ratio: float,
        radii: Sequence[float],
        num_neighbors: Sequence[int],
        mlps: Sequence[Sequence[int]],
        normalize_xyz: bool = False,
        bn_momentum: float = 0.1,
        fps_start: str = "farthest_from_centroid",
    ) -> None:
        super().__init__()
        radii = [float(r) for r in radii]
        ks = [int(k) for k in num_neighbors]
        if not (len(radii) == len(ks) == len(mlps)) or not radii:
            raise ValueError("radii, num_neighbors and mlps must have the same non-zero length")
        if any(r <= 0 for r in radii) or any(k <= 0 for k in ks):
            raise ValueError("radii and num_neighbors must be positive")
        if not 0 < float(sample_ratio) <= 1:
            raise ValueError(f"sample_ratio must be in (0, 1], got {sample_ratio}")
        if fps_start not in FPS_STARTS:
            raise ValueError(f"fps_start must be one of {FPS_STARTS}, got {fps_start!r}")
        self.in_channels = int(in_channels)
        self.sample_ratio = float(sample_ratio)
        self.radii = radii
        self.num_neighbors = ks
        self.normalize_xyz = bool(normalize_xyz)
        self.fps_start = fps_start
        self.mlps = nn.ModuleList(SharedMLP([3, self.in_channels], m, bn_momentum) for m in mlps)
        self.out_channels = sum(m.out_channels for m in self.mlps)

    def forward(
        self, xyz: Tensor, feats: Tensor | None, num_input: int | None = None
    ) -> tuple[Tensor, Tensor]:
        num_prev = xyz.shape[1]
        s = num_samples_for(self.sample_ratio, num_input or num_prev, num_prev)
        with torch.no_grad():
            centers_idx = farthest_point_sample(xyz, s, start=self.fps_start)
            new_xyz = gather_points(xyz, centers_idx)
            # one search pruned at the largest radius serves every scale of the level
            d2, nn_idx = knn_in_radius(
                new_xyz, xyz, min(max(self.num_neighbors), num_prev), max(self.radii)
            )
        bsz, _, c_in = feats.shape if feats is not None else (*xyz.shape[:2], 0)
        offset = torch.arange(bsz, device=xyz.device) * num_prev
        outs = []
        for r, k, mlp in zip(self.radii, self.num_neighbors, self.mlps, strict=True):
            with torch.no_grad():
                idx = ball_query_from_knn(d2, nn_idx, r, k)  # (B, S, k)
                flat_idx = (idx + offset[:, None, None]).view(-1)
                rel = xyz.reshape(-1, 3).index_select(0, flat_idx).view(bsz, s, k, 3)
                rel = rel - new_xyz.unsqueeze(2)
                if self.normalize_xyz:
                    rel = rel / r
                rel = rel.view(-1, 3)
            # First Linear on concat(rel_xyz, neighbour_feats): the feature part
            # is projected per point and gathered, the xyz part added in place.
            w_xyz, w_feat = mlp.input_weights()
            if feats is not None and c_in > 0:
                proj = F.linear(feats, w_feat).reshape(bsz * num_prev, -1)
                grouped = proj.index_select(0, flat_idx)
                grouped.addmm_(rel.to(grouped.dtype), w_xyz.t().to(grouped.dtype))
            else:
                grouped = F.linear(rel, w_xyz)
            grouped = grouped.view(bsz, s, k, -1)
            outs.append(mlp.post(grouped, pool_dim=2))  # (B, S, C), max over neighbours
        return new_xyz, outs[0] if len(outs) == 1 else torch.cat(outs, dim=-1)


class GlobalSetAbstraction(nn.Module):
    """group_all level: MLP on ``concat(xyz, feats)`` then max over all points -> (B, 1, C)."""

    def __init__(self, in_channels: int, mlp: Sequence[int], bn_momentum: float = 0.1) -> None:
        super().__init__()
        self.in_channels = int(in_channels)
        self.mlp = SharedMLP([3, self.in_channels], mlp, bn_momentum)
        self.out_channels = self.mlp.out_channels

    def forward(self, xyz: Tensor, feats: Tensor | None) -> Tensor:
        return self.mlp(xyz, feats, pool_dim=1).unsqueeze(1)


class FeaturePropagation(nn.Module):
    """3-NN interpolation of coarse features + skip concat + shared MLP.

    ``forward(coarse_xyz (B, S, 3) | None, coarse_feats (B, S, Cc), fine_xyz
    (B, N, 3), skip (B, N, Cs) | None) -> (B, N, C)``; with ``S == 1`` (or
    ``coarse_xyz is None``) the coarse feature is broadcast.
    """

    def __init__(
        self,
        coarse_channels: int,
        skip_channels: int,
        mlp: Sequence[int],
        bn_momentum: float = 0.1,
    ) -> None:
        super().__init__()
        self.mlp = SharedMLP([int(coarse_channels), int(skip_channels)], mlp, bn_momentum)
        self.out_channels = self.mlp.out_channels

    def forward(
        self,
        coarse_xyz: Tensor | None,
        coarse_feats: Tensor,
        fine_xyz: Tensor,
        skip: Tensor | None,
    ) -> Tensor:
        w_coarse, w_skip = self.mlp.input_weights()
        proj = F.linear(coarse_feats, w_coarse)  # (B, S, C1): project, then interpolate
        if coarse_xyz is None or proj.shape[1] == 1:
            y = proj.expand(-1, fine_xyz.shape[1], -1) if skip is None else proj
        else:
            y = three_nn_interpolate(coarse_xyz, proj, fine_xyz)
        if skip is not None and w_skip.shape[1] > 0:
            y = y + F.linear(skip, w_skip)
        return self.mlp.post(y)


class _PointNet2Backbone(nn.Module):
    """Shared implementation; multi-scale configuration per SA level."""

    def __init__(
        self,
        out_channels: int,
        sample_ratios: Sequence[float],
        radii: Sequence[Sequence[float]],
        num_neighbors: Sequence[Sequence[int]],
        mlps: Sequence[Sequence[Sequence[int]]],
        global_mlp: Sequence[int],
        fp_mlps: Sequence[Sequence[int]],
        normalize_xyz: bool,
        head: str,
        bn_momentum: float,
        fps_start: str,
        xyz_skip: bool = True,
    ) -> None:
        super().__init__()
        n_levels = len(sample_ratios)
        if not (len(radii) == len(num_neighbors) == len(mlps) == n_levels) or n_levels == 0:
            raise ValueError(
                "sample_ratios, radii, num_neighbors and mlps need one entry per SA level"
            )
        self.has_global = len(global_mlp) > 0
        if len(fp_mlps) != n_levels + int(self.has_global):
            raise ValueError(
                f"fp_mlps needs {n_levels + int(self.has_global)} entries (one per SA level"
                + (" plus the global level)" if self.has_global else "; no global level)")
            )
        self.out_channels = int(out_channels)
        self.sa = nn.ModuleList()
        in_ch = 0
        # skip features per level; level 0 optionally uses the absolute input xyz
        self.xyz_skip = bool(xyz_skip)
        level_channels = [3 if self.xyz_skip else 0]
        for ratio, r, k, m in zip(sample_ratios, radii, num_neighbors, mlps, strict=True):
            sa = SetAbstraction(in_ch, ratio, r, k, m, normalize_xyz, bn_momentum, fps_start)
            self.sa.append(sa)
            in_ch = sa.out_channels
            level_channels.append(in_ch)
        # without a global level the features stay local (receptive field = the last radius)
        self.global_sa = GlobalSetAbstraction(in_ch, global_mlp, bn_momentum) \
            if self.has_global else None
        self.fp = nn.ModuleList()
        coarse = self.global_sa.out_channels if self.global_sa is not None else in_ch
        first = n_levels if self.has_global else n_levels - 1
        for i, m in enumerate(fp_mlps):
            level = first - i
            fp = FeaturePropagation(coarse, level_channels[level], m, bn_momentum)
            self.fp.append(fp)
            coarse = fp.out_channels
        self.head = PointHead(coarse, self.out_channels, head, bn_momentum)

    def forward(self, xyz: Tensor) -> Tensor:
        if xyz.dim() != 3 or xyz.shape[-1] != 3:
            raise ValueError(f"xyz must be (B, N, 3), got {tuple(xyz.shape)}")
        xyz = xyz.contiguous()
        n = xyz.shape[1]
        xyzs: list[Tensor] = [xyz]
        feats: list[Tensor | None] = [None]
        for sa in self.sa:
            new_xyz, new_feats = sa(xyzs[-1], feats[-1], n)
            xyzs.append(new_xyz)
            feats.append(new_feats)
        n_levels = len(self.sa)
        if self.global_sa is not None:
            cur = self.global_sa(xyzs[-1], feats[-1])
            cur_xyz: Tensor | None = None
            first = n_levels
        else:
            cur, cur_xyz, first = feats[-1], xyzs[-1], n_levels - 1
        for i, fp in enumerate(self.fp):
            level = first - i
            skip = feats[level] if level > 0 else (xyz if self.xyz_skip else None)
            cur = fp(cur_xyz, cur, xyzs[level], skip)
            cur_xyz = xyzs[level]
        return self.head(cur)


class PointNet2SSGBackbone(_PointNet2Backbone):
    """PointNet++ single-scale-grouping segmentation backbone.

    ``forward(xyz (B, N, 3)) -> (B, N, out_channels)``.  Defaults (for
    ``N = 1024``: 512 and 128 centers): SA ``r = 0.2, k = 32, [64, 64, 128]``;
    SA ``r = 0.4, k = 64, [128, 128, 256]``; global ``[256, 512, 1024]``;
    FP ``[256, 256]``, ``[256, 128]``, ``[128, 128]``; head to
    ``out_channels``.  Radii are absolute (clouds normalised to the unit
    sphere are assumed).
    """

    def __init__(
        self,
        out_channels: int = 128,
        sample_ratios: Sequence[float] = (0.5, 0.125),
        radii: Sequence[float] = (0.2, 0.4),
        num_neighbors: Sequence[int] = (32, 64),
        mlps: Sequence[Sequence[int]] = ((64, 64, 128), (128, 128, 256)),
        global_mlp: Sequence[int] = (256, 512, 1024),
        fp_mlps: Sequence[Sequence[int]] = ((256, 256), (256, 128), (128, 128)),
        normalize_xyz: bool = False,
        head: str = "bn_relu",
        bn_momentum: float = 0.1,
        fps_start: str = "farthest_from_centroid",
        xyz_skip: bool = True,
    ) -> None:
        super().__init__(
            out_channels=out_channels,
            sample_ratios=list(sample_ratios),
            radii=[[r] for r in radii],
            num_neighbors=[[k] for k in num_neighbors],
            mlps=[[list(m)] for m in mlps],
            global_mlp=list(global_mlp),
            fp_mlps=[list(m) for m in fp_mlps],
            normalize_xyz=normalize_xyz,
            head=head,
            bn_momentum=bn_momentum,
            fps_start=fps_start,
            xyz_skip=xyz_skip,
        )


class PointNet2MSGBackbone(_PointNet2Backbone):
    """PointNet++ multi-scale-grouping segmentation backbone.

    ``forward(xyz (B, N, 3)) -> (B, N, out_channels)``.  Defaults follow the
    standard PointNet++ MSG sizes with centers as ratios of ``N``:
    SA1 (``N/2`` centers) radii ``[0.1, 0.2, 0.4]``, ``k = [16, 32, 64]``,
    MLPs ``[32, 32, 64]``, ``[64, 64, 128]``, ``[64, 96, 128]`` (320 ch);
    SA2 (``N/8`` centers) radii ``[0.2, 0.4, 0.8]``, ``k = [16, 32, 64]``,
    MLPs ``[64, 64, 128]``, ``[128, 128, 256]``, ``[128, 128, 256]`` (640 ch);
    global ``[256, 512, 1024]``; FP ``[256, 256]``, ``[256, 128]``,
    ``[128, 128]``; head.  The scales of a level share one k-NN search.
    """

    def __init__(
        self,
        out_channels: int = 128,
        sample_ratios: Sequence[float] = (0.5, 0.125),
        radii: Sequence[Sequence[float]] = ((0.1, 0.2, 0.4), (0.2, 0.4, 0.8)),
        num_neighbors: Sequence[Sequence[int]] = ((16, 32, 64), (16, 32, 64)),
        mlps: Sequence[Sequence[Sequence[int]]] = (
            ((32, 32, 64), (64, 64, 128), (64, 96, 128)),
            ((64, 64, 128), (128, 128, 256), (128, 128, 256)),
        ),
        global_mlp: Sequence[int] = (256, 512, 1024),
        fp_mlps: Sequence[Sequence[int]] = ((256, 256), (256, 128), (128, 128)),
        normalize_xyz: bool = False,
        head: str = "bn_relu",
        bn_momentum: float = 0.1,
        fps_start: str = "farthest_from_centroid",
        xyz_skip: bool = True,
    ) -> None:
        super().__init__(
            out_channels=out_channels,
            sample_ratios=list(sample_ratios),
            radii=[list(r) for r in radii],
            num_neighbors=[list(k) for k in num_neighbors],
            mlps=[[list(m) for m in level] for level in mlps],
            global_mlp=list(global_mlp),
            fp_mlps=[list(m) for m in fp_mlps],
            normalize_xyz=normalize_xyz,
            head=head,
            bn_momentum=bn_momentum,
            fps_start=fps_start,
            xyz_skip=xyz_skip,
        )
