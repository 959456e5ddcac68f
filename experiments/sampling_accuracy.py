"""Adaptive vs uniform Poisson-disk sampling on ModelNet10 test: coverage and accuracy.

    python experiments/sampling_accuracy.py --checkpoint <modelnet10 last.ckpt> \\
        [--classifier-ckpt outputs/classifier/<run>/checkpoints/last.ckpt] [--max-shapes 300]

For n in {512, 256, 128, 64}: the 2,048-point test clouds are the candidate sets (a
stratified random subset with --max-shapes), and the 50 test meshes of
shared/data/modelnet10/meshes are sampled densely (--mesh-candidates) as candidates. Each
candidate set is sampled three ways: adaptive Poisson-disk (d of the checkpoint,
--strength), uniform Poisson-disk (same code, strength 0) and uniformly random points.

Reported per method and n:
- coverage: share of samples on high-d candidates (d > 0.5), mean d, mean minimum spacing,
  mean covering radius (largest candidate-to-sample distance);
- accuracy of a classifier on the samples, when ``--classifier module:factory`` names a
  zero-argument factory returning ``classify(points (B, n, 3) float32) -> logits (B, C)``
  with classes in the order of shape_names.txt (the reference supervised PointNet of the
  evaluation work plugs in here);
- a clearly labelled proxy ("cluster proxy"): the checkpoint's own unsupervised classifier,
  as in the paper's Fig. 12 ("classification accuracy using our unsupervised network"):
  logits = g . cluster centroids, clusters mapped to classes once by the Hungarian matching
  on the full 2,048-point clouds. It shares the network that produced d, so it favours the
  adaptive samples by construction to an unknown degree; it is not the reference classifier.
"""

from __future__ import annotations

import argparse
import importlib
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from distinct.apps.io import predict_points
from distinct.apps.sampling import coverage_stats, poisson_disk_sample
from distinct.data.sources import load_h5, load_mesh_folder
from distinct.detector import Detector

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "modelnet10"
Classifier = Callable[[np.ndarray], np.ndarray]  # (B, n, 3) -> (B, C) logits


def load_classifier(spec: str) -> Classifier:
    """``package.module:factory`` -> ``factory()``."""
    module, _, attr = spec.partition(":")
    if not attr:
        raise ValueError(f"--classifier {spec!r}: expected module:factory")
    return getattr(importlib.import_module(module), attr)()


def reference_classifier(ckpt: str) -> Classifier:
    """The supervised PointNet of the evaluation suite (``experiment=classifier``)."""
    import torch

    from distinct.classifier import load_classifier as load_reference

    net = load_reference(ckpt)

    @torch.no_grad()
    def classify(points: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(np.asarray(points, dtype=np.float32))
        return torch.cat([net(x[i:i + 64]) for i in range(0, len(x), 64)]).numpy()

    return classify


def cluster_proxy(det: Detector, full_clouds: np.ndarray, labels: np.ndarray
                  ) -> tuple[Classifier, float]:
    """The detector's clusters as a classifier (mapped to classes on the full clouds)."""
    if det.centroids is None:
        raise ValueError("the checkpoint stores no cluster centroids")
    centroids = np.asarray(det.centroids)

    def clusters(points: np.ndarray) -> np.ndarray:
        return det.predict_batch(points, batch_size=64)["g"] @ centroids.T

    full = clusters(full_clouds).argmax(1)
    table = np.zeros((len(centroids), labels.max() + 1))
    np.add.at(table, (full, labels), 1)
    rows, cols = linear_sum_assignment(-table)
    mapping = np.zeros(len(centroids), dtype=np.int64)
    mapping[rows] = cols
    num_classes = labels.max() + 1

    def classify(points: np.ndarray) -> np.ndarray:
        return np.eye(num_classes)[mapping[clusters(points).argmax(1)]]

    return classify, float((mapping[full] == labels).mean())


def stratified(labels: np.ndarray, count: int | None, seed: int = 0) -> np.ndarray:
    """Indices of about ``count`` shapes in class proportion (all when None)."""
    if count is None or count >= len(labels):
        return np.arange(len(labels))
    rng = np.random.default_rng(seed)
    keep = [rng.permutation(np.flatnonzero(labels == c))[: max(1, round(count * np.mean(
        labels == c)))] for c in np.unique(labels)]
    return np.sort(np.concatenate(keep))


def sample_all(candidates: np.ndarray, d: np.ndarray, sizes, strength: float, seed: int = 0
               ) -> tuple[dict, dict]:
    """Samples and coverage statistics of every method and size for a set of shapes."""
    methods = {"adaptive": strength, "uniform": 0.0}
    samples = {(m, n): [] for m in (*methods, "random") for n in sizes}
    stats = {(m, n): [] for m in (*methods, "random") for n in sizes}
    rng = np.random.default_rng(seed)
    for s, (pts, dd) in enumerate(zip(candidates, d, strict=True)):
        for n in sizes:
            picks = {m: poisson_disk_sample(pts, n, dd, st, seed=seed + s).indices
                     for m, st in methods.items()}
            picks["random"] = np.sort(rng.choice(len(pts), n, replace=False))
            for m, idx in picks.items():
                samples[(m, n)].append(pts[idx])
                stats[(m, n)].append(coverage_stats(pts, dd, idx))
    summary = {k: {f: float(np.mean([s[f] for s in v])) for f in v[0]} for k, v in stats.items()}
    return {k: np.stack(v).astype(np.float32) for k, v in samples.items()}, summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", default=str(DATA / "test.h5"))
    ap.add_argument("--meshes", default=str(DATA / "meshes"), help="'' skips the meshes")
    ap.add_argument("--sizes", type=int, nargs="+", default=[512, 256, 128, 64])
    ap.add_argument("--strength", type=float, default=0.6)
    ap.add_argument("--max-shapes", type=int, default=None)
    ap.add_argument("--mesh-candidates", type=int, default=4096)
    ap.add_argument("--classifier", default=None, help="module:factory (see the docstring)")
    ap.add_argument("--classifier-ckpt", default=None,
                    help="the reference classifier: last.ckpt of "
                         "`python train.py experiment=classifier data=modelnet10`")
    ap.add_argument("--no-proxy", action="store_true")
    ap.add_argument("--out", default="outputs/experiments/sampling_accuracy.json")
    args = ap.parse_args()

    t0 = time.perf_counter()
    det = Detector.from_checkpoint(args.checkpoint, device="cpu")
    test = load_h5(args.data)
    keep = stratified(test.labels, args.max_shapes)
    sets = {"test clouds (2,048 candidates)": (test.points[keep], test.labels[keep])}
    if args.meshes:
        meshes = load_mesh_folder(args.meshes, pool_size=args.mesh_candidates, split="test",
                                  cache_dir=None)
        mesh_labels = np.array([test.class_names.index(meshes.class_names[i])
                                for i in meshes.labels])
        sets[f"test meshes ({args.mesh_candidates} candidates)"] = (meshes.points, mesh_labels)

    classifiers: dict[str, Classifier] = {}
    if args.classifier:
        classifiers["reference classifier"] = load_classifier(args.classifier)
    if args.classifier_ckpt:
        classifiers["reference classifier"] = reference_classifier(args.classifier_ckpt)
    report: dict = {"checkpoint": args.checkpoint, "strength": args.strength, "sets": {}}
    for set_name, (cands, labels) in sets.items():
        t1 = time.perf_counter()
        d = np.stack([predict_points(det, c) for c in cands])
        samples, coverage = sample_all(cands, d, args.sizes, args.strength)
        entry = {"num_shapes": len(cands), "coverage": {f"{m} n={n}": v
                                                        for (m, n), v in coverage.items()}}
        clf = dict(classifiers)
        if not args.no_proxy:
            proxy, full_acc = cluster_proxy(det, cands, labels)
            clf["cluster proxy"] = proxy
            entry["cluster proxy accuracy on all candidates"] = full_acc
        entry["accuracy"] = {
            name: {f"{m} n={n}": float((c(x).argmax(1) == labels).mean())
                   for (m, n), x in samples.items()} for name, c in clf.items()}
        entry["time_s"] = round(time.perf_counter() - t1, 1)
        report["sets"][set_name] = entry
        print(f"\n## {set_name}: {len(cands)} shapes, strength {args.strength}, "
              f"{entry['time_s']} s\n")
        print("| n | method | high-d share | mean d | min spacing | covering radius | "
              + " | ".join(f"acc ({k})" for k in clf) + " |")
        print("|---|---|---|---|---|---|" + "---|" * len(clf))
        for n in args.sizes:
            for m in ("adaptive", "uniform", "random"):
                c = coverage[(m, n)]
                accs = " | ".join(f"{entry['accuracy'][k][f'{m} n={n}']:.3f}" for k in clf)
                print(f"| {n} | {m} | {c['high_d_fraction']:.3f} | {c['mean_d']:.3f} | "
                      f"{c['min_spacing']:.4f} | {c['covering_radius']:.4f} | {accs} |")
        if "cluster proxy accuracy on all candidates" in entry:
            print(f"\ncluster proxy on all candidates: "
                  f"{entry['cluster proxy accuracy on all candidates']:.3f}")
    report["wall_time_s"] = round(time.perf_counter() - t0, 1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2))
    print(f"\ntotal {report['wall_time_s']} s; written {out}")


if __name__ == "__main__":
    main()
