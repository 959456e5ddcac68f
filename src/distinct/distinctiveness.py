"""Per-point distinctiveness from refined features: reduce over channels, min-max per shape."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor


def reduce_max(refined: Tensor) -> Tensor:
    """The paper's rule: maximum over the M channels."""
    return refined.amax(dim=-1)


def reduce_top3(refined: Tensor) -> Tensor:
    """Mean of the 3 largest channel values (supp. C)."""
    return refined.topk(min(3, refined.shape[-1]), dim=-1).values.mean(dim=-1)


def reduce_l2(refined: Tensor) -> Tensor:
    """L2 norm over channels (supp. C)."""
    return refined.norm(dim=-1)


def reduce_mean(refined: Tensor) -> Tensor:
    """Mean over channels (supp. C; noisier)."""
    return refined.mean(dim=-1)


REDUCERS: dict[str, Callable[[Tensor], Tensor]] = {
    "max": reduce_max,
    "top3": reduce_top3,
    "l2": reduce_l2,
    "mean": reduce_mean,
}


def contrast_distinctiveness(refined: Tensor, centroids: Tensor) -> Tensor:
    """Each point's contribution to its shape's cluster margin (a class-activation map).

    With g = normalize(mean_i f_i), the logit of cluster c is ``c . g``, i.e. the mean over
    points of ``c . f_i`` up to a per-shape scale. The shape's cluster q is the centroid
    nearest to g; the score of point i is ``f_i . (c_q - mean_{c != q} c)``: how much the
    point pulls its shape toward its own type and away from the others.

    Args:
        refined: (B, N, M) refined per-point features.
        centroids: (C, M) unit cluster centroids, C >= 2.
    Returns:
        (B, N) raw scores.
    """
    if centroids.ndim != 2 or centroids.shape[0] < 2:
        raise ValueError(f"centroids must be (C >= 2, M), got {tuple(centroids.shape)}")
    centroids = centroids.to(refined)
    g = F.normalize(refined.mean(dim=-2), dim=-1)  # (B, M)
    q = (g @ centroids.t()).argmax(dim=-1)  # (B,)
    c = centroids.shape[0]
    others = (centroids.sum(0, keepdim=True) - centroids[q]) / (c - 1)  # (B, M)
    direction = centroids[q] - others
    return torch.einsum("bnm,bm->bn", refined, direction)


RULES = (*REDUCERS, "contrast")


def raw_distinctiveness(
    refined: Tensor, reduce: str = "max", centroids: Tensor | None = None
) -> Tensor:
    """(B, N, M) refined per-point features -> (B, N) raw scores.

    ``reduce`` is a channel reduction (max, top3, l2, mean) or ``contrast``, which needs the
    cluster ``centroids`` the network was trained with.
    """
    if reduce == "contrast":
        if centroids is None:
            raise ValueError("reduce='contrast' needs the cluster centroids of the checkpoint")
        return contrast_distinctiveness(refined, centroids)
    if reduce not in REDUCERS:
        raise ValueError(f"reduce must be one of {list(RULES)}, got {reduce!r}")
    return REDUCERS[reduce](refined)


def minmax_normalize(raw: Tensor | np.ndarray) -> Tensor | np.ndarray:
    """Min-max normalise each shape's scores (last axis) to [0, 1]; constant -> 0."""
    if isinstance(raw, np.ndarray):
        lo, hi = raw.min(axis=-1, keepdims=True), raw.max(axis=-1, keepdims=True)
        return np.where(hi - lo > 0, (raw - lo) / np.where(hi - lo > 0, hi - lo, 1), 0.0)
    lo, hi = raw.amin(dim=-1, keepdim=True), raw.amax(dim=-1, keepdim=True)
    span = hi - lo
    return torch.where(span > 0, (raw - lo) / span.clamp(min=1e-12), torch.zeros_like(raw))


@torch.no_grad()
def predict_distinctiveness(
    net: torch.nn.Module,
    points: np.ndarray,
    reduce: str = "max",
    batch_size: int = 32,
    device: str | torch.device = "cpu",
    centroids: np.ndarray | Tensor | None = None,
    keep_refined: bool = False,
) -> dict[str, np.ndarray]:
    """Run ``net`` in eval mode over (S, N, 3) clouds.

    ``centroids`` (C, M) are needed by ``reduce="contrast"`` only. ``keep_refined`` also
    returns the refined per-point features ``refined`` (S, N, M).

    Returns ``d`` (S, N) normalised, ``raw`` (S, N), ``g`` (S, M) and, when the network has
    attention, ``spatial_weights`` (S, N).
    """
    was_training = net.training
    net.eval()
    out: dict[str, list[np.ndarray]] = {"raw": [], "g": [], "spatial_weights": [], "refined": []}
    for start in range(0, len(points), batch_size):
        chunk = torch.as_tensor(points[start : start + batch_size], dtype=torch.float32)
        res = net(chunk.to(device))
        cent = None if centroids is None else torch.as_tensor(centroids, device=res["g"].device)
        out["raw"].append(raw_distinctiveness(res["refined"], reduce, cent).cpu().numpy())
        out["g"].append(res["g"].cpu().numpy())
        if keep_refined:
            out["refined"].append(res["refined"].cpu().numpy())
        if "spatial_weights" in res:
            out["spatial_weights"].append(res["spatial_weights"][..., 0].cpu().numpy())
    net.train(was_training)
    result = {k: np.concatenate(v) for k, v in out.items() if v}
    result["d"] = minmax_normalize(result["raw"]).astype(np.float32)
    return result
