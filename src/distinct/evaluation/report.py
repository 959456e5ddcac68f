"""End-of-training report: distinctiveness of the training and held-out shapes, and metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from distinct.distinctiveness import (
    RULES,
    ensemble_distinctiveness,
    minmax_normalize,
    predict_distinctiveness,
    raw_distinctiveness,
)
from distinct.evaluation.baselines import (
    population_rarity,
    random_importance,
    surface_variation,
)
from distinct.evaluation.metrics import cluster_metrics, gt_auroc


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
) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Score (S, N, 3) clouds; with ground-truth masks also AUROC of d and of the baselines.

    ``d`` is :func:`ensemble_distinctiveness` (``passes`` rotated views drawn from ``pools``,
    smoothed over ``smooth_k`` neighbours) where ground-truth ``masks`` are given, else the
    single pass; ``passes=1, smooth_k=1`` is the paper's single pass. Returns ``(metrics, arrays)``; ``metrics`` has ``{prefix}gt_auroc`` of that d,
    ``{prefix}gt_auroc_single`` of the single pass, ``{prefix}gt_auroc_<r>`` for every reduce
    rule (single pass), the spatial attention weights, PCA surface variation (k =
    ``curvature_k``) and random scores on the same points.
    """
    res = predict_distinctiveness(net, points, reduce=reduce, device=device, centroids=centroids,
                                  keep_refined=masks is not None)
    res["d_single"] = res["d"]
    if masks is not None and (passes > 1 or smooth_k > 1):  # only scored against masks
        res["d"] = ensemble_distinctiveness(net, points, pools, points.shape[1], passes,
                                            smooth_k, reduce, device=device,
                                            centroids=centroids)
    metrics: dict[str, float] = {}
    if masks is not None:
        metrics[f"{prefix}gt_auroc"] = gt_auroc(res["d"], masks)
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
) -> dict[str, float]:
    """Metrics of a finished run; writes ``distinctiveness.npz`` (training shapes) to run_dir.

    ``passes`` and ``smooth_k``: see :func:`distinctiveness_report`; the views are drawn from
    each shape's pre-sampled pool.
    """
    train = datamodule.train_collection
    metrics: dict[str, float] = {}
    if train.has_labels:
        metrics.update(cluster_metrics(train.labels, assignments))
    points = datamodule.bank_set.all_points()
    masks = datamodule.bank_set.all_masks()
    ensemble = dict(passes=passes, smooth_k=smooth_k)
    m, res = distinctiveness_report(net, points, masks, reduce,
                                    curvature_k, device, prefix="train_", centroids=centroids,
                                    labels=train.labels, class_names=train.class_names,
                                    pools=train.points, reference=train.points,
                                    reference_exclude=np.arange(len(points)), **ensemble)
    metrics.update(m)
    arrays = {"points": points, "d": res["d"], "raw": res["raw"], "g": res["g"],
              "names": np.array(train.names), "clusters": np.asarray(assignments)}
    if train.labels is not None:
        arrays["labels"] = train.labels
    if masks is not None:
        arrays["gt_mask"] = masks
    np.savez_compressed(Path(run_dir) / "distinctiveness.npz", **arrays)
    if datamodule.eval_set is not None:
        ev = datamodule.eval_set
        m, _ = distinctiveness_report(net, ev.all_points(), ev.all_masks(), reduce, curvature_k,
                                      device, centroids=centroids,
                                      labels=ev.collection.labels,
                                      class_names=ev.collection.class_names,
                                      pools=ev.collection.points, reference=train.points,
                                      **ensemble)
        metrics.update(m)
    return metrics
