"""The distinctiveness network: backbone -> attention -> per-point F_r -> pooled unit g."""

from __future__ import annotations

import torch.nn.functional as F
from torch import Tensor, nn

from distinct.models.pooling import MeanPooling


class DistinctNet(nn.Module):
    """Backbone (B, N, 3) -> F (B, N, M) -> attention -> F_r -> g = normalize(pool_N F_r).

    Args:
        backbone: any module mapping (B, N, 3) points to (B, N, M) features with an
            ``out_channels`` attribute.
        attention: a module mapping F to ``(F_r, weights_dict)``.
        pooling: a module mapping F_r (B, N, M) to (B, M) (:mod:`distinct.models.pooling`);
            default the paper's mean.
    """

    def __init__(self, backbone: nn.Module, attention: nn.Module,
                 pooling: nn.Module | None = None) -> None:
        super().__init__()
        self.backbone = backbone
        self.attention = attention
        self.pooling = pooling if pooling is not None else MeanPooling()
        self.feature_dim = int(backbone.out_channels)

    def forward(self, points: Tensor) -> dict[str, Tensor]:
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        feats = self.backbone(points)  # (B, N, M)
        refined, weights = self.attention(feats)  # (B, N, M)
        g = F.normalize(self.pooling(refined), dim=1)  # (B, M)
        return {"features": feats, "refined": refined, "g": g, **weights}
