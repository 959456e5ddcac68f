"""Pooling of the refined per-point features F_r (B, N, M) into one shape vector (B, M).

The paper averages (:class:`MeanPooling`, the default). A mean lets a type be told apart
by what its shapes lack (a bare wing) as easily as by what they have; a max or a generalised
mean (:class:`GeMPooling`) lets the points with the strongest features decide g instead.
Measured on the airplane folders they do not beat the mean (docs/RESULTS.md, "Your own
collection"): they are ablations.
"""

from __future__ import annotations

from torch import Tensor, nn


class MeanPooling(nn.Module):
    """g_raw = mean over points of F_r (the paper)."""

    def forward(self, refined: Tensor) -> Tensor:
        return refined.mean(dim=1)


class MaxPooling(nn.Module):
    """g_raw = max over points of F_r, per channel."""

    def forward(self, refined: Tensor) -> Tensor:
        return refined.amax(dim=1)


class GeMPooling(nn.Module):
    """Generalised mean ``(mean_N max(F_r, eps)^p)^(1/p)`` per channel: p = 1 is the mean of
    the (clamped) features, p -> inf the max.

    Args:
        p: the exponent, > 0; fixed (not learned), so a run's pooling is what its config says.
        eps: lower clamp that keeps the root differentiable where a channel is zero.
    """

    def __init__(self, p: float = 4.0, eps: float = 1e-6) -> None:
        super().__init__()
        if not p > 0:
            raise ValueError(f"p must be > 0, got {p}")
        if not eps > 0:
            raise ValueError(f"eps must be > 0, got {eps}")
        self.p = float(p)
        self.eps = float(eps)

    def forward(self, refined: Tensor) -> Tensor:
        return refined.clamp(min=self.eps).pow(self.p).mean(dim=1).pow(1.0 / self.p)

    def extra_repr(self) -> str:
        return f"p={self.p}, eps={self.eps}"


__all__ = ["GeMPooling", "MaxPooling", "MeanPooling"]
