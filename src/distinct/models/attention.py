"""Channel-spatial attention (CBAM) on per-point features, as in the authors' code.

Shapes: F is (B, N, M). Channel weights (B, 1, M) = sigmoid(MLP(max_N F) + MLP(mean_N F)) with
one shared 2-layer MLP of width M; spatial weights (B, N, 1) = sigmoid(layer([max_M F, mean_M
F])). In the code every layer, including the last one of each branch, is
Linear/conv -> BatchNorm -> ReLU, so both weights lie in [0.5, 1): attention rescales a feature
by at most 2x (``final_relu=True``). ``final_relu=False`` gives the textbook CBAM (signed
logits). Spatial weights are computed from F, not from the channel-refined F.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn


def _layer(c_in: int, c_out: int, relu: bool, bn_momentum: float) -> nn.Sequential:
    mods: list[nn.Module] = [nn.Linear(c_in, c_out), nn.BatchNorm1d(c_out, momentum=bn_momentum)]
    if relu:
        mods.append(nn.ReLU())
    return nn.Sequential(*mods)


class CBAMAttention(nn.Module):
    """Channel then spatial attention; returns refined features and both weight maps."""

    def __init__(self, channels: int = 128, final_relu: bool = True, bn_momentum: float = 0.1):
        super().__init__()
        self.channel_mlp = nn.Sequential(
            _layer(channels, channels, True, bn_momentum),
            _layer(channels, channels, final_relu, bn_momentum),
        )
        self.spatial = nn.Linear(2, 1)
        self.spatial_bn = nn.BatchNorm1d(1, momentum=bn_momentum)
        self.final_relu = final_relu

    def forward(self, feats: Tensor) -> tuple[Tensor, dict[str, Tensor]]:
        b, n, m = feats.shape
        pooled = torch.cat([feats.amax(dim=1), feats.mean(dim=1)], dim=0)  # (2B, M)
        both = self.channel_mlp(pooled)
        channel_w = torch.sigmoid(both[:b] + both[b:]).unsqueeze(1)  # (B, 1, M)
        desc = torch.stack([feats.amax(dim=2), feats.mean(dim=2)], dim=-1)  # (B, N, 2)
        s = self.spatial_bn(self.spatial(desc).reshape(b * n, 1)).reshape(b, n, 1)
        if self.final_relu:
            s = torch.relu(s)
        spatial_w = torch.sigmoid(s)  # (B, N, 1)
        refined = feats * channel_w * spatial_w
        return refined, {"channel_weights": channel_w, "spatial_weights": spatial_w}


class NoAttention(nn.Module):
    """Identity (the "w/o attention" ablation): F_r = F."""

    def forward(self, feats: Tensor) -> tuple[Tensor, dict[str, Tensor]]:
        return feats, {}
