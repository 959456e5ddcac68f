"""Where on a shape does a checkpoint's d go? Mean d per part and type on held-out planes.

Scores the held-out shapes of a part-labelled synthetic family (the same shapes
``experiments/own_collection.py`` scores: 40, generator seed 1000, unit-sphere frame) with
the network rule under several channel read-outs, and prints for each type the AUROC
against the parts that differ between the types and the mean d of every part, so a low
AUROC can be told apart: d on the wrong part, d on the place where the other type has a
part, or d spread over everything. ``--features`` also prints, per part, the mean length of
the refined per-point features and the share of points where every refined channel is zero
(one eval-mode pass over the first ``num_points`` points of each shape): a part whose
features are zero cannot be marked by any read-out of this network. ``--probes`` scores two
read-outs that are not rules of the package, to tell whether the network's features hold
the differing parts at all: the cluster contrast of :func:`cluster_contrast` with distances
in the network's feature space instead of space (``feature_contrast``: nearest unit feature
among the reference shapes' points), and each region's own cluster evidence
(``crop_evidence``: the mean log-probability of the shape's cluster over the crops, each a
random point's nearest ``fraction`` of the points, that contain a point).

    python experiments/d_by_part.py airplanes <run>/checkpoints/last.ckpt
    python experiments/d_by_part.py tails <ckpt> --reduce max contrast --json out.json
    python experiments/d_by_part.py airplanes <ckpt> --reduce mean --features
    python experiments/d_by_part.py airplanes <ckpt> --reduce mean --probes
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial import cKDTree

from distinct.data.synthetic import make_synthetic_set
from distinct.detector import Detector
from distinct.distinctiveness import cluster_contrast, nearest_centroid, smooth_scores
from distinct.evaluation.metrics import gt_auroc

HELDOUT_SHAPES, HELDOUT_SEED = 40, 1000


def d_by_part(d: np.ndarray, held) -> dict[str, dict]:
    """Per type: AUROC against the differing parts and the mean d of each part."""
    rows = {}
    for c, name in enumerate(held.class_names):
        sel = held.labels == c
        parts = held.part_ids[sel]
        rows[name] = {"auroc": round(float(gt_auroc(d[sel], held.gt_mask[sel])), 3),
                      "mean_d": {held.part_names[p]: round(float(d[sel][parts == p].mean()), 3)
                                 for p in np.unique(parts)}}
    return rows


def features_by_part(det: Detector, held) -> dict[str, dict]:
    """Per type and part: mean L2 length of the refined features, and the share of points
    whose refined features are all zero."""
    points = torch.as_tensor(held.points[:, :det.num_points], dtype=torch.float32)
    with torch.no_grad():
        refined = det.net(points.to(det.device))["refined"].float().cpu()
    length = refined.norm(dim=-1).numpy()
    dead = (refined.abs().amax(dim=-1) == 0).numpy()
    ids = held.part_ids[:, :det.num_points]
    rows = {}
    for c, name in enumerate(held.class_names):
        sel = held.labels == c
        parts = ids[sel]
        rows[name] = {held.part_names[p]: {
            "feature_length": round(float(length[sel][parts == p].mean()), 3),
            "zero_share": round(float(dead[sel][parts == p].mean()), 3)}
            for p in np.unique(parts)}
    return rows


def _unit_features(net, clouds: np.ndarray, key: str) -> torch.Tensor:
    with torch.no_grad():
        out = net(torch.as_tensor(clouds, dtype=torch.float32))
    return F.normalize(out[key].float(), dim=-1)


def feature_contrast(net, points: np.ndarray, clusters: np.ndarray, reference: np.ndarray,
                     reference_clusters: np.ndarray, key: str = "refined") -> np.ndarray:
    """(S, N) cluster contrast of every point, distances between unit ``key`` features
    (``refined`` or the backbone's ``features``) instead of positions."""
    query = _unit_features(net, points, key)
    refs = _unit_features(net, reference, key)
    flat = query.reshape(-1, query.shape[-1])
    distances = ((r, torch.cdist(flat, ref).amin(dim=1).reshape(query.shape[:2]).numpy())
                 for r, ref in enumerate(refs))
    return cluster_contrast(distances, clusters, reference_clusters, name="feature_contrast")


def crop_evidence(net, points: np.ndarray, clusters: np.ndarray, centroids: np.ndarray,
                  fraction: float, crops: int, seed: int = 0, tau: float = 0.07) -> np.ndarray:
    """(S, N) mean log p(own cluster | crop) over the crops that contain each point (a point
    in none gets its shape's lowest score); a crop is the nearest ``fraction`` of a shape's
    points to a random one of them."""
    rng = np.random.default_rng(seed)
    s, n, _ = points.shape
    size = max(1, int(round(fraction * n)))
    cen = torch.as_tensor(centroids, dtype=torch.float32)
    score, count = np.zeros((s, n)), np.zeros((s, n))
    for i in range(s):
        idx = cKDTree(points[i]).query(points[i][rng.choice(n, crops, replace=n < crops)],
                                       k=size)[1].reshape(crops, size)
        with torch.no_grad():
            logits = net(torch.as_tensor(points[i][idx], dtype=torch.float32))["g"] @ cen.T / tau
        own = (logits[:, clusters[i]] - torch.logsumexp(logits, dim=1)).numpy()
        np.add.at(score[i], idx.reshape(-1), np.repeat(own, size))
        np.add.at(count[i], idx.reshape(-1), 1)
    raw = score / np.maximum(count, 1)
    lowest = np.where(count > 0, raw, np.inf).min(axis=1, keepdims=True)
    return np.where(count > 0, raw, lowest).astype(np.float32)


def probes(det: Detector, held, num_points: int = 1024, reference_points: int = 512,
           smooth_k: int = 16) -> dict[str, dict]:
    """Per-part d of the two probe read-outs on the first ``num_points`` points per shape,
    smoothed over ``smooth_k`` neighbours; references: the checkpoint's training clouds."""
    net, clustering = det.net.eval(), det.clustering
    points = np.ascontiguousarray(held.points[:, :num_points], dtype=np.float32)
    with torch.no_grad():
        g = net(torch.as_tensor(points))["g"].numpy()
    clusters = nearest_centroid(g, clustering.centroids)
    reference = clustering.reference_points[:, :reference_points].astype(np.float32)
    raws = {f"feature_contrast_{key}": feature_contrast(net, points, clusters, reference,
                                                        clustering.reference_clusters, key)
            for key in ("features", "refined")}
    for fraction in (0.05, 0.1, 0.2, 0.4):
        raws[f"crop_evidence_{fraction}"] = crop_evidence(net, points, clusters,
                                                          clustering.centroids, fraction, 48)
    cut = SimpleNamespace(labels=held.labels, class_names=held.class_names,
                          part_names=held.part_names, part_ids=held.part_ids[:, :num_points],
                          gt_mask=held.gt_mask[:, :num_points])
    out = {}
    for name, raw in raws.items():
        d = smooth_scores(points, raw, smooth_k)
        out[name] = {"auroc": round(float(gt_auroc(d, cut.gt_mask)), 3), **d_by_part(d, cut)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("family")
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--reduce", nargs="+", default=["max", "contrast"],
                    help="network read-outs (channel reductions) to compare")
    ap.add_argument("--features", action="store_true",
                    help="also the refined features' length and zero share per part")
    ap.add_argument("--probes", action="store_true",
                    help="also the feature-space contrast and crop-evidence read-outs")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    held = make_synthetic_set(args.family, HELDOUT_SHAPES, num_points=2048, seed=HELDOUT_SEED,
                              frame="unit_sphere")
    det = Detector.from_checkpoint(args.checkpoint)
    out = {}
    for reduce in args.reduce:
        d = det.predict_batch(held.points, rule="network", reduce=reduce)["d"]
        out[reduce] = d_by_part(d, held)
        print(f"== network, reduce={reduce}")
        for name, row in out[reduce].items():
            print(f"  {name}: AUROC {row['auroc']:.3f}  mean d per part {row['mean_d']}")
    if args.features:
        out["features"] = features_by_part(det, held)
        print("== refined features: mean length / share of points with every channel zero")
        for name, parts in out["features"].items():
            print(f"  {name}: " + ", ".join(f"{part} {v['feature_length']:.2f} / "
                                            f"{v['zero_share']:.2f}"
                                            for part, v in parts.items()))
    if args.probes:
        out["probes"] = probes(det, held)
        for name, rows in out["probes"].items():
            print(f"== probe {name}: AUROC {rows['auroc']:.3f} ("
                  + ", ".join(f"{t} {rows[t]['auroc']:.3f}" for t in held.class_names) + ")")
    if args.json:
        args.json.write_text(json.dumps({"family": args.family,
                                         "checkpoint": str(args.checkpoint), **out}, indent=2))


if __name__ == "__main__":
    main()
