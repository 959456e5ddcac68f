"""Which part of the read-out makes d spiky and seed-dependent on real shapes?

Scores ModelNet10 test shapes with one checkpoint under read-out variants (the paper's single
pass; channel reductions; the cluster-contrast read-out; neighbour smoothing of the scores or
of the features; rotated views; BatchNorm batch statistics; rank normalisation) and prints one
quality row per variant (:func:`distinct.evaluation.quality.quality_row`) with the agreement of
d when the same clouds are handed over y-up, beside curvature and random scores.

    python experiments/d_quality_causes.py --checkpoint pretrained/modelnet10_pointcnn_c10.ckpt \
        --shapes 100 --csv docs/results/d_quality_causes.csv
"""

from __future__ import annotations

import argparse
import csv
import platform
import time
from pathlib import Path

import numpy as np
import torch

from distinct.data.sources import load_h5
from distinct.detector import Detector
from distinct.evaluation.baselines import random_importance, surface_variation
from distinct.evaluation.quality import quality_row, rowwise_spearman

ROOT = Path(__file__).resolve().parents[1]


def machine() -> str:
    flags = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    model = next((ln.split(":", 1)[1].strip() for ln in flags.splitlines()
                  if ln.startswith("model name")), platform.processor())
    isa = "AMX" if "amx_bf16" in flags else "AVX-512" if "avx512f" in flags else "AVX2"
    return f"{model} ({isa}, {torch.get_num_threads()} threads)"


def report(rows: list[dict], row: dict) -> None:
    rows.append(row)
    print(" | ".join(str(v) for v in row.values()), flush=True)


def write_rows(path: str | None, rows: list[dict]) -> None:
    """The table as CSV with the machine on every row (nothing when ``path`` is None)."""
    if path and rows:
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=[*rows[0], "machine"])
            w.writeheader()
            w.writerows([{**r, "machine": machine()} for r in rows])


def batch_statistics(det: Detector):
    """Score with every BatchNorm normalising by the batch's own statistics (its running
    statistics set aside for the call)."""
    bns = [m for m in det.net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]

    def score(points, seed):
        saved = [(m.running_mean, m.running_var) for m in bns]
        for m in bns:  # without running statistics an eval-mode BatchNorm uses the batch's
            m.running_mean, m.running_var = None, None
        try:
            return det.predict_batch(points, seed=seed, rule="network", passes=1,
                                     smooth_k=1)["d"]
        finally:
            for m, (mean, var) in zip(bns, saved, strict=True):
                m.running_mean, m.running_var = mean, var
    return score


def feature_smoothed(det: Detector, k: int, reduce: str = "max"):
    """Average the refined features over each point's k nearest neighbours, then reduce."""
    from distinct.distinctiveness import raw_distinctiveness
    from distinct.ops import knn
    from distinct.scoring import normalize_d

    def score(points, seed):
        out = det.predict_batch(points, seed=seed, rule="network", passes=1, smooth_k=1,
                                keep_refined=True)
        cloud = torch.as_tensor(points, dtype=torch.float32)
        _, idx = knn(cloud, cloud, k)
        refined = torch.from_numpy(out["refined"])
        gathered = refined[torch.arange(len(points))[:, None, None], idx].mean(2)
        cent = None if det.centroids is None else torch.as_tensor(det.centroids)
        return normalize_d(raw_distinctiveness(gathered, reduce, cent)).numpy()
    return score


def with_contrast_reference(det: Detector, train_path: str) -> Detector:
    """The checkpoint with a geometric-contrast reference built from its own final
    assignments (64 training pools balanced over the clusters), as train.py stores one."""
    from distinct.distinctiveness import select_reference
    from distinct.scoring import Clustering

    assignments = det.clustering.assignments
    pools = load_h5(train_path, max_shapes=len(assignments)).points
    keep = select_reference(assignments, 64)
    clustering = Clustering(centroids=det.centroids, assignments=assignments,
                            reference_points=pools[keep], reference_clusters=assignments[keep])
    return Detector(det.net, det.num_points, clustering, det.settings, det.config)


def fresh_random():
    """Random scores drawn anew at every call (so no stability comes from a shared seed)."""
    calls = iter(range(10**9))

    def score(points, seed):
        call = next(calls)
        return np.stack([random_importance(points.shape[1], call * 100003 + i)
                         for i in range(len(points))])
    return score


def rank_normalised(score):
    def wrapped(points, seed):
        d = score(points, seed)
        return (np.argsort(np.argsort(d, axis=1), axis=1) / (d.shape[1] - 1)).astype(np.float32)
    return wrapped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "pretrained/modelnet10_pointcnn_c10.ckpt"))
    ap.add_argument("--data", default=str(ROOT.parent / "shared/data/modelnet10/test.h5"))
    ap.add_argument("--train-data", default=str(ROOT.parent / "shared/data/modelnet10/train.h5"))
    ap.add_argument("--shapes", type=int, default=100)
    ap.add_argument("--only", nargs="*", default=None, help="variant names to run")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--meshes", type=int, default=0,
                    help="also: per-vertex seed stability of predict() on this many test meshes")
    ap.add_argument("--mesh-csv", default=None)
    args = ap.parse_args()
    if args.meshes:
        mesh_table(args)
        return

    col = load_h5(args.data)
    pick = np.sort(np.random.default_rng(0).choice(len(col), args.shapes, replace=False))
    pools = col.points[pick]
    det = Detector.from_checkpoint(args.checkpoint, device="cpu")

    def network(**settings):
        base = dict(rule="network", passes=1, smooth_k=1, view_points=None, reduce="max",
                    temperature=0.0)
        base.update(settings)
        return lambda p, s: det.predict_batch(p, seed=s, **base)["d"]

    contrast = with_contrast_reference(det, args.train_data)
    variants = {
        "paper single pass (max)": network(),
        "reduce=top3": network(reduce="top3"),
        "reduce=l2": network(reduce="l2"),
        "reduce=mean": network(reduce="mean"),
        "smooth_k=16": network(smooth_k=16),
        "smooth_k=64": network(smooth_k=64),
        "passes=8 (rotations)": network(passes=8),
        "passes=8 smooth_k=16": network(passes=8, smooth_k=16),
        "passes=8 smooth_k=64": network(passes=8, smooth_k=64),
        "l2 passes=8 smooth_k=32": network(reduce="l2", passes=8, smooth_k=32),
        "mean passes=8 smooth_k=32": network(reduce="mean", passes=8, smooth_k=32),
        "mean passes=8 smooth_k=64": network(reduce="mean", passes=8, smooth_k=64),
        "reduce=contrast (CAM)": network(reduce="contrast"),
        "CAM smooth_k=64": network(reduce="contrast", smooth_k=64),
        "CAM passes=8 smooth_k=64": network(reduce="contrast", passes=8, smooth_k=64),
        "CAM soft (T=0.07) passes=8 smooth_k=64": network(reduce="contrast", passes=8,
                                                          smooth_k=64, temperature=0.07),
        "spatial attention": lambda p, s: det.predict_batch(
            p, seed=s, rule="network", passes=1, smooth_k=1)["spatial_weights"],
        "features smoothed k=16, max": feature_smoothed(det, 16),
        "features smoothed k=64, max": feature_smoothed(det, 64),
        "BatchNorm batch statistics": batch_statistics(det),
        "geometric contrast smooth_k=16": lambda p, s: contrast.predict_batch(
            p, seed=s, rule="geometric_contrast", passes=1, smooth_k=16)["d"],
        "rank-normalised single pass": rank_normalised(network()),
        "curvature (PCA, k=16)": lambda p, s: surface_variation(p, 16),
        "random": fresh_random(),
    }
    rows = []
    print(f"machine: {machine()}; {len(pick)} ModelNet10 test shapes, halves of "
          f"{pools.shape[1] // 2} points; checkpoint {args.checkpoint}")
    for name, score in variants.items():
        if args.only and name not in args.only:
            continue
        t0 = time.perf_counter()
        row, _, _ = quality_row(score, pools, up_axis=2, seed=0)
        # the same clouds handed over y-up (a wrong up axis): agreement with the z-up d
        halves = pools[:, : pools.shape[1] // 2]
        row["y_up_agreement"] = float(rowwise_spearman(
            score(halves, 0), score(halves[..., [0, 2, 1]], 0)).mean())
        row = {"variant": name, **{k: round(v, 4) for k, v in row.items()},
               "time_s": round(time.perf_counter() - t0, 1)}
        report(rows, row)
    write_rows(args.csv, rows)


MESH_VARIANTS = {
    "paper single pass, 1 sampling": dict(rule="network", reduce="max", passes=1, smooth_k=1,
                                          view_points=None),
    "CAM passes=8 smooth_k=64, 1 sampling": dict(rule="network", reduce="contrast", passes=8,
                                                 smooth_k=64, temperature=0.0),
    "CAM passes=2 smooth_k=64, 4 samplings": dict(rule="network", reduce="contrast", passes=2,
                                                  smooth_k=64, samplings=4, temperature=0.0),
    "CAM passes=1 smooth_k=64, 8 samplings": dict(rule="network", reduce="contrast", passes=1,
                                                  smooth_k=64, samplings=8, temperature=0.0),
    "CAM soft (T=0.07) passes=8 smooth_k=64, 1 sampling": dict(
        rule="network", reduce="contrast", passes=8, smooth_k=64, temperature=0.07),
    "CAM soft (T=0.07) passes=1 smooth_k=64, 8 samplings": dict(
        rule="network", reduce="contrast", passes=1, smooth_k=64, temperature=0.07,
        samplings=8),
    "max passes=1 smooth_k=64, 8 samplings": dict(rule="network", reduce="max", passes=1,
                                                  smooth_k=64, samplings=8),
}


def mesh_table(args) -> None:
    """predict() twice per mesh with another sampling seed: Spearman of vertex_d."""
    import trimesh

    from distinct.evaluation.quality import mesh_seed_stability, peak_fraction

    files = sorted((Path(args.data).parent / "meshes").glob("*/test/*.off"))[: args.meshes]
    meshes = [trimesh.load(f, process=False) for f in files]
    det = Detector.from_checkpoint(args.checkpoint, device="cpu")
    rows = []
    print(f"machine: {machine()}; {len(meshes)} ModelNet10 test meshes; {args.checkpoint}")
    for name, kwargs in MESH_VARIANTS.items():
        if args.only and name not in args.only:
            continue
        t0 = time.perf_counter()
        kept = []

        def predict(mesh, seed, kw=kwargs, kept=kept):
            d = det.predict(mesh, seed=seed, **kw).vertex_d
            kept.append(d)
            return d

        stab = mesh_seed_stability(predict, meshes)
        row = {"variant": name, "mesh_seed_stability": round(float(stab.mean()), 4),
               "min": round(float(stab.min()), 4),
               "vertex_peak_fraction": round(float(np.mean([peak_fraction(d[None])
                                                              for d in kept])), 4),
               "time_s": round(time.perf_counter() - t0, 1)}
        report(rows, row)
    write_rows(args.mesh_csv, rows)


if __name__ == "__main__":
    main()
