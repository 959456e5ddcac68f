"""Per-point feature backbones: ``forward(xyz (B, N, 3)) -> (B, N, out_channels)``."""

from .pointnet import HEADS, PointHead, PointNetBackbone, SharedMLP
from .pointnet2 import (
    FeaturePropagation,
    GlobalSetAbstraction,
    PointNet2MSGBackbone,
    PointNet2SSGBackbone,
    SetAbstraction,
)

__all__ = [
    "HEADS",
    "FeaturePropagation",
    "GlobalSetAbstraction",
    "PointHead",
    "PointNet2MSGBackbone",
    "PointNet2SSGBackbone",
    "PointNetBackbone",
    "SetAbstraction",
    "SharedMLP",
]
