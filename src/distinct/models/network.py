"""The distinctiveness network: backbone -> attention -> per-point F_r -> pooled unit g."""

from __future__ import annotations

import torch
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
        eval_chunk_points: if > 0, in eval mode without autograd a batch is run in chunks
            of ``max(1, eval_chunk_points // N)`` clouds (the clouds are independent there:
            BatchNorm uses its running statistics), which bounds the memory of the
            ``(S, K, C)`` grouped activations. Off by default: on the quiet 2-core CPU,
            chunks of 8,192 points changed PointNet++ inference at batch 32 by 1.04x and made
            PointCNN's 1.28x slower; only with one thread beside other jobs did they pay
            (PointNet++ 178 -> 106 ms/cloud) (benchmarks/README.md).
    """

    def __init__(self, backbone: nn.Module, attention: nn.Module,
                 eval_chunk_points: int = 0, pooling: nn.Module | None = None) -> None:
        super().__init__()
        if eval_chunk_points < 0:
            raise ValueError(f"eval_chunk_points must be >= 0, got {eval_chunk_points}")
        self.backbone = backbone
        self.attention = attention
        self.pooling = pooling if pooling is not None else MeanPooling()
        self.feature_dim = int(backbone.out_channels)
        self.eval_chunk_points = int(eval_chunk_points)

    def forward(self, points: Tensor) -> dict[str, Tensor]:
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        chunk = max(1, self.eval_chunk_points // max(1, points.shape[1]))
        if (self.eval_chunk_points and points.shape[0] > chunk and not self.training
                and not torch.is_grad_enabled()):
            parts = [self._forward(c) for c in points.split(chunk)]
            return {key: torch.cat([p[key] for p in parts]) for key in parts[0]}
        return self._forward(points)

    def _forward(self, points: Tensor) -> dict[str, Tensor]:
        feats = self.backbone(points)  # (B, N, M)
        refined, weights = self.attention(feats)  # (B, N, M)
        g = F.normalize(self.pooling(refined), dim=1)  # (B, M)
        return {"features": feats, "refined": refined, "g": g, **weights}
