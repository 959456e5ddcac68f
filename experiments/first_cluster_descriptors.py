"""Which training-free descriptor gives a folder its types before any training?

Reads the ``<family>/train`` folders that ``experiments/own_collection.py`` writes, puts every
shape in the unit sphere (as ``preset=meshes`` does) and clusters it with each descriptor:
occupancy grids (resolution, blur, PCA width; :mod:`distinct.descriptors`) with Ward, and
pairwise point-set distances (Chamfer, 95th-percentile and Hausdorff, on 512 points) with
average linkage. Prints NMI against the folder names and the silhouette of the clusters in
the descriptor space, one row per descriptor.

    python experiments/first_cluster_descriptors.py --csv docs/results/first_cluster_descriptors.csv
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
from sklearn.cluster import AgglomerativeClustering
from sklearn.metrics import normalized_mutual_info_score, silhouette_score

from distinct.clustering import agglomerative, bank_silhouette
from distinct.data.sources import load_mesh_folder, normalize_unit_sphere
from distinct.descriptors import occupancy_embedding
from distinct.distinctiveness import reference_distances

FAMILIES = {"airplanes": 2, "airplanes_two": 2, "tails": 2, "synthetic_mix": 4}


def grid_rows(data: dict) -> list[dict]:
    variants: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        f"occupancy {r}^3 blur {s} PCA {d}": (
            lambda p, r=r, s=s, d=d: occupancy_embedding(p, r, s, d))
        for r, s, d in [(16, 0.7, 32), (8, 0.5, 32), (12, 0.7, 32), (24, 0.7, 32), (32, 0.5, 32),
                        (32, 1.0, 32), (16, 0.0, 32), (16, 0.7, 4), (16, 0.7, 8), (16, 0.7, 16),
                        (16, 0.7, 64)]}
    rows = []
    for name, embed in variants.items():
        for family, (points, labels, k) in data.items():
            z = embed(points)
            assign = agglomerative(z, k)
            rows.append({"descriptor": name, "family": family,
                         "nmi": normalized_mutual_info_score(labels, assign),
                         "silhouette": bank_silhouette(z, assign, metric="euclidean")})
    return rows


def distance_rows(data: dict, num_points: int = 512) -> list[dict]:
    rows = []
    for family, (points, labels, k) in data.items():
        pts = points[:, :num_points]
        dist = np.zeros((3, len(pts), len(pts)))  # [statistic, from shape i, to shape j]
        for j, d in reference_distances(pts, pts):  # d (S, N): to shape j's nearest point
            dist[:, :, j] = d.mean(axis=1), np.percentile(d, 95, axis=1), d.max(axis=1)
        for m, name in enumerate(("Chamfer", "95th-percentile distance", "Hausdorff")):
            sym = (dist[m] + dist[m].T) / 2 if m == 0 else np.maximum(dist[m], dist[m].T)
            assign = AgglomerativeClustering(n_clusters=k, metric="precomputed",
                                             linkage="average").fit_predict(sym)
            rows.append({"descriptor": f"{name}, average linkage", "family": family,
                         "nmi": normalized_mutual_info_score(labels, assign),
                         "silhouette": silhouette_score(sym, assign, metric="precomputed")})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path.home() / ".cache/distinct-runs/own")
    ap.add_argument("--csv", type=Path, default=None)
    args = ap.parse_args()
    data = {}
    for family, k in FAMILIES.items():
        col = load_mesh_folder(args.root / family / "train")
        points = np.stack([normalize_unit_sphere(p) for p in col.points])
        data[family] = (points, np.asarray(col.labels), k)
    rows = grid_rows(data) + distance_rows(data)
    for descriptor in dict.fromkeys(r["descriptor"] for r in rows):
        cells = [f"{r['family']} {r['nmi']:.2f} / {r['silhouette']:.2f}"
                 for r in rows if r["descriptor"] == descriptor]
        print(f"{descriptor:42s} " + "  ".join(cells), flush=True)
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=["descriptor", "family", "nmi", "silhouette"])
            writer.writeheader()
            writer.writerows({**r, "nmi": round(r["nmi"], 4),
                              "silhouette": round(r["silhouette"], 4)} for r in rows)


if __name__ == "__main__":
    main()
