"""Farthest point sampling (FPS): exact, from a chosen first point, on the numpy path
(fpsample's Rust samplers) or the torch path; and FPS weighted per point."""

from __future__ import annotations

import functools
import math

import numpy as np
import torch
from torch import Tensor

from distinct.ops.backend import _check_points, _numpy_path

try:  # optional at import time: FPS falls back to the torch path without it
    import fpsample
except ImportError:  # pragma: no cover - fpsample is a core dependency
    fpsample = None

FPS_STARTS = ("farthest_from_centroid", "first", "random")

# QuickFPS bucket height (bucket size 2^h), chosen for clouds of 1k-10k points.
_FPS_BUCKET_HEIGHT = 3


def _fps_first(pts: Tensor, start: str) -> Tensor:
    """(B,) index of the first FPS pick for each cloud."""
    bsz, n, _ = pts.shape
    if start == "farthest_from_centroid":
        centroid = pts.mean(dim=1, keepdim=True)
        return (pts - centroid).square().sum(-1).argmax(dim=1)
    if start == "first":
        return torch.zeros(bsz, dtype=torch.long, device=pts.device)
    return torch.randint(0, n, (bsz,), device=pts.device)


def _fps_torch(pts: Tensor, num_samples: int, first: Tensor) -> Tensor:
    """Exact FPS as ``S`` iterations vectorised over ``B x N`` (ties: lowest index)."""
    bsz, n, _ = pts.shape
    # Channels-first copy so that the per-iteration reduction over the 3
    # coordinates is vectorised along N; buffers are reused across iterations.
    pts_t = pts.transpose(1, 2).contiguous()  # (B, 3, N)
    out = torch.empty(bsz, num_samples, dtype=torch.long, device=pts.device)
    min_d2 = torch.full((bsz, n), float("inf"), dtype=pts.dtype, device=pts.device)
    d2 = torch.empty_like(min_d2)
    diff = torch.empty_like(pts_t)
    cur = first
    for i in range(num_samples):
        out[:, i] = cur
        if i + 1 == num_samples:
            break
        last = torch.gather(pts_t, 2, cur.view(bsz, 1, 1).expand(bsz, 3, 1))  # (B, 3, 1)
        torch.sub(pts_t, last, out=diff)
        diff.square_()
        torch.sum(diff, dim=1, out=d2)
        torch.minimum(min_d2, d2, out=min_d2)
        cur = min_d2.argmax(dim=1)
    return out


def weighted_farthest_point_sample(xyz: Tensor, weights: Tensor, num_samples: int,
                                   first: Tensor | None = None) -> Tensor:
    """Farthest point sampling with per-point weights: each new point maximises
    ``weights * distance to the selected set`` (``weights`` > 0).

    Constant weights give exact FPS; larger weights on some points let them be picked while
    closer to the selected set, so the samples cover the shape and concentrate where the
    weight is high (e.g. ``1 + s * d`` for distinctiveness ``d``). The sequence is nested:
    its first ``n`` points are the weighted-FPS sample of size ``n`` for every ``n``.

    Args:
        xyz: (B, N, 3) clouds.
        weights: (B, N) positive weights.
        num_samples: ``1 <= S <= N``.
        first: (B,) start indices (default: point 0).
    Returns:
        (B, S) long indices in selection order (ties: lowest index).
    """
    _check_points("xyz", xyz)
    bsz, n, _ = xyz.shape
    if weights.shape != (bsz, n) or not bool((weights > 0).all()):
        raise ValueError(f"weights must be positive and of shape {(bsz, n)}, got "
                         f"{tuple(weights.shape)}")
    if not 1 <= num_samples <= n:
        raise ValueError(f"num_samples must be in [1, {n}], got {num_samples}")
    first = torch.zeros(bsz, dtype=torch.long, device=xyz.device) if first is None else first
    w2 = weights.to(xyz.dtype).square()  # compare weighted squared distances
    with torch.no_grad():
        pts_t = xyz.transpose(1, 2).contiguous()
        out = torch.empty(bsz, num_samples, dtype=torch.long, device=xyz.device)
        min_d2 = torch.full((bsz, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
        d2, score, diff = torch.empty_like(min_d2), torch.empty_like(min_d2), torch.empty_like(pts_t)
        cur = first
        for i in range(num_samples):  # buffers reused: no allocation per iteration
            out[:, i] = cur
            if i + 1 == num_samples:
                break
            last = torch.gather(pts_t, 2, cur.view(bsz, 1, 1).expand(bsz, 3, 1))
            torch.sub(pts_t, last, out=diff)
            diff.square_()
            torch.sum(diff, dim=1, out=d2)
            torch.minimum(min_d2, d2, out=min_d2)
            cur = torch.mul(min_d2, w2, out=score).argmax(dim=1)
    return out


@functools.cache
def _quickfps_honours_start() -> bool:
    """Whether fpsample's QuickFPS starts where it is told.

    fpsample 1.0.2's bucket (QuickFPS) samplers map ``start_idx`` through their KD-tree
    order (fpsample issue #2): the sequence is exact FPS, but from another first point.
    Probed once on a tiny cloud so that a fixed release is used automatically.
    """
    pts = np.random.default_rng(0).random((64, 3)).astype(np.float32)
    return all(
        int(fpsample.bucket_fps_kdline_sampling(pts, 2, 3, start)[0]) == start
        for start in (0, 17, 63)
    )


def _fps_numpy(pts: Tensor, num_samples: int, first: Tensor, start: str) -> Tensor:
    """Exact FPS in Rust (fpsample), one call per cloud of the batch.

    QuickFPS (``bucket_fps_kdline_sampling``, bucket height 3) where its first point is
    the requested one or any uniform one (``start="random"``: the KD-tree order maps a
    uniform start to a uniform start); the plain exact sampler otherwise.
    """
    n = pts.shape[1]
    if num_samples == 1:
        return first.cpu().view(-1, 1).clone()
    cloud = pts.detach().to("cpu", torch.float32).numpy()
    first_np = first.cpu().numpy()
    height = max(1, min(_FPS_BUCKET_HEIGHT, int(math.log2(n))))
    if start == "random" or _quickfps_honours_start():
        def sample(c, f):
            return fpsample.bucket_fps_kdline_sampling(c, num_samples, height, f)
    else:
        def sample(c, f):
            return fpsample.fps_sampling(c, num_samples, f)
    out = np.empty((len(cloud), num_samples), dtype=np.int64)
    for b, c in enumerate(cloud):  # one Rust call per cloud (not per point)
        out[b] = sample(c, int(first_np[b]))
    return torch.from_numpy(out)


@torch.no_grad()
def farthest_point_sample(
    xyz: Tensor,
    num_samples: int,
    start: str = "farthest_from_centroid",
    backend: str | None = None,
) -> Tensor:
    """Iterative farthest point sampling (FPS).

    Picks ``num_samples`` points per cloud; each new point is the one whose
    squared distance to the already selected set is largest.

    Args:
        xyz: ``(B, N, 3)`` point clouds (any float dtype).
        num_samples: ``S`` with ``1 <= S <= N``; ``ValueError`` otherwise.
        start: how the first point is chosen:

            * ``"farthest_from_centroid"`` (default): the point farthest from
              the cloud's centroid.  Deterministic, and invariant to permuting
              the input points (the *sequence* of selected points is the same;
              the returned indices follow the permutation), provided there
              are no exact distance ties.
            * ``"first"``: point 0 (the classic CUDA-kernel convention).
            * ``"random"``: a uniformly random point per cloud, drawn with
              ``torch.randint`` (respects ``torch.manual_seed``).
        backend: ``None`` (the :func:`use_backend` default, ``"auto"``: by
            device), ``"numpy"`` (fpsample's QuickFPS, float32) or ``"torch"``.

    Returns:
        ``(B, S)`` ``long`` indices into the point dimension, in selection
        order, on ``xyz``'s device; no autograd history.  Indices are distinct
        as long as the cloud has at least ``S`` distinct points; with
        duplicates (fewer distinct positions than ``S``) the remaining picks
        are repeated positions, with no error.

    Both paths are *exact* FPS: from the same first point they pick the same
    sequence up to exactly tied distances (torch: lowest index wins), so the
    covering radius ``max_n min_s ||x_n - x_s||`` is the same
    (``benchmarks/bench_ops.py`` compares them).  The numpy path runs fpsample's Rust
    samplers: QuickFPS (``bucket_fps_kdline_sampling``, a KD-tree-bucketed
    exact FPS, faster than the torch loop) for ``start="random"``, and the
    plain exact sampler for the deterministic starts, because fpsample 1.0's
    QuickFPS maps the start index through its KD-tree order (its issue #2):
    with ``start="random"`` the first point is then still uniform and
    reproducible under ``torch.manual_seed``, but not the same point as on
    the torch path.

    Complexity: torch, ``S`` iterations vectorised over ``B x N``; numpy,
    ``O(S N)`` (plain) or far less (QuickFPS) per cloud in Rust.
    """
    _check_points("xyz", xyz)
    _, n, _ = xyz.shape
    if not 1 <= num_samples <= n:
        raise ValueError(f"num_samples must be in [1, N={n}], got {num_samples}")
    if start not in FPS_STARTS:
        raise ValueError(f"start must be one of {FPS_STARTS}, got {start!r}")
    pts = xyz.float() if xyz.dtype in (torch.float16, torch.bfloat16) else xyz
    first = _fps_first(pts, start)
    if _numpy_path(xyz, backend) and fpsample is not None:
        return _fps_numpy(pts, num_samples, first, start).to(xyz.device)
    return _fps_torch(pts, num_samples, first)

