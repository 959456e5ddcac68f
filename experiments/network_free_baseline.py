"""A network-free reference for the synthetic pairs: Chamfer clustering + geometric contrast.

    python experiments/network_free_baseline.py [--pairs airplanes tails] [--seeds 0 1 2]

For each pair and seed: the training shapes of ``python train.py data=<pair> seed=<s>``
(64 pools of 2,048 points, the family's frame) are clustered by spectral clustering on their
symmetric mean Chamfer distances (1,024 points each, Gaussian affinity with the median
distance as bandwidth, C = 2); each of the 32 held-out shapes joins the cluster with the
smaller mean Chamfer distance; d is :func:`distinct.distinctiveness.geometric_contrast`
against the clustered training pools, smoothed over 16 neighbours, scored like
``train.py``'s report (gt_auroc on the same fixed 1,024-point held-out clouds). Prints one
JSON line per run: NMI of the training clusters vs the types, gt_auroc of the contrast,
and of population rarity. No network is involved: this is what geometry alone does.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.spatial import cKDTree
from sklearn.cluster import SpectralClustering
from sklearn.metrics import normalized_mutual_info_score

from distinct.data.sources import load_synthetic
from distinct.data.triplets import FixedSampleDataset
from distinct.distinctiveness import geometric_contrast, smooth_scores
from distinct.evaluation.baselines import population_rarity
from distinct.evaluation.metrics import gt_auroc
from distinct.scoring import normalize_d


def chamfer_to(clouds: np.ndarray, others: np.ndarray) -> np.ndarray:
    """(A, B) mean distance from each point of ``clouds[a]`` to its nearest in ``others[b]``."""
    trees = [cKDTree(o) for o in others]
    return np.array([[t.query(c)[0].mean() for t in trees] for c in clouds])


def run(pair: str, seed: int, num_shapes: int = 64, num_eval: int = 32,
        num_points: int = 1024, pool_size: int = 2048) -> dict:
    """One pair and seed; the defaults are those of ``python train.py data=<pair>``."""
    t0 = time.perf_counter()
    train = load_synthetic(pair, num_shapes, pool_size, seed=seed)
    held = load_synthetic(pair, num_eval, pool_size, seed=100000)
    sub = train.points[:, :num_points]
    d = chamfer_to(sub, sub)
    sym = (d + d.T) / 2
    affinity = np.exp(-(sym / np.median(sym[sym > 0])) ** 2)
    clusters = SpectralClustering(2, affinity="precomputed",
                                  random_state=seed).fit_predict(affinity)
    evalset = FixedSampleDataset(held, num_points, seed)
    points, masks = evalset.all_points(), evalset.all_masks()
    to_train = chamfer_to(points, sub)
    held_clusters = np.argmin([to_train[:, clusters == c].mean(axis=1) for c in (0, 1)], axis=0)
    raw = geometric_contrast(points, held_clusters, train.points, clusters)
    contrast = normalize_d(smooth_scores(points, raw, 16))
    return {"pair": pair, "seed": seed,
            "nmi": round(float(normalized_mutual_info_score(train.labels, clusters)), 3),
            "gt_auroc_geometric_contrast": round(gt_auroc(contrast, masks), 3),
            "rarity_auroc": round(gt_auroc(population_rarity(points, train.points), masks), 3),
            "seconds": round(time.perf_counter() - t0, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", nargs="+", default=["airplanes", "airplanes_two", "tails"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    args = parser.parse_args()
    for pair in args.pairs:
        for seed in args.seeds:
            print(json.dumps(run(pair, seed)), flush=True)


if __name__ == "__main__":
    main()
