"""Does bf16 inference give the same distinctiveness as float32?  And how much faster is it?

    python benchmarks/bench_precision.py [--quick] [--checkpoint PATH] [--shapes 64]
        [--points 2048] [--threads N]

Scores the first ``--shapes`` ModelNet10 test clouds (``../shared/data/modelnet10/test.h5``)
with a trained checkpoint (default: the shipped ``pretrained/`` model) in float32 and with
``Detector(precision="bf16")`` (``predict.py precision=bf16``: bfloat16 autocast),
interleaved, and prints one JSON line with the agreement of the two (Pearson correlation of
d over all points, mean |d_fp32 - d_bf16|, AUROC of bf16 d against fp32's top-10 % points,
mean cosine of g, fraction of shapes whose nearest neighbour by g is unchanged) and the
median time per cloud of each (``ms_per_cloud``: float32).  ``--quick``: 8 synthetic
airplanes with an untrained pointnet2_local (a smoke test).
"""

from __future__ import annotations

import argparse
import statistics
import time

import _common
import numpy as np
import torch
from _common import emit, machine
from sklearn.metrics import roc_auc_score

from distinct.detector import Detector

DATA = _common.ROOT.parent / "shared" / "data" / "modelnet10"
PRETRAINED = _common.ROOT / "pretrained" / "modelnet10_pointcnn_c10.ckpt"


def _clouds(args: argparse.Namespace) -> np.ndarray:
    if args.quick:
        from distinct.data.sources import load_synthetic

        return load_synthetic("airplanes", 8, pool_size=args.points, seed=0).points
    import h5py

    with h5py.File(DATA / "test.h5", "r") as f:
        return np.asarray(f["data"][: args.shapes, : args.points], dtype=np.float32)


def _detector(args: argparse.Namespace) -> Detector:
    if args.quick:
        from bench_backbones import build

        from distinct.models.attention import CBAMAttention
        from distinct.models.network import DistinctNet

        backbone = build("pointnet2_local")
        return Detector(DistinctNet(backbone, CBAMAttention(backbone.out_channels)),
                        device="cpu")
    return Detector.from_checkpoint(args.checkpoint, device="cpu")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--checkpoint", default=str(PRETRAINED))
    parser.add_argument("--shapes", type=int, default=64)
    parser.add_argument("--points", type=int, default=2048)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args(argv)
    if args.quick:
        args.points, args.repeats = 256, 1
    if args.threads:
        torch.set_num_threads(args.threads)
    machine("precision")
    clouds = _clouds(args)
    det = _detector(args)

    def run(bf16: bool) -> dict[str, np.ndarray]:
        det.precision = "bf16" if bf16 else "fp32"  # Detector(precision=...): predict.py's
        with torch.inference_mode():
            return det.predict_batch(clouds, batch_size=args.batch)

    times: dict[bool, list[float]] = {False: [], True: []}
    outs = {}
    for _ in range(args.repeats):
        for bf16 in (False, True):
            t0 = time.perf_counter()
            outs[bf16] = run(bf16)
            times[bf16].append(time.perf_counter() - t0)
    ref, low = outs[False], outs[True]
    d32, d16 = ref["d"].astype(np.float64), low["d"].astype(np.float64)
    top = d32 >= np.quantile(d32, 0.9, axis=1, keepdims=True)
    aurocs = [roc_auc_score(t, s) for t, s in zip(top, d16, strict=True) if 0 < t.sum() < t.size]
    g32, g16 = ref["g"].astype(np.float64), low["g"].astype(np.float64)
    cos = (g32 * g16).sum(1) / (np.linalg.norm(g32, axis=1) * np.linalg.norm(g16, axis=1))

    def nearest(g: np.ndarray) -> np.ndarray:
        sim = g @ g.T
        np.fill_diagonal(sim, -np.inf)
        return sim.argmax(1)

    n = len(clouds)
    emit(bench="precision", checkpoint="untrained pointnet2_local" if args.quick
         else str(args.checkpoint), backbone=det.config.get("backbone", {}).get("_target_", "")
         .rsplit(".", 1)[-1], shapes=n, points=args.points, batch=args.batch,
         d_pearson=float(np.corrcoef(d32.ravel(), d16.ravel())[0, 1]),
         d_mean_abs_diff=float(np.abs(d32 - d16).mean()),
         top10_auroc=float(np.mean(aurocs)) if aurocs else float("nan"),
         g_cosine_mean=float(cos.mean()), g_cosine_min=float(cos.min()),
         same_nearest_by_g=float((nearest(g32) == nearest(g16)).mean()),
         ms_per_cloud=statistics.median(times[False]) / n * 1e3,  # float32
         bf16_ms_per_cloud=statistics.median(times[True]) / n * 1e3,
         bf16_speedup=statistics.median(times[False]) / statistics.median(times[True]))


if __name__ == "__main__":
    main()
