"""Per-point feature backbones: ``forward(xyz (B, N, 3)) -> (B, N, out_channels)``."""

from distinct.models.layers import HEADS, PointHead, SharedMLP

from .dgcnn import DGCNNBackbone, EdgeConv
from .pointcnn import InterpolationDecoder, PointCNNBackbone, XConv
from .pointnet import PointNetBackbone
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
