"""Supervised PointNet classifier (no T-Nets): the reference network of the evaluation suite.

The downsampling test (paper 4.2) classifies reduced clouds with a PointNet trained on the
full 2,048-point training clouds; the ``critical`` and ``saliency`` importance providers
read its max-pool winners and its input gradients.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from distinct.models.layers import SharedMLP


class PointNetClassifier(nn.Module):
    """``xyz (B, N, 3)`` -> shared MLPs -> max over points -> FC head -> class logits.

    Args:
        num_classes: output classes.
        point_mlp: widths of the per-point MLP; the last one is the global feature size.
        head_mlp: widths of the fully connected layers after the max-pool.
        dropout: dropout before the last linear layer (PointNet: keep 0.7).
    """

    def __init__(
        self,
        num_classes: int,
        point_mlp: Sequence[int] = (64, 64, 64, 128, 1024),
        head_mlp: Sequence[int] = (512, 256),
        dropout: float = 0.3,
        bn_momentum: float = 0.1,
    ) -> None:
        super().__init__()
        if num_classes < 2:
            raise ValueError(f"num_classes must be >= 2, got {num_classes}")
        self.num_classes = int(num_classes)
        self.point_mlp = SharedMLP(3, point_mlp, bn_momentum)
        self.feature_dim = self.point_mlp.out_channels
        layers: list[nn.Module] = []
        width = self.feature_dim
        for out in head_mlp:
            layers += [nn.Linear(width, int(out), bias=False),
                       nn.BatchNorm1d(int(out), momentum=bn_momentum), nn.ReLU()]
            width = int(out)
        layers += [nn.Dropout(dropout), nn.Linear(width, self.num_classes)]
        self.head = nn.Sequential(*layers)

    @staticmethod
    def _check(points: Tensor) -> None:
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")

    def point_features(self, points: Tensor) -> Tensor:
        """Per-point features before the max-pool, (B, N, feature_dim)."""
        self._check(points)
        return self.point_mlp(points)  # same layers as forward, without the pool

    def forward(self, points: Tensor) -> Tensor:
        """Class logits (B, num_classes)."""
        self._check(points)
        glob = self.point_mlp(points, pool_dim=1)  # fused BN + ReLU + max
        return self.head(glob)

    @torch.no_grad()
    def critical_counts(self, points: Tensor) -> Tensor:
        """How many global-feature channels each point wins in the max-pool, (B, N).

        Channels whose maximum is 0 (every point ReLU-clipped: a tie of all points) are
        not counted; a point with a count > 0 is a PointNet critical point (Qi et al. 2017).
        """
        feats = self.point_features(points)  # (B, N, C)
        best, winner = feats.max(dim=1)  # (B, C)
        counts = torch.zeros(points.shape[:2], device=points.device)
        counts.scatter_add_(1, winner, (best > 0).float())
        return counts
