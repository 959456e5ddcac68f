"""PointCNN segmentation backbone (Li et al. 2018) as configured by the authors of the paper.

Faithful to the authors' TensorFlow code (``model.get_model``, ``xconv.xconv_new``,
``xconv.deconv``, ``pointfly``), pure PyTorch, channels-last, CPU or GPU:

* Input feature per point (``use_covariance``): the 9 values of the covariance of its
  ``covariance_neighbors`` neighbours within ``covariance_radius``
  (:func:`distinct.ops.local_covariance`); off: coordinates only (``feats = None``).
* Encoder: ``L`` :class:`XConv` levels.  Level ``l`` keeps ``P_l = round(ratio_l * N)``
  representative points of the previous level (farthest point sampling, fixed start),
  gathers ``K`` neighbours by **query ball** (radius ``r_l``; nearest first, padded with
  the nearest point, :func:`distinct.ops.ball_query`), and applies the X-Conv operator.
* Decoder (:class:`InterpolationDecoder`, the paper's "X-Conv removed from the decoder"):
  3-NN inverse-distance interpolation from coarse to fine, concatenated with the skip
  features of the finer level (none at the input level, as in the code), then a 1x1 conv.
  The last decoder layer outputs ``out_channels`` = M; it is ``conv -> ELU -> BN`` like all
  the others, so per-point features are signed.

Every layer is ``op (no bias) -> ELU -> BatchNorm`` (pointfly's ``dense``/``conv2d``/
``separable_conv2d``) except ``X_2`` (no activation, BatchNorm).  Weights are
Glorot-normal initialised as in pointfly.  With the code's sizes and ``M = 128`` the
backbone has 447,416 trainable parameters; with the CBAM attention (33,541) the network
has 480,957, the paper's "0.48 M".
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from distinct.ops import (
    FPS_STARTS,
    ball_query,
    farthest_point_sample,
    gather_points,
    local_covariance,
    three_nn_interpolate,
)

from .pointnet2 import num_samples_for

__all__ = ["InterpolationDecoder", "PointCNNBackbone", "XConv", "elu_bn"]


def elu_bn(x: Tensor, bn: nn.BatchNorm1d, activate: bool = True) -> Tensor:
    """pointfly's order: ELU (optional), then BatchNorm over the last dim of ``(..., C)``."""
    y = F.elu(x) if activate else x
    return bn(y.reshape(-1, y.shape[-1])).view(y.shape)


def _glorot_normal_(w: Tensor, fan_in: int, fan_out: int) -> Tensor:
    """TF ``glorot_normal_initializer``: truncated normal (2 sigma), std sqrt(2/(in+out))."""
    std = math.sqrt(2.0 / (fan_in + fan_out)) / 0.87962566103423978
    with torch.no_grad():
        return nn.init.trunc_normal_(w, 0.0, std, -2 * std, 2 * std)


def _linear(c_in: int, c_out: int) -> nn.Linear:
    lin = nn.Linear(c_in, c_out, bias=False)  # followed by BatchNorm
    _glorot_normal_(lin.weight, c_in, c_out)
    return lin


class XConv(nn.Module):
    """One X-Conv level with query-ball neighbourhoods.

    For each representative point ``p`` with neighbours ``q_1..q_K`` (local
    coordinates ``q_k - p``):

    1. lift the local coordinates by a 2-layer MLP to ``lifted_channels`` and
       concatenate the gathered neighbour features: ``F (K, lifted + C_in)``;
    2. learn the ``K x K`` transform from the local coordinates:
       ``X_0`` = conv over all ``K`` coordinates to ``K*K`` values; ``X_1``, ``X_2`` =
       depthwise convs (multiplier ``K``) over the ``K`` rows; ``F_X = X_2 @ F``;
    3. depthwise-separable conv over the ``K`` rows (depth multiplier
       ``depth_multiplier``, then pointwise to ``out_channels``).

    ``forward(xyz (B, P, 3), feats (B, P, C_in) | None, num_input)`` returns
    ``(new_xyz (B, S, 3), new_feats (B, S, out_channels))``.

    Efficiency: everything is batched over ``B x S``; the depthwise convs are einsums
    over the ``K``-row axis, and the depthwise-separable conv is evaluated as one GEMM
    with the product kernel (``depthwise (K, C, D) x pointwise (C*D, C_out)``, a tiny
    weight computation), which is exactly the same function with the same parameters.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        lifted_channels: int,
        depth_multiplier: int,
        sample_ratio: float,
        radius: float,
        num_neighbors: int = 16,
        with_x_transform: bool = True,
        bn_momentum: float = 0.1,
        fps_start: str = "farthest_from_centroid",
    ) -> None:
        super().__init__()
        if min(out_channels, lifted_channels, depth_multiplier, num_neighbors) <= 0 or in_channels < 0:
            raise ValueError("XConv channel counts, depth_multiplier and num_neighbors must be positive")
        if radius <= 0 or not 0 < sample_ratio <= 1:
            raise ValueError(f"need radius > 0 and 0 < sample_ratio <= 1, got {radius}, {sample_ratio}")
        if fps_start not in FPS_STARTS:
            raise ValueError(f"fps_start must be one of {FPS_STARTS}, got {fps_start!r}")
        k, c_d, dm = int(num_neighbors), int(lifted_channels), int(depth_multiplier)
        self.in_channels, self.out_channels = int(in_channels), int(out_channels)
        self.k, self.radius, self.sample_ratio = k, float(radius), float(sample_ratio)
        self.fps_start, self.with_x_transform = fps_start, bool(with_x_transform)
        # 1. lifting MLP on local coordinates (pointfly dense: Linear -> ELU -> BN)
        self.lift0, self.lift0_bn = _linear(3, c_d), nn.BatchNorm1d(c_d, momentum=bn_momentum)
        self.lift1, self.lift1_bn = _linear(c_d, c_d), nn.BatchNorm1d(c_d, momentum=bn_momentum)
        # 2. X-transformation; conv kernels (1, K) over the K neighbours
        if self.with_x_transform:
            self.x0 = _linear(3 * k, k * k)
            self.x0_bn = nn.BatchNorm1d(k * k, momentum=bn_momentum)
            # depthwise (1, K) kernels, layout [row w, channel c, multiplier m] -> out c*K + m
            self.x1_weight = nn.Parameter(_glorot_normal_(torch.empty(k, k, k), k * k, k * k))
            self.x1_bn = nn.BatchNorm1d(k * k, momentum=bn_momentum)
            self.x2_weight = nn.Parameter(_glorot_normal_(torch.empty(k, k, k), k * k, k * k))
            self.x2_bn = nn.BatchNorm1d(k * k, momentum=bn_momentum)
        # 3. depthwise-separable conv: depthwise [row k, channel c, multiplier m], pointwise
        c_cat = c_d + self.in_channels
        self.depthwise = nn.Parameter(_glorot_normal_(torch.empty(k, c_cat, dm), k * c_cat, k * dm))
        self.pointwise = _linear(c_cat * dm, self.out_channels)
        self.conv_bn = nn.BatchNorm1d(self.out_channels, momentum=bn_momentum)

    def transform(self, local: Tensor) -> Tensor:
        """The learnt ``(B, S, K, K)`` X-transformation from local coordinates ``(B, S, K, 3)``."""
        b, s, k, _ = local.shape
        x = elu_bn(self.x0(local.reshape(b, s, 3 * k)), self.x0_bn).view(b, s, k, k)
        x = elu_bn(torch.einsum("bswc,wcm->bscm", x, self.x1_weight).reshape(b, s, k * k),
                   self.x1_bn).view(b, s, k, k)
        x = torch.einsum("bswc,wcm->bscm", x, self.x2_weight).reshape(b, s, k * k)
        return elu_bn(x, self.x2_bn, activate=False).view(b, s, k, k)

    def separable_kernel(self) -> Tensor:
        """``(K * C_cat, C_out)`` kernel equal to depthwise followed by pointwise."""
        k, c, dm = self.depthwise.shape
        pw = self.pointwise.weight.view(self.out_channels, c, dm)
        return torch.einsum("kcm,ocm->kco", self.depthwise, pw).reshape(k * c, self.out_channels)

    def forward(
        self,
        xyz: Tensor,
        feats: Tensor | None,
        num_input: int | None = None,
        point_neighbors: Tensor | None = None,
    ) -> tuple[Tensor, Tensor]:
        """``point_neighbors``: optional ``(B, P, K)`` ball query of every point of ``xyz``
        with this level's radius and ``K``; the representatives' rows are then reused
        (the same result as a new search, since representatives are points of ``xyz``)."""
        num_prev = xyz.shape[1]
        s = num_samples_for(self.sample_ratio, num_input or num_prev, num_prev)
        with torch.no_grad():
            centers = farthest_point_sample(xyz, s, start=self.fps_start)
            new_xyz = gather_points(xyz, centers)
            if point_neighbors is not None:
                idx = torch.gather(point_neighbors, 1, centers.unsqueeze(-1).expand(-1, -1, self.k))
            else:
                idx = ball_query(xyz, new_xyz, self.radius, self.k)  # (B, S, K)
            local = gather_points(xyz, idx) - new_xyz.unsqueeze(2)  # (B, S, K, 3)
        lifted = elu_bn(self.lift1(elu_bn(self.lift0(local), self.lift0_bn)), self.lift1_bn)
        if feats is not None and self.in_channels > 0:
            lifted = torch.cat([lifted, gather_points(feats, idx)], dim=-1)  # (B, S, K, C_cat)
        if self.with_x_transform:
            lifted = self.transform(local) @ lifted
        b = xyz.shape[0]
        out = lifted.reshape(b, s, -1) @ self.separable_kernel()
        return new_xyz, elu_bn(out, self.conv_bn)


class InterpolationDecoder(nn.Module):
    """The code's ``deconv``: 3-NN interpolation + skip concat + 1x1 conv -> ELU -> BN.

    ``forward(coarse_xyz (B, S, 3), coarse_feats (B, S, Cc), fine_xyz (B, N, 3),
    skip (B, N, Cs) | None) -> (B, N, out_channels)``.  The conv's coarse block is
    applied before the interpolation (interpolation is linear with weights summing to
    one, so they commute) and the skip block is added: the concat is never built.
    """

    def __init__(self, coarse_channels: int, skip_channels: int, out_channels: int,
                 bn_momentum: float = 0.1) -> None:
        super().__init__()
        self.coarse_channels, self.skip_channels = int(coarse_channels), int(skip_channels)
        self.out_channels = int(out_channels)
        self.conv = _linear(self.coarse_channels + self.skip_channels, self.out_channels)
        self.bn = nn.BatchNorm1d(self.out_channels, momentum=bn_momentum)

    def forward(self, coarse_xyz: Tensor, coarse_feats: Tensor, fine_xyz: Tensor,
                skip: Tensor | None) -> Tensor:
        w_coarse, w_skip = torch.split(self.conv.weight, [self.coarse_channels,
                                                          self.skip_channels], dim=1)
        y = three_nn_interpolate(coarse_xyz, F.linear(coarse_feats, w_coarse), fine_xyz)
        if self.skip_channels:
            if skip is None:
                raise ValueError("this decoder layer expects skip features")
            y = y + F.linear(skip, w_skip)
        return elu_bn(y, self.bn)


class PointCNNBackbone(nn.Module):
    """PointCNN encoder (X-Conv, query ball) + interpolation decoder -> per-point features.

    ``forward(xyz (B, N, 3)) -> (B, N, out_channels)``.  Defaults are the authors' sizes
    (see ``conf/backbone/pointcnn.yaml``): ``P = N/2, N/8, N/32, N/128``, ``C = 32, 64,
    128, 256``, ``K = 16``, radii ``0.1 .. 0.4``, lifted channels ``16, 8, 16, 32``
    (``C1//2, C1//4, C2//4, C3//4``), depth multipliers ``4, 2, 2, 2`` (4, then
    ``ceil(C_l / C_{l-1})``), decoder ``256, 256, 128`` and ``out_channels``.
    ``lifted_channels`` / ``depth_multipliers`` may be ``None`` to derive them by those
    rules.
    """

    def __init__(
        self,
        out_channels: int = 128,
        sample_ratios: Sequence[float] = (1 / 2, 1 / 8, 1 / 32, 1 / 128),
        channels: Sequence[int] = (32, 64, 128, 256),
        radii: Sequence[float] = (0.1, 0.2, 0.3, 0.4),
        num_neighbors: Sequence[int] = (16, 16, 16, 16),
        lifted_channels: Sequence[int] | None = (16, 8, 16, 32),
        depth_multipliers: Sequence[int] | None = (4, 2, 2, 2),
        decoder_channels: Sequence[int] = (256, 256, 128),
        use_covariance: bool = True,
        covariance_radius: float = 0.1,
        covariance_neighbors: int = 16,
        with_x_transform: bool = True,
        bn_momentum: float = 0.1,
        fps_start: str = "farthest_from_centroid",
    ) -> None:
        super().__init__()
        chans = [int(c) for c in channels]
        n_levels = len(chans)
        lifted = list(lifted_channels) if lifted_channels is not None else \
            [chans[0] // 2] + [c // 4 for c in chans[:-1]]
        mults = list(depth_multipliers) if depth_multipliers is not None else \
            [4] + [math.ceil(c / p) for p, c in zip(chans[:-1], chans[1:], strict=True)]
        per_level = {"sample_ratios": sample_ratios, "radii": radii, "num_neighbors": num_neighbors,
                     "lifted_channels": lifted, "depth_multipliers": mults}
        bad = [name for name, v in per_level.items() if len(v) != n_levels]
        if n_levels == 0 or bad:
            raise ValueError(f"{', '.join(bad) or 'channels'}: need one entry per level "
                             f"(channels has {n_levels})")
        if len(decoder_channels) != n_levels - 1:
            raise ValueError(f"decoder_channels needs {n_levels - 1} entries (the last decoder "
                             f"layer outputs out_channels), got {list(decoder_channels)}")
        self.out_channels = int(out_channels)
        self.use_covariance = bool(use_covariance)
        self.covariance_radius, self.covariance_neighbors = float(covariance_radius), \
            int(covariance_neighbors)
        in_ch = 9 if self.use_covariance else 0
        self.encoder = nn.ModuleList()
        for i in range(n_levels):
            self.encoder.append(XConv(in_ch, chans[i], int(lifted[i]), int(mults[i]),
                                      float(sample_ratios[i]), float(radii[i]),
                                      int(num_neighbors[i]), with_x_transform, bn_momentum,
                                      fps_start))
            in_ch = chans[i]
        self.decoder = nn.ModuleList()
        coarse = chans[-1]
        outs = [int(c) for c in decoder_channels] + [self.out_channels]
        for i, c_out in enumerate(outs):
            skip = chans[n_levels - 2 - i] if i < n_levels - 1 else 0  # none at the input
            self.decoder.append(InterpolationDecoder(coarse, skip, c_out, bn_momentum))
            coarse = c_out

    def input_features(self, xyz: Tensor) -> tuple[Tensor | None, Tensor | None]:
        """``(features, neighbours)``: the ``(B, N, 9)`` covariance features and the
        ``(B, N, K)`` ball query they came from, or ``(None, None)`` (coordinates only)."""
        if not self.use_covariance:
            return None, None
        with torch.no_grad():
            idx = ball_query(xyz, xyz, self.covariance_radius, self.covariance_neighbors)
            return local_covariance(xyz, idx), idx

    def forward(self, xyz: Tensor) -> Tensor:
        if xyz.dim() != 3 or xyz.shape[-1] != 3:
            raise ValueError(f"xyz must be (B, N, 3), got {tuple(xyz.shape)}")
        xyz = xyz.contiguous()
        n = xyz.shape[1]
        cov, cov_idx = self.input_features(xyz)
        first = self.encoder[0]
        # the code's sizes query the same balls for the covariance and the first level
        shared = cov_idx if (first.radius == self.covariance_radius
                             and first.k == self.covariance_neighbors) else None
        xyzs, feats = [xyz], [cov]
        for i, level in enumerate(self.encoder):
            new_xyz, new_feats = level(xyzs[-1], feats[-1], n, shared if i == 0 else None)
            xyzs.append(new_xyz)
            feats.append(new_feats)
        cur = feats[-1]
        for i, dec in enumerate(self.decoder):
            fine = len(self.encoder) - 1 - i  # level index of the finer points
            cur = dec(xyzs[fine + 1], cur, xyzs[fine], feats[fine] if fine > 0 else None)
        return cur
