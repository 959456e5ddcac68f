"""Per-point feature backbones: ``forward(xyz (B, N, 3)) -> (B, N, out_channels)``."""

from .dgcnn import DGCNNBackbone, EdgeConv
from .pointcnn import InterpolationDecoder, PointCNNBackbone, XConv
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
    "DGCNNBackbone",
    "EdgeConv",
    "FeaturePropagation",
    "GlobalSetAbstraction",
    "InterpolationDecoder",
    "PointCNNBackbone",
    "PointHead",
    "PointNet2MSGBackbone",
    "PointNet2SSGBackbone",
    "PointNetBackbone",
    "SetAbstraction",
    "SharedMLP",
    "XConv",
]
