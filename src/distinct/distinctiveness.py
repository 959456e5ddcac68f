"""Per-point distinctiveness: from the refined features (reduce over channels, min-max per
shape; the paper's rule) or, on aligned collections, from the learned clusters and the
geometry of the shapes in them (:func:`geometric_contrast`)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial import cKDTree
from torch import Tensor

from distinct.ops import knn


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


def contrast_directions(centroids: Tensor) -> Tensor:
    """(C, M) direction of each cluster q: its centroid minus the mean of the others."""
    if centroids.ndim != 2 or centroids.shape[0] < 2:
        raise ValueError(f"centroids must be (C >= 2, M), got {tuple(centroids.shape)}")
    c = centroids.shape[0]
    others = (centroids.sum(0, keepdim=True) - centroids) / (c - 1)
    return centroids - others


def contrast_distinctiveness(refined: Tensor, centroids: Tensor,
                             clusters: Tensor | None = None) -> Tensor:
    """Each point's contribution to its shape's cluster margin (a class-activation map).

    With g = normalize(mean_i f_i), the logit of cluster c is ``c . g``, i.e. the mean over
    points of ``c . f_i`` up to a per-shape scale. The shape's cluster q is the centroid
    nearest to g (or ``clusters``); the score of point i is ``f_i . (c_q - mean_{c != q} c)``:
    how much the point pulls its shape toward its own type and away from the others.

    Args:
        refined: (B, N, M) refined per-point features.
        centroids: (C, M) unit cluster centroids, C >= 2.
        clusters: (B,) the shapes' clusters (default: nearest centroid of each g).
    Returns:
        (B, N) raw scores.
    """
    directions = contrast_directions(centroids.to(refined))
    if clusters is None:
        g = F.normalize(refined.mean(dim=-2), dim=-1)  # (B, M)
        clusters = (g @ centroids.to(refined).t()).argmax(dim=-1)  # (B,)
    return torch.einsum("bnm,bm->bn", refined, directions[clusters.to(refined.device)])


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


@torch.no_grad()
def predict_distinctiveness(
    net: torch.nn.Module,
    points: np.ndarray,
    reduce: str = "max",
    batch_size: int = 32,
    device: str | torch.device = "cpu",
    centroids: np.ndarray | Tensor | None = None,
    keep_refined: bool = False,
    per_cluster: bool = False,
) -> dict[str, np.ndarray]:
    """Run ``net`` in eval mode over (S, N, 3) clouds.

    ``centroids`` (C, M) are needed by ``reduce="contrast"`` only. ``keep_refined`` also
    returns the refined per-point features ``refined`` (S, N, M); ``per_cluster`` (with
    centroids) also the contrast score of every point toward every cluster,
    ``raw_per_cluster`` (S, N, C), so a caller can pick one cluster per shape.

    Returns ``raw`` (S, N) (the channel reduction; :class:`~distinct.scoring.Scorer` turns it
    into d), ``g`` (S, M) and, when the network has attention, ``spatial_weights`` (S, N).
    """
    was_training = net.training
    net.eval()
    out: dict[str, list[np.ndarray]] = {"raw": [], "g": [], "spatial_weights": [], "refined": [],
                                        "raw_per_cluster": []}
    for start in range(0, len(points), batch_size):
        chunk = torch.as_tensor(points[start : start + batch_size], dtype=torch.float32)
        res = net(chunk.to(device))
        cent = None if centroids is None else torch.as_tensor(centroids, device=res["g"].device)
        # .float(): under bf16 autocast the outputs are bfloat16, which numpy lacks
        refined = res["refined"].float()
        out["raw"].append(raw_distinctiveness(refined, reduce, cent).float().cpu().numpy())
        if per_cluster and cent is not None:
            out["raw_per_cluster"].append(
                (refined @ contrast_directions(cent.to(refined)).t()).float().cpu().numpy())
        out["g"].append(res["g"].float().cpu().numpy())
        if keep_refined:
            out["refined"].append(refined.cpu().numpy())
        if "spatial_weights" in res:
            out["spatial_weights"].append(res["spatial_weights"][..., 0].float().cpu().numpy())
    net.train(was_training)
    return {k: np.concatenate(v) for k, v in out.items() if v}


def rotation_about_axis(angle: float, axis: int = 2) -> np.ndarray:
    """(3, 3) rotation matrix by ``angle`` radians about coordinate ``axis`` (0, 1 or 2)."""
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
    c, s = np.cos(angle), np.sin(angle)
    i, j = [a for a in (0, 1, 2) if a != axis]
    rot = np.eye(3)
    rot[i, i], rot[i, j], rot[j, i], rot[j, j] = c, -s, s, c
    return rot


def view_rotation(view: int, views: int, axis: int = 2) -> np.ndarray:
    """(3, 3) rotation of view ``view`` of ``views``: ``view / views`` of a turn about ``axis``.

    The views of one shape the scorer averages over."""
    return rotation_about_axis(2 * np.pi * view / views, axis)


def unit_rows(features: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length (zero rows stay zero), float32: a shape feature from the sum
    of its views' features."""
    norm = np.linalg.norm(features, axis=-1, keepdims=True)
    return (features / np.where(norm > 0, norm, 1)).astype(np.float32)


SMOOTH_CHUNK_NEIGHBOURS = 1 << 22
"""Neighbour entries (shapes x points x k) :func:`smooth_scores` holds at once: memory stays
bounded (tens of MB) however many shapes a run scores."""


def smooth_scores(points: np.ndarray, scores: np.ndarray, k: int) -> np.ndarray:
    """Mean score of each point's ``k`` nearest neighbours (itself included), per shape.

    Args:
        points: (S, N, 3) clouds.
        scores: (S, N) per-point scores.
        k: neighbours averaged; 1 (or less) returns the scores unchanged.

    Shapes are taken in chunks of about :data:`SMOOTH_CHUNK_NEIGHBOURS` neighbour entries.
    """
    scores = np.asarray(scores, dtype=np.float64)
    k = min(int(k), points.shape[1])
    if k <= 1:
        return scores
    points = np.asarray(points)
    out = np.empty_like(scores)
    chunk = max(1, SMOOTH_CHUNK_NEIGHBOURS // (points.shape[1] * k))
    for start in range(0, len(points), chunk):
        part = slice(start, start + chunk)
        cloud = torch.as_tensor(points[part], dtype=torch.float32)
        _, idx = knn(cloud, cloud, k)
        rows = np.arange(len(cloud))[:, None, None]
        out[part] = scores[part][rows, idx.numpy()].mean(axis=-1)
    return out


# --------------------------------------------------------------------------------------------
# cluster-conditioned geometric contrast
# --------------------------------------------------------------------------------------------

D_RULES = ("geometric_contrast", "network")
"""What a run reports as d: ``geometric_contrast`` (:func:`geometric_contrast`, aligned data)
or ``network`` (the paper's read-out of the refined features); :class:`distinct.scoring.Scorer`
applies them."""


def _check_clouds(name: str, x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 3 or x.shape[-1] != 3 or x.shape[1] < 1:
        raise ValueError(f"{name} must be (S, N, 3) clouds, got shape {x.shape}")
    return x


def reference_distances(points: np.ndarray, reference: np.ndarray,
                        workers: int = 1) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(r, dist)`` for every reference shape: ``dist`` (S, N) is each scored point's
    distance to the nearest point of ``reference[r]`` (one KD-tree per reference shape, so the
    memory stays O(S N) however many references there are)."""
    points = _check_clouds("points", points)
    reference = _check_clouds("reference", reference)
    s, n, _ = points.shape
    flat = points.reshape(-1, 3)
    for r, ref in enumerate(reference):
        yield r, cKDTree(ref).query(flat, workers=workers)[0].reshape(s, n)


def cluster_contrast(distances: Iterable[tuple[int, np.ndarray]], clusters: np.ndarray,
                     reference_clusters: np.ndarray, exclude: np.ndarray | None = None,
                     name: str = "cluster_contrast") -> np.ndarray:
    """``mean_{r in other clusters} dist(p, r) - mean_{r in own cluster} dist(p, r)``.

    The contrast of :func:`geometric_contrast`, for any distance between a scored point and
    a reference shape (in space there, in a feature space elsewhere).

    Args:
        distances: ``(r, dist)`` for every reference shape r, ``dist`` (S, N) each scored
            point's distance to r (e.g. :func:`reference_distances`).
        clusters: (S,) cluster of each scored shape.
        reference_clusters: (R,) cluster of each reference shape.
        exclude: (S,) index of each scored shape's own copy among the references (left
            out), or -1 / None.
        name: what the error messages call the caller.
    Returns:
        (S, N) float32 raw scores.
    Raises:
        ValueError: mismatched shapes, or a scored shape without any reference shape of
            another cluster.
    """
    clusters = np.asarray(clusters, dtype=np.int64).reshape(-1)
    ref_clusters = np.asarray(reference_clusters, dtype=np.int64).reshape(-1)
    s = len(clusters)
    own_copy = np.full(s, -1) if exclude is None else np.asarray(exclude, dtype=np.int64)
    if own_copy.shape != (s,):
        raise ValueError(f"exclude must have one entry per scored shape ({s}), got "
                         f"{own_copy.shape}")
    sums: np.ndarray | None = None
    counts = np.zeros((2, s))
    for r, dist in distances:
        if sums is None:
            sums = np.zeros((2, *dist.shape))  # [own, other]
        shapes = np.flatnonzero(own_copy != r)
        side = (ref_clusters[r] != clusters[shapes]).astype(np.int64)  # 0 own, 1 other
        sums[side, shapes] += dist[shapes]
        counts[side, shapes] += 1
    if sums is None or (counts[1] == 0).any():
        bad = 0 if sums is None else int(np.flatnonzero(counts[1] == 0)[0])
        raise ValueError(f"{name}: scored shape {bad} (cluster {clusters[bad]}) has "
                         "no reference shape in another cluster; it needs >= 2 populated "
                         "clusters")
    means = sums / np.maximum(counts, 1)[..., None]
    return (means[1] - means[0]).astype(np.float32)


def geometric_contrast(points: np.ndarray, clusters: np.ndarray, reference: np.ndarray,
                       reference_clusters: np.ndarray, exclude: np.ndarray | None = None,
                       workers: int = 1) -> np.ndarray:
    """How far each point is from the shapes of *other* clusters, beyond its own cluster's.

    ``raw(p) = mean_{r in other clusters} dist(p, r) - mean_{r in own cluster} dist(p, r)``,
    ``dist(p, r)`` the distance from p to the nearest point of reference shape r. A point
    scores high where its shape's type has surface and the other types have none (the
    engines of a four-engine plane against tail-engine planes); a part every type has scores
    ~0 whatever its curvature, and a part only this one shape has (an outlier, far from its
    own cluster too) is discounted. The clusters are the network's (no labels); the
    geometry is compared in the collection's common frame, so the data must be aligned (same
    up axis and heading, as ModelNet / ShapeNet and the synthetic families are).

    Args:
        points: (S, N, 3) clouds to score.
        clusters: (S,) cluster of each scored shape.
        reference: (R, P, 3) clouds of the clustered collection.
        reference_clusters: (R,) their clusters.
        exclude: (S,) index into ``reference`` of each scored shape's own copy (left out),
            or -1 / None.
        workers: threads of each KD-tree query.
    Returns:
        (S, N) float32 raw scores (min-max normalise per shape for d).
    Raises:
        ValueError: mismatched shapes, or a scored shape without any reference shape of
            another cluster (the contrast needs at least two populated clusters).
    """
    points = _check_clouds("points", points)
    s = points.shape[0]
    clusters = np.asarray(clusters, dtype=np.int64).reshape(-1)
    if clusters.shape != (s,):
        raise ValueError(f"clusters must have one entry per scored shape ({s}), got "
                         f"{clusters.shape}")
    num_labels = np.asarray(reference_clusters).size
    if num_labels != len(reference):
        raise ValueError(f"reference_clusters must have one entry per reference shape "
                         f"({len(reference)}), got {num_labels}")
    return cluster_contrast(reference_distances(points, reference, workers), clusters,
                            reference_clusters, exclude, name="geometric_contrast")


def nearest_centroid(g: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """(S,) cluster of each unit shape feature ``g`` (S, M): the centroid (C, M) it is most
    aligned with, as the cluster softmax scores it."""
    return np.argmax(np.asarray(g, np.float32) @ np.asarray(centroids, np.float32).T, axis=1)


def select_reference(clusters: np.ndarray, max_shapes: int, seed: int = 0) -> np.ndarray:
    """Indices of at most ``max_shapes`` shapes, split as evenly as the clusters allow.

    Every cluster gets ``max_shapes // C`` (its size if smaller), leftovers go to the
    largest clusters; within a cluster the choice is a seeded random subset. ``max_shapes``
    <= 0 keeps every shape.
    """
    clusters = np.asarray(clusters, dtype=np.int64).reshape(-1)
    if max_shapes <= 0 or max_shapes >= len(clusters):
        return np.arange(len(clusters))
    rng = np.random.default_rng(seed)
    members = {c: rng.permutation(np.flatnonzero(clusters == c)) for c in np.unique(clusters)}
    quota = {c: 0 for c in members}
    left = int(max_shapes)
    while left > 0:  # round-robin over clusters that still have members
        open_ = [c for c in members if quota[c] < len(members[c])]
        for c in sorted(open_, key=lambda c: -len(members[c]))[:left]:
            quota[c] += 1
            left -= 1
    return np.sort(np.concatenate([members[c][:quota[c]] for c in members]))
