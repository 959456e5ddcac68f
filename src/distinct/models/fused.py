"""Fused kernels of the "Linear layout" layers: hand-written autograd functions and eval-mode
shortcuts that compute what the plain layers of :mod:`distinct.models.layers` compute
(:func:`~distinct.models.layers.bn_act` after a Linear, then a max-pool) with less memory
traffic.

* :func:`bn_relu_max`: BatchNorm + ReLU + max-pool over neighbours, without materialising the
  normalised tensor, with the analytic BatchNorm backward;
* :func:`linear_bn_relu_max`: the same after a Linear, keeping only the arg-max neighbour for
  backward;
* :func:`fold_batchnorm` and :func:`linear_relu`: an eval-mode BatchNorm folded into the
  Linear before it, and one GEMM with bias and ReLU;
* :func:`select_extremes`, :func:`max_with_index`: the per-channel max / min they pool with.

The plain layers stay the reference the tests compare these with.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.autograd.function import once_differentiable

__all__ = [
    "bn_relu_max",
    "fold_batchnorm",
    "linear_bn_relu_max",
    "linear_relu",
    "max_with_index",
    "select_extremes",
    "uses_running_stats",
]


def _relu(y: Tensor) -> Tensor:
    """ReLU, in place on a fresh tensor when autograd does not record."""
    return F.relu(y) if torch.is_grad_enabled() else F.relu_(y)


def uses_running_stats(bn: nn.BatchNorm1d) -> bool:
    """Whether ``bn`` normalises with its running statistics (eval mode), i.e. is a fixed
    per-channel affine map that can be folded into the Linear before it."""
    return not bn.training and bn.track_running_stats and bn.running_mean is not None


def fold_batchnorm(weight: Tensor, bn: nn.BatchNorm1d) -> tuple[Tensor, Tensor]:
    """``(W', b)`` with ``x W'^T + b == bn(x W^T)`` for a BatchNorm in eval mode.

    ``W' = diag(a) W``, ``b = beta - mean * a``, ``a = gamma / sqrt(var + eps)``. Folding
    removes the BatchNorm pass over every activation; it is recomputed per call (a
    ``C_out x C_in`` product), so it stays right while training changes the weights between
    evaluation passes.
    """
    if not uses_running_stats(bn):
        raise ValueError("fold_batchnorm needs a BatchNorm in eval mode with running stats")
    a = torch.rsqrt(bn.running_var + bn.eps)
    if bn.affine:
        a = a * bn.weight
    b = -bn.running_mean * a
    if bn.affine:
        b = b + bn.bias
    return weight * a[:, None], b


def _autocast_dtype(device: str) -> torch.dtype | None:
    """The dtype autocast computes in on ``device`` (``"cpu"``, ``"cuda"``), None when off."""
    return torch.get_autocast_dtype(device) if torch.is_autocast_enabled(device) else None


def _folded(weight: Tensor, bn: nn.BatchNorm1d) -> tuple[Tensor, Tensor]:
    """:func:`fold_batchnorm` in the compute dtype: under CPU/GPU autocast the folded weight
    and bias are cast once here, so the activations never meet a float32 operand (a mixed
    bf16 + fp32 add or a cast of a ``(B, S, K, C)`` tensor costs more than the GEMM)."""
    w, b = fold_batchnorm(weight, bn)
    dtype = _autocast_dtype(weight.device.type)
    return (w, b) if dtype is None else (w.to(dtype), b.to(dtype))


_ONEDNN_LINEAR_RELU = [hasattr(torch.ops.mkldnn, "_linear_pointwise")
                       and torch.backends.mkldnn.is_available()]


def linear_relu(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    """``relu(x W^T + b)`` over the last dim.

    Without autograd on the CPU (float32 / bfloat16) this is one oneDNN GEMM with the bias
    and ReLU in its epilogue (``torch.ops.mkldnn._linear_pointwise``, what Inductor emits),
    so the ``(..., C_out)`` output is written once instead of three times (measured in
    docs/performance.md). Elsewhere, or if that op is missing, ``F.linear`` + ReLU.
    """
    if (_ONEDNN_LINEAR_RELU[0] and not torch.is_grad_enabled() and x.device.type == "cpu"
            and x.dtype == weight.dtype == bias.dtype
            and x.dtype in (torch.float32, torch.bfloat16)):
        try:
            out = torch.ops.mkldnn._linear_pointwise(x.reshape(-1, x.shape[-1]), weight, bias,
                                                     "relu", [], "")
            return out.view(*x.shape[:-1], weight.shape[0])
        except RuntimeError:  # a build without it: fall back from now on
            _ONEDNN_LINEAR_RELU[0] = False
    return _relu(F.linear(x, weight, bias))


class _BNReLUMaxFn(torch.autograd.Function):
    """``amax_dim relu(a * y + b)`` with per-channel ``a, b`` from BatchNorm.

    Uses ``max_k relu(a y_k + b) = relu(a * (max_k y if a >= 0 else min_k y) + b)``
    (monotonicity), so the normalised and activated ``(..., K, C)`` tensors are
    never materialised; the backward is the analytic BatchNorm backward: a
    gradient that is sparse (the arg-max entries, split evenly among ties, as
    for ``amax``) plus, with batch statistics, a dense per-channel affine
    function of ``y``.
    """

    @staticmethod
    def forward(ctx, y, weight, bias, mean, invstd, dim: int, batch_stats: bool):
        a = weight * invstd
        b = bias - mean * a
        sel = select_extremes(y, dim, a >= 0, with_index=False)[0]
        pre = torch.addcmul(b, sel, a)
        ctx.dim = dim
        ctx.batch_stats = batch_stats
        ctx.save_for_backward(y, sel, pre, a, mean, invstd)
        return F.relu(pre)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad):
        y, sel, pre, a, mean, invstd = ctx.saved_tensors
        dim = ctx.dim
        g = torch.where(pre > 0, grad, 0.0)  # grad w.r.t. the BN output at the arg-max
        red = tuple(range(g.dim() - 1))
        dbeta = g.sum(red)
        dgamma = (g * ((sel - mean) * invstd)).sum(red)
        mask = y == sel.unsqueeze(dim)
        # number of tied maxima (a uint8 accumulation: much faster than a float sum)
        cnt_dtype = torch.uint8 if y.shape[dim] <= 255 else torch.int32
        cnt = mask.view(torch.uint8).sum(dim, dtype=cnt_dtype).to(y.dtype).clamp_min_(1)
        coef = a * g / cnt  # sparse part, shared among ties
        if ctx.batch_stats:
            # dense part of the BatchNorm backward: coef_y * y + const (per channel)
            m = y.numel() // y.shape[-1]
            coef_y = -a * invstd * dgamma / m
            const = -a * dbeta / m - coef_y * mean
            dy = torch.where(mask, (coef + const).unsqueeze(dim), const)
            dy.addcmul_(y, coef_y)
        else:
            dy = torch.where(mask, coef.unsqueeze(dim), 0.0)
        return dy.to(y.dtype), dgamma, dbeta, None, None, None, None


def bn_relu_max(y: Tensor, bn: nn.BatchNorm1d, dim: int) -> Tensor:
    """Equivalent to ``bn_act(y, bn).amax(dim)`` (BatchNorm over the last dim).

    Same forward values (up to float rounding), running-statistics update
    and gradients (ties split evenly, as ``amax``), with much less memory
    traffic: nothing of the size of ``y`` is written in the forward, only
    ``y`` is kept for backward, and the backward writes one tensor of that
    size instead of four.  ``dim`` must not be the channel dim.  Not twice
    differentiable.
    """
    c = y.shape[-1]
    dim = dim % y.dim()
    if dim == y.dim() - 1:
        raise ValueError("cannot pool over the channel dim")
    use_batch_stats = not uses_running_stats(bn)
    with torch.no_grad():
        mean, invstd = _bn_statistics(y.detach().reshape(-1, c), bn, use_batch_stats,
                                      tuple(y.shape))
    weight = bn.weight if bn.affine else torch.ones_like(mean)
    bias = bn.bias if bn.affine else torch.zeros_like(mean)
    return _BNReLUMaxFn.apply(y, weight, bias, mean, invstd, dim, use_batch_stats)


class _LinearBNReLUMaxFn(torch.autograd.Function):
    """``amax_K relu(bn(x @ W^T))`` for ``x (G, K, Cin)``, never materialising ``y = x W^T``
    for backward.

    Forward keeps only the arg-max (arg-min where ``gamma < 0``) neighbour of every
    ``(group, channel)``.  The BatchNorm backward of the pooled output is
    ``dy = P + coef_y * y + const`` with ``P`` sparse (one entry per group and channel, at
    the arg-max) and a dense part that is a per-channel affine function of ``y = x W^T``.
    Both weight and input gradients of the dense part are then small matrix products:
    ``dW = coef_y * (W x^T x) + const colsum(x)^T`` and ``dx = x (W^T diag(coef_y) W) +
    W^T const``; the sparse part is two weighted gathers (``embedding_bag``).  So the
    ``(G*K, Cout)`` gradient of ``y`` is never written and the two backward GEMMs shrink from
    ``G K Cin Cout`` to ``G K Cin^2`` multiply-adds.  Ties along ``K`` (padded neighbours
    repeat the same point) send the sparse gradient to the first maximum instead of
    splitting it; for repeated rows the sum over the copies, hence every parameter gradient,
    is the same.
    """

    @staticmethod
    def forward(ctx, x, weight, gamma, beta, bn: nn.BatchNorm1d, batch_stats: bool):
        x2, sel, arg, pre, a, mean, invstd = _pooled_forward(
            x, weight, gamma, beta, bn, batch_stats, with_index=True
        )
        ctx.batch_stats = batch_stats
        ctx.save_for_backward(x2, weight, arg, sel, pre, a, mean, invstd)
        return F.relu(pre)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad):
        x2, weight, arg, sel, pre, a, mean, invstd = ctx.saved_tensors
        groups, c_out = arg.shape
        m, c_in = x2.shape
        k = m // groups
        g = torch.where(pre > 0, grad, 0.0)  # gradient w.r.t. the BN output at the arg-max
        dbeta = g.sum(0)
        dgamma = (g * ((sel - mean) * invstd)).sum(0)
        coef = a * g  # sparse part of dy: value at row arg[j, c] of group j, channel c
        first_row = (torch.arange(groups, device=arg.device) * k)[:, None]
        rows = arg + first_row
        need_x, need_w = ctx.needs_input_grad[0], ctx.needs_input_grad[1]
        dx = dw = None
        if need_w:  # P^T x: per output channel, a weighted sum of the selected rows of x
            dw = F.embedding_bag(rows.t().contiguous(), x2,
                                 per_sample_weights=coef.t().contiguous().to(x2.dtype),
                                 mode="sum")
        if need_x:  # P W: per row of x, the weighted sum of the channels it is selected for
            arg_sorted, chan = arg.sort(dim=1)
            keys = (arg_sorted + first_row).reshape(-1)
            counts = torch.bincount(keys, minlength=m)
            offsets = counts.cumsum(0) - counts
            dx = F.embedding_bag(chan.reshape(-1), weight, offsets,
                                 per_sample_weights=coef.gather(1, chan).reshape(-1)
                                 .to(weight.dtype), mode="sum")
        if ctx.batch_stats:
            # dense part of the BatchNorm backward: dy_dense = coef_y * y + const per channel;
            # the (Cin, Cin) / (Cout, Cin) products in >= float32 (x2 and W may be bf16)
            coef_y = -a * invstd * dgamma / m
            const = -a * dbeta / m - coef_y * mean
            acc = torch.promote_types(weight.dtype, torch.float32)
            w32 = weight.to(acc)
            if need_w:
                gram = torch.mm(x2.t(), x2).to(acc)
                # (sum(dtype=float32) would first copy a bf16 x2 to float32)
                dw = dw.to(acc) + coef_y[:, None] * torch.mm(w32, gram) \
                    + const[:, None] * x2.sum(0).to(acc)
            if need_x:
                dx.addmm_(x2, torch.mm(w32.t(), coef_y[:, None] * w32).to(x2.dtype))
                dx += torch.mv(w32.t(), const).to(dx.dtype)
        if dx is not None:
            dx = dx.view(groups, k, c_in)
        if dw is not None:
            dw = dw.to(weight.dtype)
        return dx, dw, dgamma, dbeta, None, None


def _pooled_forward(x: Tensor, weight: Tensor, gamma: Tensor, beta: Tensor,
                    bn: nn.BatchNorm1d, batch_stats: bool, with_index: bool):
    """``y = x W^T`` for ``x (G, K, Cin)``, BatchNorm statistics of ``y`` (running ones
    updated), and per group and channel the neighbour that maximises the BN output.

    Returns ``(x (G*K, Cin), sel, arg | None, pre, a, mean, invstd)`` with ``pre = a * sel
    + b`` the BN output at the selected neighbour (``a = gamma * invstd``); ``y`` is freed.
    """
    groups, k, c_in = x.shape
    x2 = x.reshape(groups * k, c_in)
    y = torch.mm(x2, weight.t())
    mean, invstd = _bn_statistics(y, bn, batch_stats, (groups, k))
    a = gamma * invstd
    sel, arg = select_extremes(y.view(groups, k, -1), 1, a >= 0, with_index)
    del y
    pre = torch.addcmul(beta - mean * a, sel, a)
    return x2, sel, arg, pre, a, mean, invstd


def select_extremes(y: Tensor, dim: int, pos: Tensor, with_index: bool
                     ) -> tuple[Tensor, Tensor | None]:
    """Per channel (last dim) of ``y``: max over ``dim`` where ``pos`` else min (the entry
    that maximises ``a * y`` for a per-channel ``a`` of that sign), with its index."""
    if not with_index:  # amax / amin: several times faster than max with indices
        if bool(pos.all()):
            return y.amax(dim), None
        if not bool(pos.any()):
            return y.amin(dim), None
        return torch.where(pos, y.amax(dim), y.amin(dim)), None
    if bool(pos.all()):
        return max_with_index(y, dim)
    if not bool(pos.any()):
        return _min_with_index(y, dim)
    hi, arg_hi = max_with_index(y, dim)
    lo, arg_lo = _min_with_index(y, dim)
    return torch.where(pos, hi, lo), torch.where(pos, arg_hi, arg_lo)


def max_with_index(y: Tensor, dim: int) -> tuple[Tensor, Tensor]:
    """``y.max(dim)`` (values and the index of the first maximum).

    For a contiguous ``(G, K, C)`` CPU tensor reduced over ``K`` this runs as a channels-last
    ``max_pool2d`` with indices, a kernel vectorised over ``C`` and faster than
    ``torch.max`` along a non-last dim, with the same values and indices (ties included).
    """
    if y.device.type == "cpu" and y.dim() == 3 and dim % 3 == 1 and y.is_contiguous() \
            and not y.requires_grad and y.dtype in (torch.float32, torch.bfloat16):
        g, k, c = y.shape
        val, idx = F.max_pool2d(y.view(g, k, 1, c).permute(0, 3, 1, 2), (k, 1),
                                return_indices=True)
        return val.view(g, c), idx.view(g, c)
    return y.max(dim)


def _min_with_index(y: Tensor, dim: int) -> tuple[Tensor, Tensor]:
    if y.device.type == "cpu":
        val, idx = max_with_index(y.neg(), dim)
        return val.neg_(), idx
    return y.min(dim)


def _bn_statistics(y: Tensor, bn: nn.BatchNorm1d, batch_stats: bool,
                   shape: tuple) -> tuple[Tensor, Tensor]:
    """``(mean, 1 / sqrt(var + eps))`` that ``bn`` normalises ``y (M, C)`` with: batch
    statistics (running ones updated) or the running ones; ``shape`` names the input in the
    error BatchNorm raises for a single value per channel in training."""
    if batch_stats:
        if bn.training and y.shape[0] < 2:
            raise ValueError(f"Expected more than 1 value per channel when training, got {shape}")
        mean, var = _batch_stats(y, bn)
    else:
        mean, var = bn.running_mean, bn.running_var
    return mean, torch.rsqrt(var + bn.eps)


def _batch_stats(y: Tensor, bn: nn.BatchNorm1d) -> tuple[Tensor, Tensor]:
    """Biased batch mean and variance of ``y (M, C)``; updates ``bn``'s running statistics
    (train mode with ``track_running_stats``), exactly as ``nn.BatchNorm1d`` does."""
    if bn.training and bn.track_running_stats:
        bn.num_batches_tracked.add_(1)
        mom = 1.0 / float(bn.num_batches_tracked) if bn.momentum is None else bn.momentum
        return torch.batch_norm_update_stats(y, bn.running_mean, bn.running_var, mom)
    return torch.batch_norm_update_stats(y, None, None, 0.0)


def linear_bn_relu_max(x: Tensor, weight: Tensor, bn: nn.BatchNorm1d) -> Tensor:
    """Equivalent to ``bn_act(F.linear(x, weight), bn).amax(-2)`` for ``x (..., K, Cin)``.

    Same forward values, running-statistics update and parameter gradients (up to float
    rounding) as the unfused layers, computed by :class:`_LinearBNReLUMaxFn`: nothing of
    the size of the ``(..., K, Cout)`` pre-activation is kept for backward or written in
    it.  Under autocast the GEMMs run in the autocast dtype (``x`` and ``weight`` cast as
    autocast casts a Linear's operands; the cast of ``weight`` is differentiated, so its
    gradient arrives in float32) and the BatchNorm statistics, affine and output in float32.
    Not twice differentiable.  Returns ``(..., Cout)``.
    """
    *lead, k, c_in = x.shape
    use_batch_stats = not uses_running_stats(bn)
    gamma = bn.weight if bn.affine else weight.new_ones(weight.shape[0])
    beta = bn.bias if bn.affine else weight.new_zeros(weight.shape[0])
    x3 = x.reshape(-1, k, c_in)
    device = x.device.type
    dtype = _autocast_dtype(device)
    if dtype is not None:
        x3, weight = x3.to(dtype), weight.to(dtype)
    with torch.autocast(device, enabled=False):
        if torch.is_grad_enabled() and (x3.requires_grad or weight.requires_grad
                                        or gamma.requires_grad or beta.requires_grad):
            out = _LinearBNReLUMaxFn.apply(x3, weight, gamma, beta, bn, use_batch_stats)
        else:  # nothing to differentiate: no arg-max needed
            pre = _pooled_forward(x3, weight, gamma, beta, bn, use_batch_stats,
                                  with_index=False)[3]
            out = F.relu(pre)
    return out.view(*lead, -1)
