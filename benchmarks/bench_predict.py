"""Prediction latency per cloud and what test-time averaging buys; prints JSON lines.

    python benchmarks/bench_predict.py                       # latency, every backbone below
    python benchmarks/bench_predict.py --ckpt <last.ckpt> --averaging   # K=1 vs K=4

Latency, per backbone config, in one process on the same 2,048-point cloud and mesh:
``forward_ms`` is the network alone (batch 1, no grad); ``mesh_predict_ms`` is
``Detector.predict(mesh file)`` end to end (read, sample by area, normalise, forward,
project to vertices); ``mesh_predict_write_ms`` adds writing npz/txt/ply/png. Weights are
random unless ``--ckpt`` is given (latency does not depend on them). Medians of
``--repeats`` after one warm-up.

``--averaging`` (needs a trained ``--ckpt``): for meshes of every class, two runs with
disjoint seeds at K=1 and at K=4 samplings; prints the mean per-vertex variance of vertex_d
between the two runs and their correlation, and the ratio K=1 / K=4.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.utils import instantiate

from distinct.detector import Detector
from distinct.export import write_prediction
from distinct.models.network import DistinctNet

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
MESHES = ROOT.parent / "shared" / "data" / "modelnet10" / "meshes"
BACKBONES = ("pointnet2", "pointnet2_local", "pointcnn")  # those with a config file are run


def build_detector(backbone: str, num_points: int) -> Detector:
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[f"backbone={backbone}", "paths.output_dir=."])
    net = DistinctNet(backbone=instantiate(cfg.backbone), attention=instantiate(cfg.attention))
    return Detector(net, num_points=num_points, device="cpu")


def median_ms(fn, repeats: int) -> float:
    """Median wall ms of ``fn`` after one warm-up. On a shared machine an unlocked neighbour
    makes torch's threads spin (10x and more); the ``*_min_ms`` fields show that spread."""
    fn()  # warm-up: allocators, caches
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    median_ms.last_min = min(times) * 1e3
    return statistics.median(times) * 1e3


def latency(args: argparse.Namespace) -> None:
    names = [b for b in (args.configs or BACKBONES) if (CONF / "backbone" / f"{b}.yaml").is_file()]
    cloud = torch.randn(1, args.points, 3)
    cloud = cloud / cloud.norm(dim=-1).amax()
    rows = []
    for name in names:
        det = (Detector.from_checkpoint(args.ckpt, device="cpu") if args.ckpt
               else build_detector(name, args.points))

        @torch.no_grad()
        def forward(det=det):
            det.net(cloud)

        with tempfile.TemporaryDirectory() as tmp:
            row = {"backbone": name if not args.ckpt else f"{name} ({args.ckpt})",
                   "params": sum(p.numel() for p in det.net.parameters()),
                   "points": args.points, "threads": torch.get_num_threads(),
                   "load_avg_1min": round(os.getloadavg()[0], 2)}
            row["forward_ms"] = median_ms(forward, args.repeats)
            row["forward_min_ms"] = median_ms.last_min
            row["mesh_predict_ms"] = median_ms(
                lambda det=det: det.predict(args.mesh, num_points=args.points), args.repeats)
            row["mesh_predict_min_ms"] = median_ms.last_min
            row["mesh_predict_write_ms"] = median_ms(
                lambda det=det, tmp=tmp: write_prediction(
                    det.predict(args.mesh, num_points=args.points), Path(tmp)),
                max(1, args.repeats // 3))
            row["mesh"] = str(args.mesh)
        rows.append(row)
        if args.ckpt:
            break
    fastest = min(r["forward_ms"] for r in rows)
    for r in rows:
        r["forward_vs_fastest"] = round(r["forward_ms"] / fastest, 2)
        print(json.dumps({k: round(v, 2) if isinstance(v, float) else v for k, v in r.items()}))


def averaging(args: argparse.Namespace) -> None:
    if not args.ckpt:
        raise SystemExit("--averaging needs --ckpt (a trained checkpoint)")
    det = Detector.from_checkpoint(args.ckpt, device="cpu")
    meshes = [m for cls in sorted(MESHES.iterdir())
              for m in sorted((cls / "test").glob("*.off"))[: args.per_class]]
    result = {}
    for k in (1, 4):
        var, corr, secs = [], [], []
        for mesh in meshes:
            t0 = time.perf_counter()
            a = det.predict(mesh, samplings=k, seed=0, num_points=args.cloud_points).vertex_d
            secs.append(time.perf_counter() - t0)
            b = det.predict(mesh, samplings=k, seed=1000, num_points=args.cloud_points).vertex_d
            var.append(float(np.mean((a - b) ** 2) / 2))  # per-vertex variance, 2 samples
            corr.append(float(np.corrcoef(a, b)[0, 1]))
        result[k] = {"samplings": k, "meshes": len(meshes),
                     "num_points": args.cloud_points or det.num_points,
                     "vertex_d_variance": float(np.mean(var)),
                     "run_to_run_corr": float(np.nanmean(corr)),
                     "predict_s_per_mesh": float(np.mean(secs))}
        print(json.dumps(result[k]))
    print(json.dumps({"variance_ratio_k1_over_k4": result[1]["vertex_d_variance"]
                      / result[4]["vertex_d_variance"],
                      "time_ratio_k4_over_k1": result[4]["predict_s_per_mesh"]
                      / result[1]["predict_s_per_mesh"]}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=2048)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--configs", nargs="*", default=None)
    parser.add_argument("--mesh", type=Path,
                        default=sorted((MESHES / "chair" / "test").glob("*.off"))[0])
    parser.add_argument("--ckpt", type=Path, default=None)
    parser.add_argument("--averaging", action="store_true")
    parser.add_argument("--per-class", type=int, default=2)
    parser.add_argument("--cloud-points", type=int, default=None,
                        help="--averaging: points per cloud (default: the checkpoint's)")
    args = parser.parse_args()
    torch.manual_seed(0)
    averaging(args) if args.averaging else latency(args)


if __name__ == "__main__":
    main()
