"""PointNet segmentation backbone (no T-Nets) on the shared Linear-layout MLP blocks of
:mod:`distinct.models.layers`."""

from __future__ import annotations

from collections.abc import Sequence

from torch import Tensor, nn

from distinct.models.layers import PointHead, SharedMLP

__all__ = ["PointNetBackbone"]


class PointNetBackbone(nn.Module):
    """Segmentation-style PointNet (no T-Nets) producing per-point features.

    ``xyz (B, N, 3)`` -> MLP ``local_mlp`` (local feature, last width ``Cl``) ->
    MLP ``global_mlp`` -> max over points (global feature ``Cg``) ->
    MLP ``seg_mlp`` on ``concat(local, global)`` -> :class:`PointHead` ->
    ``(B, N, out_channels)``.

    Every output depends on the whole cloud only through the max-pooled
    global feature, so in eval mode it is exactly permutation equivariant.
    """

    def __init__(
        self,
        out_channels: int = 128,
        local_mlp: Sequence[int] = (64, 64),
        global_mlp: Sequence[int] = (64, 128, 1024),
        seg_mlp: Sequence[int] = (512, 256),
        head: str = "bn_relu",
        bn_momentum: float = 0.1,
    ) -> None:
        super().__init__()
        self.out_channels = int(out_channels)
        self.local_mlp = SharedMLP(3, local_mlp, bn_momentum)
        self.global_mlp = SharedMLP(self.local_mlp.out_channels, global_mlp, bn_momentum)
        self.seg_mlp = SharedMLP(
            [self.local_mlp.out_channels, self.global_mlp.out_channels], seg_mlp, bn_momentum
        )
        self.head = PointHead(self.seg_mlp.out_channels, self.out_channels, head, bn_momentum)

    def forward(self, xyz: Tensor) -> Tensor:
        if xyz.dim() != 3 or xyz.shape[-1] != 3:
            raise ValueError(f"xyz must be (B, N, 3), got {tuple(xyz.shape)}")
        local = self.local_mlp(xyz)  # (B, N, Cl)
        glob = self.global_mlp(local, pool_dim=1).unsqueeze(1)  # (B, 1, Cg)
        return self.head(self.seg_mlp(local, glob))
