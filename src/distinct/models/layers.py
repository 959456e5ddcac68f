"""Shared "Linear layout" MLP blocks: the plain layers, and the modules that run them on the
fused kernels of :mod:`distinct.models.fused` where those apply.

Layout convention used by every backbone in this package: features are
channels-last tensors ``(B, N, C)`` or ``(B, S, K, C)``; a layer is an
``nn.Linear`` on the last dimension followed by ``nn.BatchNorm1d`` applied on
the flattened ``(-1, C)`` view and a non-in-place ReLU.  Linears that feed a
BatchNorm have no bias (it would be cancelled by the normalisation).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from distinct.models.fused import (
    _folded,
    _relu,
    bn_relu_max,
    linear_bn_relu_max,
    linear_relu,
    uses_running_stats,
)

__all__ = [
    "FOLD_BATCHNORM_IN_EVAL",
    "HEADS",
    "PointHead",
    "SharedMLP",
    "bn_act",
    "fusable",
    "int_list",
]

HEADS = ("bn_relu", "elu_bn", "linear")


def bn_act(x: Tensor, bn: nn.BatchNorm1d, relu: bool = True) -> Tensor:
    """BatchNorm over the last (channel) dim of a ``(..., C)`` tensor, then ReLU.

    The ReLU is out of place while autograd records (in place after the reshaped BN output
    slows the backward down) and in place on the fresh BN output otherwise (inference).
    """
    y = bn(x.reshape(-1, x.shape[-1])).view(x.shape)
    return _relu(y) if relu else y


# Eval-mode PointNet++ layers fold their BatchNorm (see fused.fold_batchnorm); the benchmarks
# and tests switch it off to compare with the plain layers.
FOLD_BATCHNORM_IN_EVAL = True


def _folds(bn: nn.BatchNorm1d) -> bool:
    return FOLD_BATCHNORM_IN_EVAL and uses_running_stats(bn)


def fusable(x: Tensor, pool_dim: int) -> bool:
    """Whether :func:`~distinct.models.fused.linear_bn_relu_max` serves a pooled last layer
    on ``x``: pooling over the neighbour dim (second to last)."""
    return pool_dim % x.dim() == x.dim() - 2


def int_list(xs: Sequence, name: str) -> list[int]:
    out = [int(v) for v in xs]
    if not out or any(v <= 0 for v in out):
        raise ValueError(f"{name} must be a non-empty list of positive ints, got {list(xs)}")
    return out


class _Layer(nn.Module):
    """``Linear(bias=False) -> BatchNorm1d -> ReLU`` on channels-last tensors."""

    def __init__(self, in_channels: int, out_channels: int, bn_momentum: float) -> None:
        super().__init__()
        self.linear = nn.Linear(in_channels, out_channels, bias=False)
        self.bn = nn.BatchNorm1d(out_channels, momentum=bn_momentum)

    def forward(self, x: Tensor) -> Tensor:
        if _folds(self.bn):
            return linear_relu(x, *_folded(self.linear.weight, self.bn))
        return bn_act(self.linear(x), self.bn)


class SharedMLP(nn.Module):
    """Per-point MLP (``Linear -> BN -> ReLU`` per layer) in the Linear layout.

    The first layer acts on the channel-concatenation of several inputs
    (sizes ``in_channels``), but is evaluated as a sum of per-input
    projections with broadcasting (:meth:`project`), so a concat with a
    broadcast global feature, or with grouped neighbour features, never has to
    be materialised.  Parameters are identical to a plain MLP on the concat
    (``layers.0.linear.weight`` has shape ``(C1, sum(in_channels))``).

    Use ``forward(*inputs, pool_dim=None)`` for the plain case; the PointNet++
    set-abstraction / feature-propagation layers apply the blocks of
    :meth:`input_weights` per point before gathering / interpolating and then
    call :meth:`post`.
    """

    def __init__(
        self, in_channels: int | Sequence[int], channels: Sequence[int], bn_momentum: float = 0.1
    ) -> None:
        super().__init__()
        ins = [int(in_channels)] if isinstance(in_channels, int) else [int(c) for c in in_channels]
        if not ins or any(c < 0 for c in ins) or sum(ins) == 0:
            raise ValueError(f"invalid in_channels {in_channels}")
        chans = int_list(channels, "channels")
        self.in_channels = ins
        self.out_channels = chans[-1]
        dims = [sum(ins), *chans]
        self.layers = nn.ModuleList(
            _Layer(a, b, bn_momentum) for a, b in zip(dims[:-1], dims[1:], strict=True)
        )

    def input_weights(self) -> list[Tensor]:
        """Column blocks of the first Linear weight, one per input (in eval mode with its
        BatchNorm scale folded in: :meth:`post` then adds the folded bias)."""
        first = self.layers[0]
        weight = first.linear.weight
        if _folds(first.bn):
            weight = _folded(weight, first.bn)[0]
        return list(torch.split(weight, self.in_channels, dim=1))

    def project(self, *inputs: Tensor | None) -> Tensor:
        """First Linear on the (virtual) concat of ``inputs`` (broadcast sum).

        ``None`` entries are allowed only for zero-width inputs.
        """
        if len(inputs) != len(self.in_channels):
            raise ValueError(f"expected {len(self.in_channels)} inputs, got {len(inputs)}")
        out = None
        for x, w in zip(inputs, self.input_weights(), strict=True):
            if w.shape[1] == 0:
                continue
            y = F.linear(x, w)
            out = y if out is None else out + y
        return out

    def post(self, y: Tensor, pool_dim: int | None = None) -> Tensor:
        """Rest of the MLP after :meth:`project`: BN+ReLU of layer 0, layers 1...

        With ``pool_dim`` the output is max-pooled over that dim; the last
        layer's BN+ReLU+max is then fused (:func:`~distinct.models.fused.bn_relu_max`).  In
        eval mode every BatchNorm is folded into its Linear
        (:func:`~distinct.models.fused.fold_batchnorm`) and a pooled last layer takes the max
        before the bias and ReLU (both monotone per channel).
        """
        if _folds(self.layers[0].bn):
            return self._post_folded(y, pool_dim)
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            if i == last and pool_dim is not None:
                if i > 0 and fusable(y, pool_dim):
                    return linear_bn_relu_max(y, layer.linear.weight, layer.bn)
                return bn_relu_max(layer.linear(y) if i > 0 else y, layer.bn, pool_dim)
            if i > 0:
                y = layer.linear(y)
            y = bn_act(y, layer.bn)
        return y

    def _post_folded(self, y: Tensor, pool_dim: int | None) -> Tensor:
        """:meth:`post` for eval mode, ``y`` already projected by the folded first weight.

        Layer 0 moves its bias past the ReLU, ``relu(z + b) = max(z, -b) + b`` (one clamp
        pass instead of a bias pass plus a ReLU pass), and the shift ``b`` is folded into
        the next layer's bias (``W (h + b) = W h + W b``). Later layers run as one
        GEMM + bias + ReLU (:func:`~distinct.models.fused.linear_relu`); a pooled last layer
        takes the max before its bias and ReLU.
        """
        last = len(self.layers) - 1
        shift: Tensor | None = None  # the true activation is y + shift
        for i, layer in enumerate(self.layers):
            weight, bias = _folded(layer.linear.weight, layer.bn)
            if shift is not None:
                bias = bias + F.linear(shift, weight)
                shift = None
            if i == last and pool_dim is not None:
                if i > 0:  # (i == 0: W y already applied by the caller, via input_weights)
                    y = F.linear(y, weight)
                return _relu(y.amax(pool_dim) + bias)
            if i > 0:
                y = linear_relu(y, weight, bias)
            elif torch.is_grad_enabled() or not y.is_contiguous():  # not a fresh dense tensor
                y, shift = torch.maximum(y, -bias), bias
            else:
                y, shift = y.clamp_min_(-bias), bias
        return y if shift is None else y + shift

    def forward(self, *inputs: Tensor | None, pool_dim: int | None = None) -> Tensor:
        return self.post(self.project(*inputs), pool_dim)


class PointHead(nn.Module):
    """Final per-point layer.

    ``head``:
      * ``"bn_relu"``: ``Linear(bias=False) -> BN -> ReLU`` (non-negative);
      * ``"elu_bn"``: ``Linear -> ELU -> BN`` (signed; the authors' TF decoder);
      * ``"linear"``: ``Linear`` with bias.
    """

    def __init__(
        self, in_channels: int, out_channels: int, head: str = "bn_relu", bn_momentum: float = 0.1
    ) -> None:
        super().__init__()
        if head not in HEADS:
            raise ValueError(f"head must be one of {HEADS}, got {head!r}")
        self.head = head
        self.linear = nn.Linear(in_channels, out_channels, bias=head != "bn_relu")
        self.bn = nn.BatchNorm1d(out_channels, momentum=bn_momentum) if head != "linear" else None

    def forward(self, x: Tensor) -> Tensor:
        if self.head == "bn_relu" and _folds(self.bn):
            return linear_relu(x, *_folded(self.linear.weight, self.bn))
        y = self.linear(x)
        if self.head == "bn_relu":
            return bn_act(y, self.bn)
        if self.head == "elu_bn":
            return bn_act(F.elu(y), self.bn, relu=False)
        return y
