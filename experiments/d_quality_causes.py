"""Which part of the read-out makes d spiky and seed-dependent on real shapes?

Scores ModelNet10 test shapes with one checkpoint under read-out variants (the paper's single
pass; channel reductions; neighbour smoothing; rotated views; BatchNorm batch statistics;
robust normalisation; a wrong up axis) and prints one quality row per variant
(:func:`distinct.evaluation.quality.quality_row`) beside curvature and random scores.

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
from distinct.evaluation.quality import quality_row

ROOT = Path(__file__).resolve().parents[1]


def machine() -> str:
    flags = Path("/proc/cpuinfo").read_text() if Path("/proc/cpuinfo").exists() else ""
    model = next((ln.split(":", 1)[1].strip() for ln in flags.splitlines()
                  if ln.startswith("model name")), platform.processor())
    isa = "AMX" if "amx_bf16" in flags else "AVX-512" if "avx512f" in flags else "AVX2"
    return f"{model} ({isa}, {torch.get_num_threads()} threads)"


def batch_statistics(det: Detector):
    """Score with BatchNorm in training mode (each batch's own statistics), restoring the
    running statistics afterwards."""
    def score(points, seed):
        bns = [m for m in det.net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
        saved = [(m.running_mean.clone(), m.running_var.clone(), m.momentum) for m in bns]
        forward = det.scorer._forward

        def train_mode_forward(clouds, reduce, keep):
            for m in bns:
                m.train()
                m.momentum = 0.0
            try:
                return forward(clouds, reduce, keep)
            finally:
                for m, (mean, var, mom) in zip(bns, saved, strict=True):
                    m.running_mean.copy_(mean)
                    m.running_var.copy_(var)
                    m.momentum = mom
                    m.eval()

        det.scorer._forward = train_mode_forward
        try:
            return det.predict_batch(points, seed=seed, rule="network")["d"]
        finally:
            det.scorer._forward = forward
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
    ap.add_argument("--shapes", type=int, default=100)
    ap.add_argument("--only", nargs="*", default=None, help="variant names to run")
    ap.add_argument("--csv", default=None)
    args = ap.parse_args()

    col = load_h5(args.data)
    pick = np.sort(np.random.default_rng(0).choice(len(col), args.shapes, replace=False))
    pools = col.points[pick]
    det = Detector.from_checkpoint(args.checkpoint, device="cpu")

    def network(**settings):
        base = dict(rule="network", passes=1, smooth_k=1, view_points=None, reduce="max")
        base.update(settings)
        return lambda p, s: det.predict_batch(p, seed=s, **base)["d"]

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
        "BatchNorm batch statistics": batch_statistics(det),
        "rank-normalised single pass": rank_normalised(network()),
        "y-up input (wrong axis)": lambda p, s: det.predict_batch(
            p[..., [0, 2, 1]], seed=s, rule="network", passes=1, smooth_k=1)["d"],
        "curvature (PCA, k=16)": lambda p, s: surface_variation(p, 16),
        "random": lambda p, s: np.stack([random_importance(p.shape[1], s * 100000 + i)
                                         for i in range(len(p))]),
    }
    rows = []
    print(f"machine: {machine()}; {len(pick)} ModelNet10 test shapes, halves of "
          f"{pools.shape[1] // 2} points; checkpoint {args.checkpoint}")
    for name, score in variants.items():
        if args.only and name not in args.only:
            continue
        t0 = time.perf_counter()
        row, _, _ = quality_row(score, pools, up_axis=2, seed=0)
        row = {"variant": name, **{k: round(v, 4) for k, v in row.items()},
               "time_s": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        print(" | ".join(str(v) for v in row.values()), flush=True)
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=[*rows[0], "machine"])
            w.writeheader()
            w.writerows([{**r, "machine": machine()} for r in rows])


if __name__ == "__main__":
    main()
