"""Metrics: clusters vs labels (NMI, ARI, Hungarian accuracy) and d vs ground-truth masks."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.stats import rankdata
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score


def hungarian_accuracy(labels: np.ndarray, clusters: np.ndarray) -> float:
    """Accuracy of the best one-to-one mapping of clusters to labels."""
    labels, clusters = np.asarray(labels), np.asarray(clusters)
    lab_ids, lab = np.unique(labels, return_inverse=True)
    clu_ids, clu = np.unique(clusters, return_inverse=True)
    table = np.zeros((len(clu_ids), len(lab_ids)), dtype=np.int64)
    np.add.at(table, (clu, lab), 1)
    rows, cols = linear_sum_assignment(-table)
    return float(table[rows, cols].sum() / len(labels))


def cluster_metrics(labels: np.ndarray, clusters: np.ndarray) -> dict[str, float]:
    """NMI, ARI and Hungarian accuracy of a clustering against class labels."""
    return {
        "nmi": float(normalized_mutual_info_score(labels, clusters)),
        "ari": float(adjusted_rand_score(labels, clusters)),
        "cluster_acc": hungarian_accuracy(labels, clusters),
    }


def per_shape_auroc(scores: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """AUROC of per-point scores against a per-point boolean mask, one value per shape.

    Args:
        scores: (S, P) per-point scores (higher = predicted more distinctive).
        masks: (S, P) bool ground truth.
    Returns:
        (S,) float, NaN for shapes whose mask is all False or all True (AUROC undefined).
    """
    scores, masks = np.asarray(scores, dtype=np.float64), np.asarray(masks, dtype=bool)
    if scores.shape != masks.shape:
        raise ValueError(f"scores {scores.shape} and masks {masks.shape} differ in shape")
    # Mann-Whitney U with average ranks for ties, vectorised over shapes
    ranks = rankdata(scores, axis=-1)
    n_pos = masks.sum(axis=-1)
    n_neg = masks.shape[-1] - n_pos
    u = (ranks * masks).sum(axis=-1) - n_pos * (n_pos + 1) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        auc = u / (n_pos * n_neg)
    return np.where((n_pos > 0) & (n_neg > 0), auc, np.nan)


def gt_auroc(scores: np.ndarray, masks: np.ndarray) -> float:
    """Mean per-shape AUROC over the shapes whose mask has both classes (NaN if none)."""
    per_shape = per_shape_auroc(scores, masks)
    valid = per_shape[~np.isnan(per_shape)]
    return float(valid.mean()) if len(valid) else float("nan")
