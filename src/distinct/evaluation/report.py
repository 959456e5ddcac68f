"""End-of-training report: distinctiveness of the training and held-out shapes, and metrics."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch

from distinct.distinctiveness import D_RULES, RULES
from distinct.evaluation.baselines import (
    population_rarity,
    random_importance,
    surface_variation,
)
from distinct.evaluation.metrics import cluster_metrics, gt_auroc
from distinct.evaluation.quality import quality_row
from distinct.scoring import Scorer

log = logging.getLogger(__name__)


@torch.no_grad()
def distinctiveness_report(
    scorer: Scorer,
    points: np.ndarray,
    masks: np.ndarray | None,
    pools: np.ndarray | None = None,
    clusters: np.ndarray | None = None,
    exclude: np.ndarray | None = None,
    curvature_k: int = 16,
    prefix: str = "",
    labels: np.ndarray | None = None,
    class_names: list[str] | None = None,
    reference: np.ndarray | None = None,
    reference_exclude: np.ndarray | None = None,
) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Score (S, N, 3) clouds with ``scorer`` (its settings' rule, views drawn from
    ``pools``); with ground-truth masks also the AUROC of d, of the other rule, of the paper's
    single pass and of the baselines.

    ``clusters`` / ``exclude``: the scored shapes' clusters and own reference copies for the
    geometric contrast (see :meth:`~distinct.scoring.Scorer.score`).

    Returns ``(metrics, arrays)``; ``arrays`` is the scorer's output (``d``, ``raw``, ``g``,
    ``d_network``, ``clusters``, ...) plus ``d_<rule>`` for each rule computed; ``metrics``
    has ``{prefix}gt_auroc`` of d, ``{prefix}gt_auroc_network`` / ``_geometric_contrast`` of
    each rule, ``{prefix}gt_auroc_single`` of the network's single pass,
    ``{prefix}gt_auroc_<r>`` for every channel reduction (single pass), the spatial attention
    weights, PCA surface variation (k = ``curvature_k``), random scores and population
    rarity on the same points.
    """
    # with masks, every rule the checkpoint allows is scored, for comparison
    res = scorer.score(points, pools, clusters=clusters, exclude=exclude,
                       all_rules=masks is not None)
    metrics: dict[str, float] = {}
    if masks is None:
        return metrics, res
    single = scorer.score_reductions(points)  # the paper's single pass, every reduction
    res["d_single"] = single["d"]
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
    for name in RULES:
        if f"d_{name}" in single:
            metrics[f"{prefix}gt_auroc_{name}"] = gt_auroc(single[f"d_{name}"], masks)
    if "spatial_weights" in single:
        metrics[f"{prefix}gt_auroc_spatial_attention"] = gt_auroc(single["spatial_weights"],
                                                                  masks)
    metrics[f"{prefix}curvature_auroc"] = gt_auroc(surface_variation(points, curvature_k), masks)
    rand = np.stack([random_importance(points.shape[1], i) for i in range(len(points))])
    metrics[f"{prefix}random_auroc"] = gt_auroc(rand, masks)
    if reference is not None:
        rarity = population_rarity(points, reference, reference_exclude)
        metrics[f"{prefix}rarity_auroc"] = gt_auroc(rarity, masks)
    return metrics, res


def final_report(
    scorer: Scorer,
    datamodule,
    run_dir: str | Path,
    curvature_k: int = 16,
    reference_index: np.ndarray | None = None,
    quality_shapes: int = 32,
) -> dict[str, float]:
    """Metrics of a finished run; writes ``distinctiveness.npz`` (training shapes) and, with a
    held-out set, ``distinctiveness_eval.npz`` (its points, d of each rule, masks) to run_dir.

    ``scorer`` carries the network, the final clustering (its ``assignments`` are the
    training shapes' clusters) and the run's d settings; the views are drawn from each
    shape's pre-sampled pool. ``reference_index``: which training pools are the geometric
    contrast's reference (each training shape leaves its own copy out). The label-free
    quality of d (:func:`~distinct.evaluation.quality.quality_row`: ``d_seed_stability``,
    ``d_rotation_stability``, ``d_peak_fraction``) is measured on the first
    ``quality_shapes`` held-out shapes (training shapes without a held-out set).
    """
    train = datamodule.train_collection
    clustering = scorer.clustering
    assignments = np.asarray(clustering.assignments, dtype=np.int64)
    metrics: dict[str, float] = {}
    if train.has_labels:
        metrics.update(cluster_metrics(train.labels, assignments))
    points = datamodule.bank_set.all_points()
    masks = datamodule.bank_set.all_masks()
    exclude = None
    if reference_index is not None:
        exclude = np.full(len(points), -1)
        exclude[np.asarray(reference_index, dtype=np.int64)] = np.arange(len(reference_index))
    metrics["d_rule"] = scorer.settings.rule
    m, res = distinctiveness_report(scorer, points, masks, pools=train.points,
                                    clusters=assignments, exclude=exclude,
                                    curvature_k=curvature_k, prefix="train_",
                                    labels=train.labels, class_names=train.class_names,
                                    reference=train.points,
                                    reference_exclude=np.arange(len(points)))
    metrics.update(m)
    arrays = {"points": points, "names": np.array(train.names), "clusters": assignments,
              **{k: res[k] for k in ("d", "raw", "g", "d_network", "d_geometric_contrast")
                 if k in res}}
    if train.labels is not None:
        arrays["labels"] = train.labels
    if masks is not None:
        arrays["gt_mask"] = masks
    np.savez_compressed(Path(run_dir) / "distinctiveness.npz", **arrays)
    if datamodule.eval_set is not None:
        ev = datamodule.eval_set
        m, res = distinctiveness_report(scorer, ev.all_points(), ev.all_masks(),
                                        pools=ev.collection.points, curvature_k=curvature_k,
                                        labels=ev.collection.labels,
                                        class_names=ev.collection.class_names,
                                        reference=train.points)
        metrics.update(m)
        held = {"points": ev.all_points(), "names": np.array(ev.collection.names),
                **{k: res[k] for k in ("d", "raw", "d_network", "d_geometric_contrast", "g",
                                       "clusters") if k in res}}
        if ev.collection.labels is not None:
            held["labels"] = ev.collection.labels
        if ev.all_masks() is not None:
            held["gt_mask"] = ev.all_masks()
        np.savez_compressed(Path(run_dir) / "distinctiveness_eval.npz", **held)
    if quality_shapes > 0:
        pools = (datamodule.eval_set.collection if datamodule.eval_set is not None
                 else train).points[:quality_shapes]
        row, _, _ = quality_row(lambda p, s: scorer.score(p, seed=s)["d"], pools,
                                scorer.settings.up_axis)
        metrics.update({f"d_{k}": v for k, v in row.items()})
    return metrics
