"""End-of-training report: distinctiveness of the training and held-out shapes, and metrics."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch

from distinct.distinctiveness import (
    D_RULES,
    RULES,
    ensemble_distinctiveness,
    geometric_contrast,
    minmax_normalize,
    nearest_centroid,
    predict_distinctiveness,
    raw_distinctiveness,
    smooth_scores,
)
from distinct.evaluation.baselines import (
    population_rarity,
    random_importance,
    surface_variation,
)
from distinct.evaluation.metrics import cluster_metrics, gt_auroc

log = logging.getLogger(__name__)


@torch.no_grad()
def distinctiveness_report(
    net: torch.nn.Module,
    points: np.ndarray,
    masks: np.ndarray | None,
    reduce: str = "max",
    curvature_k: int = 16,
    device: str | torch.device = "cpu",
    prefix: str = "",
    centroids: np.ndarray | None = None,
    labels: np.ndarray | None = None,
    class_names: list[str] | None = None,
    pools: np.ndarray | None = None,
    passes: int = 1,
    smooth_k: int = 1,
    reference: np.ndarray | None = None,
    reference_exclude: np.ndarray | None = None,
    rule: str = "network",
    clusters: np.ndarray | None = None,
    contrast_reference: np.ndarray | None = None,
    contrast_reference_clusters: np.ndarray | None = None,
    contrast_exclude: np.ndarray | None = None,
) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Score (S, N, 3) clouds; with ground-truth masks also AUROC of d and of the baselines.

    The network's d (``d_network``) is :func:`ensemble_distinctiveness` (``passes`` rotated
    views drawn from ``pools``, smoothed over ``smooth_k`` neighbours) where ground-truth
    ``masks`` are given, else the single pass; ``passes=1, smooth_k=1`` is the paper's single
    pass. With ``contrast_reference`` (R, P, 3) clouds and their clusters, also
    ``d_geometric_contrast`` (:func:`geometric_contrast`; the scored shapes' ``clusters``, or
    the centroid nearest to each shape's g, smoothed over ``smooth_k`` neighbours). ``rule``
    (:data:`D_RULES`) picks which one is ``d``.

    Returns ``(metrics, arrays)``; ``metrics`` has ``{prefix}gt_auroc`` of d,
    ``{prefix}gt_auroc_network`` / ``_geometric_contrast`` of each rule,
    ``{prefix}gt_auroc_single`` of the network's single pass, ``{prefix}gt_auroc_<r>`` for
    every reduce rule (single pass), the spatial attention weights, PCA surface variation (k =
    ``curvature_k``), random scores and population rarity on the same points.
    """
    if rule not in D_RULES:
        raise ValueError(f"evaluate.rule must be one of {list(D_RULES)}, got {rule!r}")
    if rule == "geometric_contrast" and contrast_reference is None:
        raise ValueError("evaluate.rule=geometric_contrast needs the clustered training shapes "
                         "as contrast_reference")
    res = predict_distinctiveness(net, points, reduce=reduce, device=device, centroids=centroids,
                                  keep_refined=masks is not None)
    res["d_single"] = res["d"]
    if masks is not None and (passes > 1 or smooth_k > 1):  # only scored against masks
        res["d"] = ensemble_distinctiveness(net, points, pools, points.shape[1], passes,
                                            smooth_k, reduce, device=device,
                                            centroids=centroids)
    res["d_network"] = res["d"]
    if contrast_reference is not None:
        if clusters is None:
            if centroids is None:
                raise ValueError("geometric_contrast needs the scored shapes' clusters or the "
                                 "cluster centroids")
            clusters = nearest_centroid(res["g"], centroids)
        res["clusters"] = np.asarray(clusters, dtype=np.int64)
        raw = geometric_contrast(points, res["clusters"], contrast_reference,
                                 contrast_reference_clusters, contrast_exclude)
        res["d_geometric_contrast"] = minmax_normalize(
            smooth_scores(points, raw, smooth_k)).astype(np.float32)
    res["d"] = res[f"d_{rule}"]
    metrics: dict[str, float] = {}
    if masks is not None:
        metrics[f"{prefix}gt_auroc"] = gt_auroc(res["d"], masks)
        for name in D_RULES:
            if f"d_{name}" in res:
                metrics[f"{prefix}gt_auroc_{name}"] = gt_auroc(res[f"d_{name}"], masks)
        metrics[f"{prefix}gt_auroc_single"] = gt_auroc(res["d_single"], masks)
        if labels is not None and class_names:
            for c, name in enumerate(class_names):  # per shape type: where d works, where not
                sel = np.asarray(labels) == c
                if sel.any() and masks[sel].any():
                    metrics[f"{prefix}gt_auroc_type_{name}"] = gt_auroc(res["d"][sel], masks[sel])
        refined_t = torch.from_numpy(res.pop("refined"))
        for name in RULES:
            if name == "contrast" and centroids is None:
                continue
            cent = None if centroids is None else torch.as_tensor(centroids)
            raw = raw_distinctiveness(refined_t, name, cent)
            metrics[f"{prefix}gt_auroc_{name}"] = gt_auroc(minmax_normalize(raw).numpy(), masks)
        if "spatial_weights" in res:
            metrics[f"{prefix}gt_auroc_spatial_attention"] = gt_auroc(res["spatial_weights"], masks)
        metrics[f"{prefix}curvature_auroc"] = gt_auroc(surface_variation(points, curvature_k), masks)
        rand = np.stack([random_importance(points.shape[1], i) for i in range(len(points))])
        metrics[f"{prefix}random_auroc"] = gt_auroc(rand, masks)
        if reference is not None:
            rarity = population_rarity(points, reference, reference_exclude)
            metrics[f"{prefix}rarity_auroc"] = gt_auroc(rarity, masks)
    return metrics, res


def final_report(
    net: torch.nn.Module,
    datamodule,
    assignments: np.ndarray,
    run_dir: str | Path,
    centroids: np.ndarray | None = None,
    reduce: str = "max",
    curvature_k: int = 16,
    device: str | torch.device = "cpu",
    passes: int = 1,
    smooth_k: int = 1,
    rule: str = "network",
    contrast_reference: np.ndarray | None = None,
) -> dict[str, float]:
    """Metrics of a finished run; writes ``distinctiveness.npz`` (training shapes) and, with a
    held-out set, ``distinctiveness_eval.npz`` (its points, d of each rule, masks) to run_dir.

    ``passes`` and ``smooth_k``: see :func:`distinctiveness_report`; the views are drawn from
    each shape's pre-sampled pool. ``rule`` picks d (:data:`D_RULES`); the geometric contrast
    compares against the training pools indexed by ``contrast_reference`` (e.g.
    :func:`~distinct.distinctiveness.select_reference` of the final clusters) and is computed
    whenever one is given; without it d is the network's.
    """
    train = datamodule.train_collection
    metrics: dict[str, float] = {}
    if train.has_labels:
        metrics.update(cluster_metrics(train.labels, assignments))
    points = datamodule.bank_set.all_points()
    masks = datamodule.bank_set.all_masks()
    assignments = np.asarray(assignments, dtype=np.int64)
    contrast: dict[str, np.ndarray] = {}
    exclude = None
    if contrast_reference is not None:
        keep = np.asarray(contrast_reference, dtype=np.int64)
        contrast = dict(contrast_reference=train.points[keep],
                        contrast_reference_clusters=assignments[keep])
        exclude = np.full(len(points), -1)  # each training shape leaves its own pool out
        exclude[keep] = np.arange(len(keep))
    elif rule == "geometric_contrast":  # report what we can rather than lose the run's end
        log.warning("evaluate.rule=geometric_contrast needs >= 2 populated clusters; the final "
                    "clustering has one, so d is the network's")
        rule = "network"
    metrics["d_rule"] = rule
    ensemble = dict(passes=passes, smooth_k=smooth_k, rule=rule, **contrast)
    m, res = distinctiveness_report(net, points, masks, reduce,
                                    curvature_k, device, prefix="train_", centroids=centroids,
                                    labels=train.labels, class_names=train.class_names,
                                    pools=train.points, reference=train.points,
                                    reference_exclude=np.arange(len(points)),
                                    clusters=assignments, contrast_exclude=exclude, **ensemble)
    metrics.update(m)
    arrays = {"points": points, "d": res["d"], "raw": res["raw"], "g": res["g"],
              "d_network": res["d_network"],
              "names": np.array(train.names), "clusters": np.asarray(assignments)}
    if "d_geometric_contrast" in res:
        arrays["d_geometric_contrast"] = res["d_geometric_contrast"]
    if train.labels is not None:
        arrays["labels"] = train.labels
    if masks is not None:
        arrays["gt_mask"] = masks
    np.savez_compressed(Path(run_dir) / "distinctiveness.npz", **arrays)
    if datamodule.eval_set is not None:
        ev = datamodule.eval_set
        m, res = distinctiveness_report(net, ev.all_points(), ev.all_masks(), reduce,
                                        curvature_k, device, centroids=centroids,
                                        labels=ev.collection.labels,
                                        class_names=ev.collection.class_names,
                                        pools=ev.collection.points, reference=train.points,
                                        **ensemble)
        metrics.update(m)
        held = {"points": ev.all_points(), "names": np.array(ev.collection.names),
                **{k: res[k] for k in ("d", "d_network", "d_geometric_contrast", "g",
                                       "clusters") if k in res}}
        if ev.collection.labels is not None:
            held["labels"] = ev.collection.labels
        if ev.all_masks() is not None:
            held["gt_mask"] = ev.all_masks()
        np.savez_compressed(Path(run_dir) / "distinctiveness_eval.npz", **held)
    return metrics
