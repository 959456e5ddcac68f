"""DGCNN segmentation backbone (Wang et al. 2019, "Dynamic Graph CNN"): EdgeConv on a
k-NN graph recomputed in feature space at every layer, per-point output.

``xyz (B, N, 3)`` -> EdgeConv blocks (default ``[64, 64], [64, 64], [64]``, ``k = 20``;
the first graph on coordinates, the next ones on the previous block's features) ->
concat of the blocks -> Linear to ``emb_channels`` and max over points (global feature)
-> MLP ``seg_mlp`` on ``concat(global, blocks)`` -> :class:`PointHead` ->
``(B, N, out_channels)``.  Layers are ``Linear(bias=False) -> BatchNorm -> LeakyReLU(0.2)``
as in the reference implementation (no spatial transform net).

EdgeConv: ``x_i' = max_j h([x_j - x_i, x_i])`` over the ``k`` nearest neighbours ``j``
of ``i`` (``i`` itself included).  The first Linear of ``h`` is split as
``W_a x_j + (W_b - W_a) x_i``: both parts are computed once per point and the first is
gathered, so the ``(B, N, k, 2C)`` edge tensor is never built.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from distinct.models.layers import PointHead, int_list
from distinct.ops import gather_points, knn

__all__ = ["DGCNNBackbone", "EdgeConv", "bn_leaky_relu", "feature_knn"]


@torch.no_grad()
def feature_knn(feats: Tensor, k: int) -> Tensor:
    """``(B, N, k)`` indices of the ``k`` nearest points (itself included) in feature space.

    Squared distances by the ``|a|^2 + |b|^2 - 2 a.b`` expansion (one GEMM; features have
    tens of channels, unlike :func:`distinct.ops.knn`'s 3-D coordinates).
    """
    sq = feats.square().sum(-1)
    d2 = torch.baddbmm(sq.unsqueeze(2) + sq.unsqueeze(1), feats, feats.transpose(1, 2),
                       alpha=-2.0)
    return d2.topk(min(k, feats.shape[1]), dim=-1, largest=False).indices


def bn_leaky_relu(y: Tensor, bn: nn.BatchNorm1d, negative_slope: float) -> Tensor:
    """BatchNorm over the last dim of ``(..., C)``, then LeakyReLU."""
    return F.leaky_relu(bn(y.reshape(-1, y.shape[-1])).view(y.shape), negative_slope)


class EdgeConv(nn.Module):
    """EdgeConv block: MLP on edge features, max over the ``k`` neighbours.

    ``forward(feats (B, N, C), idx (B, N, k)) -> (B, N, channels[-1])``.
    """

    def __init__(self, in_channels: int, channels: Sequence[int], bn_momentum: float = 0.1,
                 negative_slope: float = 0.2) -> None:
        super().__init__()
        chans = int_list(channels, "channels")
        self.in_channels, self.out_channels = int(in_channels), chans[-1]
        self.negative_slope = float(negative_slope)
        dims = [2 * self.in_channels, *chans]
        self.linears = nn.ModuleList(nn.Linear(a, b, bias=False) for a, b in zip(dims[:-1], dims[1:], strict=True))
        self.bns = nn.ModuleList(nn.BatchNorm1d(c, momentum=bn_momentum) for c in chans)

    def forward(self, feats: Tensor, idx: Tensor) -> Tensor:
        w_diff, w_center = self.linears[0].weight.split(self.in_channels, dim=1)
        nbr = gather_points(F.linear(feats, w_diff), idx)  # (B, N, k, C1): W_a x_j
        y = nbr + F.linear(feats, w_center - w_diff).unsqueeze(2)  # + (W_b - W_a) x_i
        y = bn_leaky_relu(y, self.bns[0], self.negative_slope)
        for lin, bn in zip(self.linears[1:], self.bns[1:], strict=True):
            y = bn_leaky_relu(lin(y), bn, self.negative_slope)
        return y.amax(dim=2)


class DGCNNBackbone(nn.Module):
    """Segmentation-style DGCNN producing per-point features (see the module docstring)."""

    def __init__(
        self,
        out_channels: int = 128,
        num_neighbors: int = 20,
        edge_mlps: Sequence[Sequence[int]] = ((64, 64), (64, 64), (64,)),
        emb_channels: int = 1024,
        seg_mlp: Sequence[int] = (256, 256, 128),
        head: str = "bn_relu",
        bn_momentum: float = 0.1,
        negative_slope: float = 0.2,
    ) -> None:
        super().__init__()
        if int(num_neighbors) < 1 or not edge_mlps:
            raise ValueError(f"need num_neighbors >= 1 and at least one EdgeConv block, got "
                             f"{num_neighbors}, {list(edge_mlps)}")
        self.out_channels, self.k = int(out_channels), int(num_neighbors)
        self.negative_slope = float(negative_slope)
        self.edge_convs = nn.ModuleList()
        in_ch = 3
        for mlp in edge_mlps:
            self.edge_convs.append(EdgeConv(in_ch, mlp, bn_momentum, negative_slope))
            in_ch = self.edge_convs[-1].out_channels
        cat = sum(e.out_channels for e in self.edge_convs)
        self.embed = nn.Linear(cat, int(emb_channels), bias=False)
        self.embed_bn = nn.BatchNorm1d(int(emb_channels), momentum=bn_momentum)
        seg = int_list(seg_mlp, "seg_mlp")
        dims = [int(emb_channels) + cat, *seg]
        self.seg_linears = nn.ModuleList(nn.Linear(a, b, bias=False) for a, b in zip(dims[:-1], dims[1:], strict=True))
        self.seg_bns = nn.ModuleList(nn.BatchNorm1d(c, momentum=bn_momentum) for c in seg)
        self.head = PointHead(seg[-1], self.out_channels, head, bn_momentum)

    def _bn_act(self, y: Tensor, bn: nn.BatchNorm1d) -> Tensor:
        return bn_leaky_relu(y, bn, self.negative_slope)

    def forward(self, xyz: Tensor) -> Tensor:
        if xyz.dim() != 3 or xyz.shape[-1] != 3:
            raise ValueError(f"xyz must be (B, N, 3), got {tuple(xyz.shape)}")
        xyz = xyz.contiguous()
        k = min(self.k, xyz.shape[1])
        x, blocks = xyz, []
        for i, conv in enumerate(self.edge_convs):
            # first graph on coordinates (exact distances), then on the features (dynamic)
            idx = knn(xyz, xyz, k)[1] if i == 0 else feature_knn(x, k)
            x = conv(x, idx)
            blocks.append(x)
        local = torch.cat(blocks, dim=-1)  # (B, N, sum of block widths)
        glob = self._bn_act(self.embed(local), self.embed_bn).amax(dim=1, keepdim=True)
        # first seg Linear on concat(global, local) evaluated as a broadcast sum
        w_glob, w_local = self.seg_linears[0].weight.split(
            [glob.shape[-1], local.shape[-1]], dim=1)
        y = self._bn_act(F.linear(local, w_local) + F.linear(glob, w_glob), self.seg_bns[0])
        for lin, bn in zip(self.seg_linears[1:], self.seg_bns[1:], strict=True):
            y = self._bn_act(lin(y), bn)
        return self.head(y)
